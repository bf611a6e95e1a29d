//! One full cycle of the library: measurement forming + EKF predict + update +
//! controller + 3D twist, as the node runs it per wrench sample (1 kHz).
//! Target: at most 2 us a cycle (README records the figure).

use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::modes::{Goal, GoalKind};
use compliant_pivot_core::params::{Config, MeasurementForm};
use compliant_pivot_core::types::Wrench;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use std::hint::black_box;

/// A consistent in-contact sample: bar of 0.12 m at 0.85 rad, spring 0.17 N m/rad.
fn sample(stamp: f64, wiggle: f64) -> Sample {
    let (xe, ye, th_e) = (0.26 + wiggle, 0.09, 1.1);
    let l: f64 = 0.12;
    let th_c = (ye / l).asin();
    let dx = l * th_c.cos();
    let tau = 0.17 * (th_c - th_e);
    let fcy = tau / dx;
    let k = Unit::new_normalize(-Vector3::y());
    // The tool frame of a real gripper: its x towards the tip, so its -x
    // (the default angle axis) at theta_e.
    let ee = Isometry3::from_parts(
        Translation3::new(xe, 0.0, ye),
        UnitQuaternion::from_axis_angle(&k, th_e)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
    );
    // Environment on robot at the grasp point: F = -fcy z, M = tau k; moved to
    // the sensor 0.18 m behind along the tool's -x, expressed in the sensor frame.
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

fn cycle(c: &mut Criterion) {
    let mut paper = Config::default();
    paper.estimator.measurement_form = MeasurementForm::Ratio;
    paper.estimator.use_height = false;
    paper.estimator.adapt_stiffness = false;
    for (name, cfg) in [
        (
            "full cycle, defaults (forming + predict + update + control)",
            Config::default(),
        ),
        (
            "full cycle, the paper's estimator (config/paper.yaml)",
            paper,
        ),
    ] {
        bench_one(c, name, cfg);
    }
}

fn bench_one(c: &mut Criterion, name: &str, mut cfg: Config) {
    // The longest goal the envelope allows (a day of 1 kHz samples: more than
    // criterion runs), so every measured cycle is one of regulation.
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
    let mut i = 0u64;
    c.bench_function(name, |b| {
        b.iter(|| {
            i += 1;
            t += 0.001;
            let s = sample(t, 1e-5 * ((i % 100) as f64));
            black_box(engine.step(black_box(&s)))
        })
    });
}

criterion_group!(benches, cycle);
criterion_main!(benches);
