//! The set-up shared by `benches/cycle.rs` and `examples/cycle_count.rs`:
//! one consistent in-contact sample, the paper's estimator, and an engine
//! regulating (the same cycle measured by time and by instruction count).

use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::modes::{Goal, GoalKind};
use compliant_pivot_core::params::{Config, MeasurementForm, WrenchNoise};
use compliant_pivot_core::types::Wrench;
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

/// A consistent in-contact sample: bar of 0.12 m at 0.85 rad, spring 0.17 N m/rad.
pub fn sample(stamp: f64, wiggle: f64) -> Sample {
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

/// The 100 samples the measured cycles go through (`wiggle` of 0 to 99 um
/// along the surface), built before measuring: the harness's trigonometry
/// is not the cycle's. Sample `i` of a run is `ring[i % 100]` stamped anew.
pub fn ring() -> Vec<Sample> {
    (0..100).map(|i| sample(0.0, 1e-5 * i as f64)).collect()
}

/// The paper's estimator (config/paper.yaml) over the defaults.
pub fn paper_config() -> Config {
    let mut paper = Config::default();
    paper.estimator.measurement_form = MeasurementForm::Ratio;
    paper.estimator.use_height = false;
    paper.estimator.adapt_stiffness = false;
    // config/paper.yaml now also fixes the noise: Table I's, not adapted.
    paper.estimator.wrench_noise = WrenchNoise::Parameters;
    paper.estimator.noise_scale_max = 1.0;
    paper
}

/// An engine with `cfg` regulating from 100 in-contact samples on, then
/// regulating past `health.nis_warmup_time` so that the measured cycles are
/// the settled ones (the NIS check and the noise adaptation run only then);
/// returns it and the last sample's stamp. The longest goal the envelope
/// allows (a day of 1 kHz samples), so every measured cycle is one of regulation.
pub fn regulating(mut cfg: Config) -> (Engine, f64) {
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
    let ring = ring();
    let settle = ((engine.config().health.nis_warmup_time + 0.5) / 0.001) as usize;
    for i in 0..settle {
        t += 0.001;
        let mut s = ring[i % ring.len()];
        s.stamp = t;
        engine.step(&s);
    }
    assert!(engine.active_goal().is_some(), "{:?}", engine.report());
    (engine, t)
}
