//! What is published when: every output at its configured rate, the twist
//! on every sample (or at `output.twist_rate`) and at once when it drops to
//! zero, a zero-twist heartbeat while no sample can be formed; and the
//! messages built from a cycle's [`Output`]. No DDS here: the event loop
//! publishes what [`Schedule::plan`] says is due.

use crate::convert;
use crate::ros::clock::NodeTime;
use crate::ros::msg::*;
use compliant_pivot_core::params::{Config, TwistFrame};
use compliant_pivot_core::report::{Output, Poses};
use std::time::Duration;

/// Zero-twist heartbeat rate while no sample can be formed and
/// `output.twist_rate` is 0 (publish with every sample).
pub const IDLE_TWIST_RATE: f64 = 100.0;

/// Decimation to a rate; 0 Hz means every time.
#[derive(Debug, Clone)]
pub struct Rate {
    period: Option<Duration>,
    next: NodeTime,
}

impl Rate {
    pub fn new(hz: f64, now: NodeTime) -> Rate {
        let period = (hz > 0.0 && hz.is_finite()).then(|| Duration::from_secs_f64(1.0 / hz));
        Rate { period, next: now }
    }

    pub fn due(&mut self, now: NodeTime) -> bool {
        match self.period {
            None => true,
            Some(p) => {
                if now < self.next {
                    return false;
                }
                self.next += p;
                if self.next <= now {
                    self.next = now + p;
                }
                true
            }
        }
    }

    /// Due at the next call (a new goal's first feedback).
    pub fn restart(&mut self, now: NodeTime) {
        self.next = now;
    }
}

/// Which outputs a cycle publishes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Due {
    pub twist: bool,
    pub state: bool,
    pub feedback: bool,
    pub markers: bool,
}

/// The rates of every output and what was last sent.
pub struct Schedule {
    twist: Rate,
    idle: Rate,
    state: Rate,
    pub feedback: Rate,
    markers: Rate,
    pub diagnostics: Rate,
    last_twist_zero: bool,
}

impl Schedule {
    pub fn new(cfg: &Config, now: NodeTime) -> Schedule {
        let o = &cfg.output;
        let idle_hz = if o.twist_rate > 0.0 {
            o.twist_rate
        } else {
            IDLE_TWIST_RATE
        };
        Schedule {
            twist: Rate::new(o.twist_rate, now),
            idle: Rate::new(idle_hz, now),
            state: Rate::new(o.state_rate, now),
            feedback: Rate::new(o.feedback_rate, now),
            markers: Rate::new(o.markers_rate, now),
            diagnostics: Rate::new(o.diagnostics_rate, now + Duration::from_millis(500)),
            last_twist_zero: true,
        }
    }

    /// The idle heartbeat is due (no sample can be formed).
    pub fn heartbeat_due(&mut self, now: NodeTime) -> bool {
        self.idle.due(now)
    }

    /// What to publish after a cycle; `from_sample` is false for the heartbeat.
    /// A twist that drops to zero goes out at once, whatever the rate.
    pub fn plan(
        &mut self,
        now: NodeTime,
        from_sample: bool,
        twist_zero: bool,
        goal_active: bool,
    ) -> Due {
        let rate_due = if from_sample {
            self.twist.due(now)
        } else {
            true
        };
        Due {
            twist: rate_due || (twist_zero && !self.last_twist_zero),
            state: self.state.due(now),
            feedback: goal_active && self.feedback.due(now),
            markers: self.markers.due(now),
        }
    }

    /// A twist was published (zero or not).
    pub fn sent_twist(&mut self, zero: bool) {
        self.last_twist_zero = zero;
    }
}

/// The twist of a cycle's output, and whether the engine's twist was not
/// finite (then it is zero).
pub fn twist_of(out: &Output) -> (Twist, bool) {
    match convert::twist_msg(&out.twist) {
        Some(t) => (t, false),
        None => (Twist::default(), true),
    }
}

/// The twist message of a cycle's output, and whether the engine's twist was
/// not finite (then zero is sent).
pub fn twist_stamped(cfg: &Config, out: &Output, stamp: Time) -> (TwistStamped, bool) {
    let (twist, nonfinite) = twist_of(out);
    (zero_or(cfg, twist, stamp), nonfinite)
}

/// The frame the twist is expressed in (`output.twist_frame`).
pub fn twist_frame(cfg: &Config) -> &str {
    match cfg.output.twist_frame {
        TwistFrame::Base => &cfg.frames.base,
        TwistFrame::EndEffector => &cfg.frames.end_effector,
    }
}

/// A twist message in the configured frame.
pub fn zero_or(cfg: &Config, twist: Twist, stamp: Time) -> TwistStamped {
    TwistStamped {
        header: Header {
            stamp,
            // A ShortStr: no allocation for the twist of every sample.
            frame_id: twist_frame(cfg).into(),
        },
        twist,
    }
}

/// `~/object_pose` and `~/contact_wrench` of a cycle's output and the
/// engine's poses, every number finite.
pub fn estimate_messages(
    cfg: &Config,
    out: &Output,
    poses: &Poses,
    stamp: Time,
) -> (PoseWithCovarianceStamped, WrenchStamped) {
    let mut bad = 0;
    let f = out.contact_force;
    let wrench = WrenchStamped {
        header: Header {
            stamp,
            frame_id: cfg.frames.surface.as_str().into(),
        },
        wrench: Wrench {
            force: Vector3 {
                x: convert::fin(f.x, &mut bad),
                y: convert::fin(f.y, &mut bad),
                z: convert::fin(f.z, &mut bad),
            },
            torque: Vector3::default(),
        },
    };
    let pose = PoseWithCovarianceStamped {
        header: Header {
            stamp,
            frame_id: cfg.frames.base.as_str().into(),
        },
        pose: PoseWithCovariance {
            pose: convert::iso_to_pose(&poses.object_pose),
            covariance: convert::covariance36(&poses.object_covariance),
        },
    };
    (pose, wrench)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_decimated_and_a_zero_twist_goes_out_at_once() {
        let mut cfg = Config::default();
        cfg.output.twist_rate = 10.0;
        let t0 = NodeTime::from_nanos(1_000_000_000_000);
        let mut s = Schedule::new(&cfg, t0);
        let first = s.plan(t0, true, false, true);
        assert!(first.twist && first.state && first.feedback && first.markers);
        s.sent_twist(false);
        let ms = |n| t0 + Duration::from_millis(n);
        let soon = s.plan(ms(1), true, false, true);
        assert!(!soon.twist && !soon.state && !soon.feedback && !soon.markers);
        assert!(
            s.plan(ms(2), true, true, true).twist,
            "the drop to zero is not decimated"
        );
        s.sent_twist(true);
        assert!(!s.plan(ms(3), true, true, true).twist);
        assert!(s.plan(ms(101), true, true, true).twist);
        assert!(
            !s.plan(ms(200), true, false, false).feedback,
            "no feedback without a goal"
        );
    }
}
