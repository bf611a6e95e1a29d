//! The mock PR2 node's side of a lock-step run, without DDS: what
//! scripts/mock_pr2.py `run_lockstep` publishes each 1 ms step (the ee
//! pose, the tag pose with its jitter, the wrench, the ground truth) and
//! how it takes the node's twist (the first one stamped with the step's
//! wrench stamp drives the next step; older than `cmd_timeout`: zero).

use crate::ros::msg::*;
use compliant_pivot_sim::rng::Rng;
use compliant_pivot_sim::rot::{quat_multiply, rotvec_to_quat};
use compliant_pivot_sim::{Physics, PhysicsParams, TrueState, TwistFrame};
use nalgebra::Vector3;
use serde::Deserialize;

/// The `node:` section of `mock_pr2.py --print-config` this side uses.
#[derive(Debug, Clone, Deserialize)]
#[serde(default)]
pub struct MockNode {
    pub loop_rate: f64,
    pub pose_rate: f64,
    pub tag_rate: f64,
    pub tag_jitter_position: f64,
    pub tag_jitter_angle: f64,
    pub ground_truth_every: u64,
    pub cmd_timeout: f64,
    pub consumer_delay: f64,
    pub consumer_rate: f64,
    pub base_frame: String,
    pub ee_frame: String,
    pub sensor_frame: String,
    pub sim_start: f64,
}

impl Default for MockNode {
    fn default() -> MockNode {
        MockNode {
            loop_rate: 1000.0,
            pose_rate: 1000.0,
            tag_rate: 20.0,
            tag_jitter_position: 0.001,
            tag_jitter_angle: 0.002,
            ground_truth_every: 10,
            cmd_timeout: 0.1,
            consumer_delay: 0.0,
            consumer_rate: 0.0,
            base_frame: "base_link".into(),
            ee_frame: "l_gripper_tool_frame".into(),
            sensor_frame: "l_force_torque_link".into(),
            sim_start: 100.0,
        }
    }
}

/// `mock_pr2.py --print-config`: the physics and the node, a profile applied.
#[derive(Debug, Clone, Deserialize)]
pub struct MockConfig {
    pub physics: PhysicsParams,
    #[serde(default)]
    pub node: MockNode,
}

/// The twist's consumer (scripts/mock_pr2/consumer.py, the same model):
/// the arm acts on a command `delay` after it arrived and takes a new one
/// only at its `rate` (holding the last between); 0 and 0: every step's.
pub struct Consumer {
    delay: f64,
    period: f64,
    queue: std::collections::VecDeque<(f64, Command)>,
    current: Command,
    held: Command,
    next_tick: Option<f64>,
}

/// A command in force: the twist (`None`: none, zero) and its frame.
pub type Command = (Option<[f64; 6]>, TwistFrame);

impl Consumer {
    pub fn new(delay: f64, rate: f64) -> Result<Consumer, String> {
        if !(delay >= 0.0 && delay.is_finite() && rate >= 0.0 && rate.is_finite()) {
            return Err(format!(
                "node.consumer_delay {delay} and node.consumer_rate {rate}: must be >= 0"
            ));
        }
        Ok(Consumer {
            delay,
            period: if rate > 0.0 { 1.0 / rate } else { 0.0 },
            queue: Default::default(),
            current: (None, TwistFrame::Base),
            held: (None, TwistFrame::Base),
            next_tick: None,
        })
    }

    /// What the arm executes at `now` given the command in force now.
    pub fn take(&mut self, now: f64, command: Command) -> Command {
        self.queue.push_back((now, command));
        // 1e-9: the step grid's rounding must not delay a command by a step.
        while self
            .queue
            .front()
            .is_some_and(|(t, _)| *t <= now - self.delay + 1e-9)
        {
            self.current = self.queue.pop_front().expect("not empty").1;
        }
        if self.period <= 0.0 {
            return self.current;
        }
        if self.next_tick.is_none_or(|t| now >= t - 1e-9) {
            self.held = self.current;
            self.next_tick = Some(self.next_tick.unwrap_or(now) + self.period);
        }
        self.held
    }
}

