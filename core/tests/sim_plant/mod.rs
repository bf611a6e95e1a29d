//! The sim crate's physics (the mock PR2's, sim/src) as the engine's plant
//! in simulated time, for the calibration's closed loop: shared by
//! core/tests/calibrate.rs and core/examples/calibrate.rs. The engine is
//! stepped once per physics tick (1 kHz); its twist is held over the next.
#![allow(dead_code)]

use compliant_pivot_core::calibrate::{CalibrationFailure, CalibrationRequest, CalibrationResult};
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::report::Output;
use compliant_pivot_core::status::UpdateStatus;
use compliant_pivot_core::types::{Twist, Wrench};
use compliant_pivot_sim::{Physics, PhysicsParams, TrueState, TwistFrame};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// The physics tick [s].
pub const DT: f64 = 0.001;

/// What a grasp really is (the truths the calibration must find).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    pub theta_0: f64,
    pub k0: f64,
    pub c3: f64,
    pub tool_mass: f64,
    /// In the end-effector frame (the sim's).
    pub tool_com_ee: [f64; 3],
    pub bias_force: [f64; 3],
    pub bias_torque: [f64; 3],
}

impl Default for Truth {
    fn default() -> Truth {
        Truth {
            theta_0: 0.05,
            k0: 0.17,
            c3: 0.0,
            tool_mass: 0.0,
            tool_com_ee: [0.0; 3],
            bias_force: [0.0; 3],
            bias_torque: [0.0; 3],
        }
    }
}

impl Truth {
    /// The physics of the mock PR2's defaults with this grasp and tool, noise seeded.
    pub fn physics(&self, seed: u64) -> Physics {
        let p = PhysicsParams {
            theta_0: self.theta_0,
            spring_k0: self.k0,
            spring_c3: self.c3,
            tool_mass: self.tool_mass,
            tool_com: self.tool_com_ee,
            sensor_bias_force: self.bias_force,
            sensor_bias_torque: self.bias_torque,
            seed: Some(seed),
            ..PhysicsParams::default()
        };
        Physics::new(p).expect("physics")
    }

    /// The tool's centre of mass in the sensor frame (the node's `sensor.tool_com`),
    /// for the sim's default mount (no rotation, `translation` in the ee frame).
    pub fn tool_com_sensor(&self) -> Vector3<f64> {
        let t = Vector3::from(PhysicsParams::default().sensor_translation);
        Vector3::from(self.tool_com_ee) - t
    }

    /// The secant and tangent stiffness at deflection `d`.
    pub fn secant(&self, d: f64) -> f64 {
        self.k0 * (1.0 + self.c3 * d * d)
    }

    pub fn tangent(&self, d: f64) -> f64 {
        self.k0 * (1.0 + 3.0 * self.c3 * d * d)
    }

    /// `cfg` told this truth, as a user who knew it would: the rest
    /// offset, the stiffness `k0` as the prior and the tool.
    pub fn tell(&self, cfg: &mut Config) {
        let c = self.tool_com_sensor();
        let set = |cfg: &mut Config, k: &str, v: ParamValue| cfg.set(k, &v).expect(k);
        set(cfg, "estimator.theta_0", ParamValue::Double(self.theta_0));
        set(cfg, "estimator.ks_initial", ParamValue::Double(self.k0));
        set(cfg, "sensor.tool_mass", ParamValue::Double(self.tool_mass));
        set(
            cfg,
            "sensor.tool_com",
            ParamValue::DoubleArray(vec![c.x, c.y, c.z]),
        );
    }
}

/// The physics, and the twist held over the next tick.
pub struct Plant {
    pub phys: Physics,
    pub held: Twist,
}

fn iso(p: [f64; 3], q: [f64; 4]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])),
    )
}

impl Plant {
    pub fn new(phys: Physics) -> Plant {
        Plant {
            phys,
            held: Twist::default(),
        }
    }

    /// This tick's sample (the noisy reading).
    pub fn sample(&self) -> Sample {
        let w = self.phys.sensor_wrench(true);
        let (p, q) = self.phys.ee_pose();
        let (sp, sq) = self.phys.surface_pose();
        Sample {
            stamp: self.phys.time,
            wrench: Wrench::new(
                Vector3::new(w[0], w[1], w[2]),
                Vector3::new(w[3], w[4], w[5]),
            ),
            ee_pose: iso(p, q),
            surface_pose: iso(sp, sq),
        }
    }

