//! The node's per-sample path, without DDS, allocates nothing in steady
//! state (issue "Latency you can prove"): a counting global allocator around
//! a few thousand samples of what the event loop does per wrench between the
//! DDS take and the DDS write, the node core's own path (`NodeCore`): the
//! poses (from their topics, or from TF with its lookups), the stamp checks
//! and the engine's step, the twist message, and the state messages
//! (`~/state`, `~/object_pose`, `~/contact_wrench`, at `output.state_rate`). What DDS itself
//! allocates (deserialising, serialising, sending) is measured in the running
//! node by `examples/load_gen/ --count-alloc`. Counts, not times: the
//! assertions hold on any machine.

use compliant_pivot::cycle::Formed;
use compliant_pivot::instrument::alloc_count::{self, Counting};
use compliant_pivot::node_core::{NodeCore, Out};
use compliant_pivot::ros::clock::NodeTime;
use compliant_pivot::ros::msg::*;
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
/// every sample must have stepped the engine and published its twist.
fn count(mut cfg: Config, warm: i64, n: i64) -> u64 {
    // The markers (a MarkerArray: vectors by design, 10 Hz) once, in the warm-up.
    cfg.output.markers_rate = 0.1;
    let t0 = NodeTime::from_nanos(T0);
    let mut core = NodeCore::new(cfg.clone(), ("/ee_pose".into(), "/surface_pose".into()), t0);
    let mut outs: Vec<Out> = Vec::with_capacity(16);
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
    let mut states = 0;
    for (k, w) in wrenches.iter().enumerate() {
        let k = k as i64;
        if k == warm {
            before = alloc_count::thread();
        }
        let now = t0 + DT * (k as u32);
        let tf = tf_msgs.next().expect("one per sample");
        // Poses at 100 Hz, as the benchmark sends them.
        if k % 10 == 0 {
            match cfg.general.pose_source {
                PoseSource::Topics => {
                    let mut m = ee_msgs[k as usize].clone();
                    core.on_pose(true, &m, now, &mut outs).unwrap();
                    m.pose = surface;
                    core.on_pose(false, &m, now, &mut outs).unwrap();
                }
                PoseSource::Tf => core.on_tf(tf, false, now, &mut outs).unwrap(),
            }
        } else {
            drop(tf);
        }
        let formed = core.on_wrench(w, now, &mut outs);
        assert_eq!(formed, Formed::Stepped, "sample {k}");
        assert!(
            outs.iter().any(|o| matches!(o, Out::Twist { .. })),
            "sample {k}: no twist"
        );
        states += outs
            .iter()
            .filter(|o| matches!(o, Out::State { .. }))
            .count();
        for o in outs.drain(..) {
            std::hint::black_box(&o);
        }
    }
    let allocations = alloc_count::thread() - before;
    // The state messages went out at output.state_rate (100 Hz).
    assert!(states as i64 >= total / 10 - 1, "{states} state outputs");
    allocations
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