/// What one step publishes, in the mock's order (poses first).
pub struct StepMessages {
    pub ee_pose: Option<PoseStamped>,
    pub tag_pose: Option<PoseStamped>,
    pub wrench: WrenchStamped,
    pub truth: Option<TrueState>,
}

pub struct Mock {
    pub sim: Physics,
    node: MockNode,
    /// The node's own draws (tag jitter), apart from the physics' noise.
    rng: Rng,
    step_ns: i64,
    pose_div: u64,
    tag_div: u64,
    pub k: u64,
    cmd: [f64; 6],
    cmd_frame: TwistFrame,
    cmd_arrival: f64,
    consumer: Consumer,
    /// The stamp whose twist drives the next step, until it came.
    awaiting: Option<i64>,
}

impl Mock {
    pub fn new(cfg: MockConfig) -> Result<Mock, String> {
        let seed = cfg.physics.seed.unwrap_or(0);
        let n = cfg.node;
        let step_ns = (1e9 / n.loop_rate).round() as i64;
        Ok(Mock {
            sim: Physics::new(cfg.physics)?,
            rng: Rng::new(seed ^ 0x6a09_e667_f3bc_c908),
            step_ns,
            pose_div: ((n.loop_rate / n.pose_rate).round() as u64).max(1),
            tag_div: ((n.loop_rate / n.tag_rate).round() as u64).max(1),
            k: 0,
            cmd: [0.0; 6],
            cmd_frame: TwistFrame::Base,
            cmd_arrival: f64::NEG_INFINITY,
            awaiting: None,
            consumer: Consumer::new(n.consumer_delay, n.consumer_rate)?,
            node: n,
        })
    }

    pub fn start_ns(&self) -> i64 {
        (self.node.sim_start * 1e9).round() as i64
    }

    /// The sim time of step `k` [ns].
    pub fn ns(&self, k: u64) -> i64 {
        self.start_ns() + k as i64 * self.step_ns
    }

    /// The next step: the physics with the command in force, then its messages.
    pub fn step(&mut self) -> StepMessages {
        self.k += 1;
        let ns = self.ns(self.k);
        let now = ns as f64 * 1e-9;
        let in_force = if now - self.cmd_arrival > self.node.cmd_timeout {
            (None, TwistFrame::Base)
        } else {
            (Some(self.cmd), self.cmd_frame)
        };
        let (cmd, frame) = self.consumer.take(now, in_force);
        self.sim
            .step(self.step_ns as f64 * 1e-9, cmd.unwrap_or([0.0; 6]), frame);
        self.awaiting = Some(ns);
        let stamp = Time::from_nanos(ns);
        let header = |frame: &str| Header {
            stamp,
            frame_id: frame.to_string().into(),
        };
        let ee_pose = self.k.is_multiple_of(self.pose_div).then(|| {
            let (p, q) = self.sim.ee_pose();
            PoseStamped {
                header: header(&self.node.base_frame),
                pose: pose(p, q),
            }
        });
        let tag_pose = (self.k - 1)
            .is_multiple_of(self.tag_div)
            .then(|| self.tag_pose_msg(stamp));
        let wrench = self.wrench_msg(stamp);
        let truth = self
            .k
            .is_multiple_of(self.node.ground_truth_every.max(1))
            .then(|| *self.sim.true_state());
        StepMessages {
            ee_pose,
            tag_pose,
            wrench,
            truth,
        }
    }

