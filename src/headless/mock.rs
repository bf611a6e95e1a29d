//! The mock PR2 node's side of a lock-step run, without DDS: what
//! scripts/mock_pr2.py `run_lockstep` publishes each 1 ms step (the ee
//! pose, the tag pose with its jitter, the wrench, the ground truth) and
//! how it takes the node's twist (the first one stamped with the step's
//! wrench stamp drives the next step; older than `cmd_timeout`: zero).

use crate::msg::*;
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
        let cmd = if now - self.cmd_arrival > self.node.cmd_timeout {
            [0.0; 6]
        } else {
            self.cmd
        };
        self.sim
            .step(self.step_ns as f64 * 1e-9, cmd, self.cmd_frame);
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
        let tag_pose = (self.k - 1).is_multiple_of(self.tag_div).then(|| {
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
                header: header(&self.node.base_frame),
                pose: pose(o, q),
            }
        });
        let w = self.sim.sensor_wrench(true);
        let wrench = WrenchStamped {
            header: header(&self.node.sensor_frame),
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
        };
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

type Vector3Msg = crate::msg::Vector3;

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
