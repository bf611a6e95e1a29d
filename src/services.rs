//! `~/tare` and `~/stop` (std_srvs/Trigger), answered from the engine.
//!
//! A tare's reply waits for the tare's end (`sensor.tare_time` of wrench
//! stamps later): the request ids are held in [`TareWaiting`] and answered,
//! through the replies' [`Pending`] queue, when a cycle's events say
//! `tare_done`, with what the tare removed and measured.

use crate::endpoints::Trigger;
use crate::msg::TriggerResponse;
use crate::replies::Gate;
use crate::replies::Pending;
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::Events;
use compliant_pivot_core::noise::{MeasuredNoise, NoiseError};
use log::{info, warn};
use ros2_client::RmwRequestId;

/// Tare requests accepted and waiting for the tare's end.
pub type TareWaiting = Vec<RmwRequestId>;

/// Tare requests: accepted out of contact (the reply comes when the tare
/// ends, see [`tare_reply`]), refused at once with the reason.
pub fn serve_tare(
    srv: &Trigger,
    pending: &mut Pending<TriggerResponse>,
    gate: &Gate,
    engine: &mut Engine,
    waiting: &mut TareWaiting,
) {
    while let Ok(Some((id, _))) = srv.receive_request() {
        match engine.tare() {
            Ok(()) => {
                let t = engine.config().sensor.tare_time;
                info!(target: "compliant_pivot", "tare: measuring the bias and the noise over the next {t} s");
                waiting.push(id);
            }
            Err(why) => {
                warn!(target: "compliant_pivot", "tare refused: {why}");
                let resp = TriggerResponse {
                    success: false,
                    message: why.to_string(),
                };
                pending.reply(gate, id, resp, |id, r| drop(srv.send_response(id, r)));
            }
        }
    }
}

/// Per-axis standard deviations of the measured noise: `[force, torque]`.
pub fn noise_stds(n: &MeasuredNoise) -> [[f64; 3]; 2] {
    let sd = |i: usize| n.covariance[(i, i)].max(0.0).sqrt();
    [[sd(0), sd(1), sd(2)], [sd(3), sd(4), sd(5)]]
}

fn triple(v: &[f64], digits: usize) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.digits$}")).collect();
    format!("[{}]", parts.join(", "))
}

/// What a tare removed and measured, in one line (the reply, the log).
pub fn tare_summary(n: &MeasuredNoise) -> String {
    let [sf, st] = noise_stds(n);
    let ms: Vec<f64> = n.correlation_time.iter().map(|t| t * 1e3).collect();
    format!(
        "tared: bias force {} N, torque {} N m; noise std force {} N, torque {} N m; correlation time [fx fy fz tx ty tz] {} ms; {} samples, {} outliers rejected",
        triple(n.bias.force.as_slice(), 3),
        triple(n.bias.torque.as_slice(), 4),
        triple(&sf, 4),
        triple(&st, 5),
        triple(&ms, 2),
        n.samples,
        n.rejected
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

/// Stop requests: the goal (if any) aborted. The events for the goal server,
/// and whether any request came (a stop commands zero even without a goal).
pub fn serve_stop(
    srv: &Trigger,
    pending: &mut Pending<TriggerResponse>,
    gate: &Gate,
    engine: &mut Engine,
) -> (Events, bool) {
    let mut events = Events::default();
    let mut served = false;
    while let Ok(Some((id, _))) = srv.receive_request() {
        served = true;
        let ev = engine.stop();
        let had_goal = ev.ended.is_some();
        events = events.and(ev);
        info!(target: "compliant_pivot", "stop: zero twist commanded{}", if had_goal { ", goal aborted" } else { "" });
        let message = if had_goal {
            "goal aborted, zero twist commanded"
        } else {
            "zero twist commanded"
        };
        let resp = TriggerResponse {
            success: true,
            message: message.into(),
        };
        pending.reply(gate, id, resp, |id, r| drop(srv.send_response(id, r)));
    }
    (events, served)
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
        assert!(m.contains("2001 samples, 3 outliers rejected"), "{m}");
    }

    #[test]
    fn a_failed_tare_is_a_failure_with_its_reason() {
        let r = tare_reply(&Err(NoiseError::TooFewSamples(4)));
        assert!(!r.success);
        assert!(r.message.contains("4 usable samples"), "{}", r.message);
        assert!(r.message.contains("sensor.tare_time"), "{}", r.message);
    }
}