    /// The tag's pose at `stamp`: the surface's, with the node's tag jitter
    /// (position, then angle) drawn from the mock's generator.
    fn tag_pose_msg(&mut self, stamp: Time) -> PoseStamped {
        let (mut o, mut q) = self.sim.surface_pose();
        let n = &self.node;
        if n.tag_jitter_position > 0.0 {
            for c in &mut o {
                *c += n.tag_jitter_position * self.rng.normal();
            }
        }
        if n.tag_jitter_angle > 0.0 {
            let v = Vector3::from_fn(|_, _| n.tag_jitter_angle * self.rng.normal());
            q = quat_multiply(&rotvec_to_quat(&v), &q);
        }
        PoseStamped {
            header: Header {
                stamp,
                frame_id: self.node.base_frame.to_string().into(),
            },
            pose: pose(o, q),
        }
    }

    /// The sensor's wrench at `stamp`, in the sensor frame.
    fn wrench_msg(&self, stamp: Time) -> WrenchStamped {
        let w = self.sim.sensor_wrench(true);
        WrenchStamped {
            header: Header {
                stamp,
                frame_id: self.node.sensor_frame.to_string().into(),
            },
            wrench: Wrench {
                force: Vector3Msg {
                    x: w[0],
                    y: w[1],
                    z: w[2],
                },
                torque: Vector3Msg {
                    x: w[3],
                    y: w[4],
                    z: w[5],
                },
            },
        }
    }

    /// A twist from the node: the first stamped with the awaited step's
    /// stamp drives the next step (in the frame it names; another frame is
    /// ignored, as the mock ignores it).
    pub fn on_twist(&mut self, t: &TwistStamped) {
        if self.awaiting != Some(t.header.stamp.nanos()) {
            return;
        }
        self.awaiting = None;
        let frame = t.header.frame_id.trim_start_matches('/');
        let frame = if frame.is_empty() || frame == self.node.base_frame {
            TwistFrame::Base
        } else if frame == self.node.ee_frame {
            TwistFrame::Ee
        } else {
            return;
        };
        let (v, w) = (&t.twist.linear, &t.twist.angular);
        let cmd = [v.x, v.y, v.z, w.x, w.y, w.z];
        self.cmd = if cmd.iter().all(|c| c.is_finite()) {
            cmd
        } else {
            [0.0; 6]
        };
        self.cmd_frame = frame;
        self.cmd_arrival = self.ns(self.k) as f64 * 1e-9;
    }
}

type Vector3Msg = crate::ros::msg::Vector3;

fn pose(p: [f64; 3], q: [f64; 4]) -> Pose {
    Pose {
        position: Point {
            x: p[0],
            y: p[1],
            z: p[2],
        },
        orientation: Quaternion {
            x: q[0],
            y: q[1],
            z: q[2],
            w: q[3],
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: Command = (Some([1.0; 6]), TwistFrame::Base);
    const B: Command = (Some([2.0; 6]), TwistFrame::Ee);
    const NONE: Command = (None, TwistFrame::Base);

    fn steps(c: &mut Consumer, cmds: &[Command]) -> Vec<Command> {
        cmds.iter()
            .enumerate()
            .map(|(k, cmd)| c.take(k as f64 * 1e-3, *cmd))
            .collect()
    }

    /// The same cases as tests/python/test_consumer.py: the two mocks agree.
    #[test]
    fn the_consumer_delays_and_samples_as_the_python_one() {
        assert_eq!(
            steps(&mut Consumer::new(0.0, 0.0).unwrap(), &[A, B, A]),
            [A, B, A]
        );
        assert_eq!(
            steps(&mut Consumer::new(0.002, 0.0).unwrap(), &[A, B, B, A, A, A]),
            [NONE, NONE, A, B, B, A]
        );
        assert_eq!(
            steps(
                &mut Consumer::new(0.0, 250.0).unwrap(),
                &[A, B, B, B, B, A, A, A, A]
            ),
            [A, A, A, A, B, B, B, B, A]
        );
        assert!(Consumer::new(-0.1, 0.0).is_err());
        assert!(Consumer::new(0.0, f64::NAN).is_err());
    }
}
