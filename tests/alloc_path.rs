//! The node's per-sample path, without DDS, allocates nothing in steady
//! state (issue "Latency you can prove"): a counting global allocator around
//! a few thousand samples of what the event loop does per wrench between the
//! DDS take and the DDS write: the poses (from their topics, or from TF with
//! its lookups), the stamp checks and the engine's step (`cycle::on_wrench`),
//! the twist message, and the state messages (`~/state`, `~/object_pose`,
//! `~/contact_wrench`, published at `output.state_rate`). What DDS itself
//! allocates (deserialising, serialising, sending) is measured in the running
//! node by `examples/load_gen/ --count-alloc`. Counts, not times: the
//! assertions hold on any machine.

use compliant_pivot::alloc_count::{self, Counting};
use compliant_pivot::clock::NodeTime;
use compliant_pivot::cycle::{self, Formed};
use compliant_pivot::inputs::Inputs;
use compliant_pivot::msg::*;
use compliant_pivot::{convert, outputs};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::params::{Config, PoseSource};
use std::time::Duration;

#[global_allocator]
static GLOBAL: Counting = Counting;

const T0: i64 = 1_700_000_000_000_000_000;
const DT: Duration = Duration::from_millis(1);

fn pose(z: f64) -> Pose {
    Pose {
        position: Point { x: 0.6, y: 0.0, z },
        orientation: IDENTITY,
    }
}

fn wrench(k: i64) -> WrenchStamped {
    WrenchStamped {
        header: Header {
            stamp: Time::from_nanos(T0 + k * 1_000_000),
            frame_id: "l_force_torque_link".into(),
        },
        wrench: Wrench {
            force: Vector3 {
                x: 0.01 * (k % 7) as f64,
                y: -0.2,
                z: 0.05,
            },
            torque: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.001 * (k % 5) as f64,
            },
        },
    }
}

fn transform(parent: &str, child: &str, p: Pose, k: i64) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp: Time::from_nanos(T0 + k * 1_000_000),
            frame_id: parent.into(),
        },
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 {
                x: p.position.x,
                y: p.position.y,
                z: p.position.z,
            },
            rotation: p.orientation,
        },
    }
}

/// Allocations on this thread over `n` samples after `warm` of warm-up;
/// every sample must have stepped the engine.
fn count(cfg: Config, warm: i64, n: i64) -> u64 {
    let topics = ("/ee_pose", "/surface_pose");
    let mut engine = Engine::new(cfg.clone());
    let mut inputs = Inputs::default();
    let base = cfg.frames.base.clone();
    let (ee, surface) = (pose(0.9), pose(0.75));
    // Messages are made before counting (DDS hands them over made).
    let total = warm + n;
    let wrenches: Vec<WrenchStamped> = (0..total).map(wrench).collect();
    let ee_msgs: Vec<PoseStamped> = (0..total)
        .map(|k| PoseStamped {
            header: Header {
                stamp: wrench(k).header.stamp,
                frame_id: "base_link".into(),
            },
            pose: ee,
        })
        .collect();
    let tf_msgs: Vec<TFMessage> = (0..total)
        .map(|k| TFMessage {
            transforms: vec![
                transform("base_link", "torso_lift_link", pose(0.3), k),
                transform("torso_lift_link", &cfg.frames.end_effector, pose(0.6), k),
                transform("base_link", &cfg.frames.surface, surface, k),
            ],
        })
        .collect();
    let mut tf_msgs = tf_msgs.into_iter();
    let mut before = 0;
    for (k, w) in wrenches.iter().enumerate() {
        let k = k as i64;
        if k == warm {
            before = alloc_count::thread();
        }
        let now = NodeTime::from_nanos(T0) + DT * (k as u32);
        let tf = tf_msgs.next().expect("one per sample");
        // Poses at 100 Hz, as the benchmark sends them.
        if k % 10 == 0 {
            match cfg.general.pose_source {
                PoseSource::Topics => {
                    let mut m = ee_msgs[k as usize].clone();
                    inputs.on_pose(true, &m, &base, now).unwrap();
                    m.pose = surface;
                    inputs.on_pose(false, &m, &base, now).unwrap();
                }
                PoseSource::Tf => inputs.on_tf(tf, false, now).unwrap(),
            }
        } else {
            drop(tf);
        }
        let (stamp, out, formed) = cycle::on_wrench(&mut engine, &mut inputs, topics, w, now);
        assert_eq!(formed, Formed::Stepped, "sample {k}");
        let (twist, nonfinite) = outputs::twist_of(&out);
        assert!(!nonfinite);
        let msg = outputs::zero_or(&cfg, twist, stamp);
        std::hint::black_box(&msg);
        let state = convert::contact_state(&out.report, stamp, &cfg.frames.surface);
        let (p, wr) = outputs::estimate_messages(&cfg, &out, &engine.poses(), stamp);
        std::hint::black_box((&state, &p, &wr));
    }
    alloc_count::thread() - before
}

#[test]
fn the_per_sample_path_allocates_nothing_with_pose_topics() {
    assert_eq!(
        count(Config::default(), 500, 3000),
        0,
        "allocations in 3000 samples"
    );
}

#[test]
fn the_per_sample_path_allocates_nothing_with_tf() {
    let mut cfg = Config::default();
    cfg.general.pose_source = PoseSource::Tf;
    assert_eq!(count(cfg, 500, 3000), 0, "allocations in 3000 samples");
}