    pub fn truth(&self) -> TrueState {
        *self.phys.true_state()
    }

    /// One tick: the held twist moves the arm, then the engine sees the
    /// sample and its twist is held for the next tick.
    pub fn tick(&mut self, engine: &mut Engine) -> Output {
        let t = self.held;
        let tw = [
            t.linear.x,
            t.linear.y,
            t.linear.z,
            t.angular.x,
            t.angular.y,
            t.angular.z,
        ];
        self.phys.step(DT, tw, TwistFrame::Base);
        let out = engine.step(&self.sample());
        self.held = out.twist;
        out
    }
}

/// How a calibration run ended.
pub struct Calibrated {
    pub end: Result<CalibrationResult, CalibrationFailure>,
    /// Simulated time from its start to its end [s].
    pub time: f64,
    /// The true state at the working plateau's end (the last one).
    pub truth_at_end: TrueState,
    /// The largest |twist| commanded (linear, angular).
    pub max_speed: (f64, f64),
    /// The estimator's lifecycle transitions during it, and the samples
    /// whose update was not [`UpdateStatus::Calibrating`].
    pub lifecycle_changes: usize,
    pub estimated: usize,
}

/// Start the engine (`warmup` s of samples), calibrate, return how it ended
/// (`None`: refused, or not ended within `limit` s).
pub fn calibrate(
    engine: &mut Engine,
    plant: &mut Plant,
    req: CalibrationRequest,
    limit: f64,
) -> Option<Calibrated> {
    for _ in 0..20 {
        plant.tick(engine);
    }
    let t0 = plant.phys.time;
    let ticket = engine.start_calibration(req).ok()?;
    let mut max_speed: (f64, f64) = (0.0, 0.0);
    let (mut lifecycle_changes, mut estimated) = (0, 0);
    while plant.phys.time - t0 < limit {
        let out = plant.tick(engine);
        max_speed.0 = max_speed.0.max(out.twist.linear.norm());
        max_speed.1 = max_speed.1.max(out.twist.angular.norm());
        lifecycle_changes += usize::from(out.events.lifecycle.is_some());
        if let Some((t, _)) = out.events.ended
            && t == ticket
        {
            return Some(Calibrated {
                end: *engine.last_calibration()?,
                time: plant.phys.time - t0,
                truth_at_end: plant.truth(),
                max_speed,
                lifecycle_changes,
                estimated,
            });
        }
        estimated += usize::from(out.report.update != UpdateStatus::Calibrating);
    }
    None
}

/// A goal's final errors: the estimate against the truth `[x_c, theta_c]`
/// and the truth against the target `[x_c, theta_c, f_c]`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GoalErrors {
    pub ok: bool,
    pub estimate: [f64; 2],
    pub task: [f64; 3],
}

/// A pivoting goal with approach of `duration` s at `(x_d, theta_d, f_d)`.
pub fn goal(
    engine: &mut Engine,
    plant: &mut Plant,
    (x_d, theta_d, f_d): (f64, f64, f64),
    duration: f64,
) -> GoalErrors {
    let g = Goal {
        kind: GoalKind::Pivot,
        approach: true,
        x_d,
        theta_d,
        f_d,
        duration,
    };
    let Ok(ticket) = engine.start_goal(g) else {
        return GoalErrors::default();
    };
    let t0 = plant.phys.time;
    while plant.phys.time - t0 < duration + 40.0 {
        let out = plant.tick(engine);
        if let Some((t, o)) = out.events.ended
            && t == ticket
        {
            let tr = plant.truth();
            let r = &out.report;
            return GoalErrors {
                ok: o.success() && tr.in_contact,
                estimate: [r.x_c - tr.x_c, r.theta_c - tr.theta_c],
                task: [tr.x_c - x_d, tr.theta_c - theta_d, tr.f_c - f_d],
            };
        }
    }
    GoalErrors::default()
}

/// Tare in free space (a node told the truth does this before its goals).
pub fn tare(engine: &mut Engine, plant: &mut Plant) -> bool {
    for _ in 0..20 {
        plant.tick(engine);
    }
    if engine.tare().is_err() {
        return false;
    }
    while engine.taring() {
        plant.tick(engine);
    }
    matches!(engine.last_tare(), Some(Ok(_))) && engine.mode() != Mode::Fault
}
