//! The cycle of `benches/cycle.rs` (the same engine set-up and samples),
//! without criterion: for counting instructions, which a loaded machine does
//! not disturb as it does wall-clock time.
//!
//! ```text
//! cargo build --release -p compliant_pivot_core --example cycle_count
//! valgrind --tool=callgrind --callgrind-out-file=cg.out \
//!     target/release/examples/cycle_count [defaults|paper] [cycles]
//! callgrind_annotate --inclusive=yes cg.out | head -40
//! ```
//!
//! The inclusive count of `Engine::step` over `cycles` (20000 by default) is
//! the cost of one cycle. `--digest` prints, instead, a digest of every
//! output's bits, to check that a change keeps the outputs identical.

use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::modes::{Goal, GoalKind};
use compliant_pivot_core::params::{Config, MeasurementForm};
use compliant_pivot_core::report::Output;
use compliant_pivot_core::types::Wrench;
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use std::hash::{DefaultHasher, Hash, Hasher};
use std::hint::black_box;

/// `benches/cycle.rs`'s sample: bar of 0.12 m at 0.85 rad, spring 0.17 N m/rad.
fn sample(stamp: f64, wiggle: f64) -> Sample {
    let (xe, ye, th_e) = (0.26 + wiggle, 0.09, 1.1);
    let l: f64 = 0.12;
    let th_c = (ye / l).asin();
    let dx = l * th_c.cos();
    let tau = 0.17 * (th_c - th_e);
    let fcy = tau / dx;
    let k = Unit::new_normalize(-Vector3::y());
    let ee = Isometry3::from_parts(
        Translation3::new(xe, 0.0, ye),
        UnitQuaternion::from_axis_angle(&k, th_e)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
    );
    let f = Vector3::new(0.0, 0.0, -fcy);
    let m_g = tau * k.into_inner();
    let d = ee.rotation * Vector3::new(0.18, 0.0, 0.0);
    let m_s = m_g + d.cross(&f);
    let inv = ee.rotation.inverse();
    Sample {
        stamp,
        wrench: Wrench {
            force: inv * f,
            torque: inv * m_s,
        },
        ee_pose: ee,
        surface_pose: Isometry3::identity(),
    }
}

/// Every number an output carries, bit for bit, and what is computed on demand.
fn digest(h: &mut DefaultHasher, engine: &Engine, o: &Output) {
    format!("{:?}", o.report).hash(h);
    let t = &o.twist;
    for c in t.linear.iter().chain(t.angular.iter()) {
        c.to_bits().hash(h);
    }
    for c in o.contact_force.iter() {
        c.to_bits().hash(h);
    }
    format!("{:?}", o.events).hash(h);
    let p = engine.poses();
    format!("{:?}", p.object_pose).hash(h);
    format!("{:?}", p.object_covariance).hash(h);
    format!("{:?}", p.target_pose).hash(h);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let check = args.iter().any(|a| a == "--digest");
    let args: Vec<&String> = args.iter().filter(|a| *a != "--digest").collect();
    let mut cfg = Config::default();
    match args.first().map(|s| s.as_str()) {
        None | Some("defaults") => {}
        Some("paper") => {
            cfg.estimator.measurement_form = MeasurementForm::Ratio;
            cfg.estimator.use_height = false;
            cfg.estimator.adapt_stiffness = false;
        }
        Some(other) => panic!("unknown set-up {other}: defaults or paper"),
    }
    let cycles: u64 = args.get(1).map_or(20_000, |n| n.parse().expect("cycles"));

    cfg.safety.max_duration = 86_400.0;
    let mut engine = Engine::new(cfg);
    let mut t = 0.0;
    for _ in 0..100 {
        t += 0.001;
        engine.step(&sample(t, 0.0));
    }
    let goal = Goal {
        kind: GoalKind::Regulate,
        approach: false,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 86_400.0,
    };
    engine.start_goal(goal).expect("in contact");
    let mut h = DefaultHasher::new();
    for i in 1..=cycles {
        t += 0.001;
        let s = sample(t, 1e-5 * ((i % 100) as f64));
        let o = black_box(engine.step(black_box(&s)));
        if check {
            digest(&mut h, &engine, &o);
        }
    }
    if check {
        println!("{:016x}", h.finish());
    }
}
