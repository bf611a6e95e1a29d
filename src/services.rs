//! What `~/tare` answers (std_srvs/Trigger): the text of a tare's reply,
//! with what it removed and measured. The requests themselves are served
//! by the event loop (`event_loop::serve`) through the node core.

use crate::ros::msg::TriggerResponse;
use compliant_pivot_core::noise::{Drift, MeasuredNoise, NoiseError};

/// Per-axis standard deviations of the measured noise: `[force, torque]`.
pub fn noise_stds(n: &MeasuredNoise) -> [[f64; 3]; 2] {
    let sd = |i: usize| n.covariance[(i, i)].max(0.0).sqrt();
    [[sd(0), sd(1), sd(2)], [sd(3), sd(4), sd(5)]]
}

fn triple(v: &[f64], digits: usize) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.digits$}")).collect();
    format!("[{}]", parts.join(", "))
}

/// The bias's move since the previous tare, and what it made of it.
fn drift_summary(d: &Drift) -> String {
    let verdict = match (d.set, d.jumped) {
        (Some(set), _) => format!(
            "drift: sensor.bias_drift set to {} per minute",
            triple(&set, 4)
        ),
        (None, [false, false]) => "within the two tares' errors: no drift".to_string(),
        (None, _) => {
            "faster than a drift (a knock, a regrasp, a tool changed?): sensor.bias_drift unchanged"
                .to_string()
        }
    };
    format!(
        "; since the last tare ({:.0} s) the bias moved force {} N, torque {} N m, {verdict}",
        d.over,
        triple(d.moved.force.as_slice(), 4),
        triple(d.moved.torque.as_slice(), 5),
    )
}

/// What a tare removed and measured, in one line (the reply, the log).
pub fn tare_summary(n: &MeasuredNoise) -> String {
    let [sf, st] = noise_stds(n);
    let ms: Vec<f64> = n.correlation_time.iter().map(|t| t * 1e3).collect();
    let drift = n.drift.as_ref().map(drift_summary).unwrap_or_default();
    format!(
        "tared: bias force {} N, torque {} N m; noise std force {} N, torque {} N m; correlation time [fx fy fz tx ty tz] {} ms; {} samples over {:.1} s ({:.0} independent), {} outliers rejected{}",
        triple(n.bias.force.as_slice(), 3),
        triple(n.bias.torque.as_slice(), 4),
        triple(&sf, 4),
        triple(&st, 5),
        triple(&ms, 2),
        n.samples,
        n.samples.saturating_sub(1) as f64 * n.period,
        n.independent_samples(),
        n.rejected,
        drift
    )
}

/// The reply to the requests that waited for a tare that ended with `result`.
pub fn tare_reply(result: &Result<MeasuredNoise, NoiseError>) -> TriggerResponse {
    match result {
        Ok(n) => TriggerResponse {
            success: true,
            message: tare_summary(n),
        },
        Err(e) => TriggerResponse {
            success: false,
            message: format!("tare failed, bias and noise unchanged: {e}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use compliant_pivot_core::types::Wrench;
    use nalgebra::{Matrix6, Vector3, Vector6};

    fn measured() -> MeasuredNoise {
        MeasuredNoise {
            bias: Wrench {
                force: Vector3::new(1.5, -2.0, 0.25),
                torque: Vector3::new(0.01, 0.02, -0.03),
            },
            covariance: Matrix6::from_diagonal(&Vector6::new(
                0.0169, 0.0169, 0.04, 4.9e-5, 4.9e-5, 1e-4,
            )),
            correlation_time: [0.001, 0.001, 0.002, 0.016, 0.016, 0.001],
            period: 0.001,
            samples: 2001,
            rejected: 3,
            drift: None,
        }
    }

    #[test]
    fn the_reply_says_what_the_tare_removed_and_measured() {
        let r = tare_reply(&Ok(measured()));
        assert!(r.success);
        let m = &r.message;
        assert!(m.contains("bias force [1.500, -2.000, 0.250] N"), "{m}");
        assert!(m.contains("torque [0.0100, 0.0200, -0.0300] N m"), "{m}");
        assert!(
            m.contains("noise std force [0.1300, 0.1300, 0.2000] N"),
            "{m}"
        );
        assert!(m.contains("torque [0.00700, 0.00700, 0.01000] N m"), "{m}");
        assert!(
            m.contains("[1.00, 1.00, 2.00, 16.00, 16.00, 1.00] ms"),
            "{m}"
        );
        // 2 s; the 16 ms channels count one sample in 16.
        assert!(
            m.contains("2001 samples over 2.0 s (125 independent), 3 outliers rejected"),
            "{m}"
        );
    }

    #[test]
    fn the_reply_says_how_far_the_bias_moved_since_the_last_tare() {
        let moved = Wrench {
            force: Vector3::new(0.05, 0.0, -0.01),
            torque: Vector3::zeros(),
        };
        let mut n = measured();
        n.drift = Some(Drift {
            moved,
            over: 120.0,
            rate: [Some(0.02), None],
            jumped: [false, false],
            set: Some([0.02, 0.0]),
        });
        let m = tare_reply(&Ok(n)).message;
        assert!(
            m.ends_with("since the last tare (120 s) the bias moved force [0.0500, 0.0000, -0.0100] N, torque [0.00000, 0.00000, 0.00000] N m, drift: sensor.bias_drift set to [0.0200, 0.0000] per minute"),
            "{m}"
        );
        n.drift = Some(Drift {
            moved,
            over: 120.0,
            rate: [None, None],
            jumped: [false, false],
            set: None,
        });
        let m = tare_reply(&Ok(n)).message;
        assert!(m.ends_with("within the two tares' errors: no drift"), "{m}");
        n.drift = n.drift.map(|d| Drift {
            jumped: [true, false],
            ..d
        });
        let m = tare_reply(&Ok(n)).message;
        assert!(
            m.ends_with("a tool changed?): sensor.bias_drift unchanged"),
            "{m}"
        );
        assert!(
            !tare_reply(&Ok(measured()))
                .message
                .contains("since the last tare")
        );
    }

    #[test]
    fn a_failed_tare_is_a_failure_with_its_reason() {
        let r = tare_reply(&Err(NoiseError::TooFewSamples(4)));
        assert!(!r.success);
        assert!(r.message.contains("4 usable samples"), "{}", r.message);
        assert!(r.message.contains("sensor.tare_time"), "{}", r.message);
    }
}
