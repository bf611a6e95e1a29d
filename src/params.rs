//! The node's configuration: one typed [`Config`], every parameter declared
//! once in [`PARAMS`] with its documentation, its validation and whether it may
//! change at run time. Read from a ROS 2 parameter file
//! (`compliant_pivot: ros__parameters: ...` or `/**: ros__parameters: ...`,
//! nested keys become dotted names) and from `-p key:=value` overrides.
//!
//! Defaults are the paper's Table I (DESIGN.md section 4) and the authors'
//! controller settings (section 5). No ROS types here: the node maps
//! [`ParamValue`] to and from `rcl_interfaces`.

use nalgebra::{Vector3, Vector4};
use std::fmt;
use std::path::Path;
use thiserror::Error;

/// A parameter value, as ROS 2 types it.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    DoubleArray(Vec<f64>),
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Integer(i) => write!(f, "{i}"),
            ParamValue::Double(x) => write!(f, "{x}"),
            ParamValue::String(s) => write!(f, "'{s}'"),
            ParamValue::DoubleArray(v) => {
                let items: Vec<String> = v.iter().map(|x| x.to_string()).collect();
                write!(f, "[{}]", items.join(", "))
            }
        }
    }
}

impl ParamValue {
    /// Parse a `-p key:=value` text the way ROS 2 does (as YAML).
    pub fn parse(text: &str) -> Result<ParamValue, String> {
        let v: serde_yaml::Value =
            serde_yaml::from_str(text).map_err(|e| format!("not a YAML value: {e}"))?;
        ParamValue::from_yaml(&v)
    }

    fn from_yaml(v: &serde_yaml::Value) -> Result<ParamValue, String> {
        use serde_yaml::Value as Y;
        match v {
            Y::Bool(b) => Ok(ParamValue::Bool(*b)),
            Y::Number(n) => {
                if let Some(i) = n.as_i64() {
                    Ok(ParamValue::Integer(i))
                } else {
                    n.as_f64()
                        .map(ParamValue::Double)
                        .ok_or_else(|| format!("number {n} out of range"))
                }
            }
            Y::String(s) => Ok(ParamValue::String(s.clone())),
            Y::Sequence(items) => items
                .iter()
                .map(|i| match i {
                    Y::Number(n) => n.as_f64().ok_or_else(|| format!("number {n} out of range")),
                    other => Err(format!("array items must be numbers, got {other:?}")),
                })
                .collect::<Result<Vec<f64>, String>>()
                .map(ParamValue::DoubleArray),
            Y::Null => Err("empty value".into()),
            other => Err(format!("unsupported value {other:?}")),
        }
    }

    fn as_f64(&self) -> Result<f64, String> {
        match self {
            ParamValue::Double(x) => Ok(*x),
            ParamValue::Integer(i) => Ok(*i as f64),
            other => Err(format!("expected a number, got {other}")),
        }
    }

    fn as_bool(&self) -> Result<bool, String> {
        match self {
            ParamValue::Bool(b) => Ok(*b),
            other => Err(format!("expected true or false, got {other}")),
        }
    }

    fn as_str(&self) -> Result<&str, String> {
        match self {
            ParamValue::String(s) => Ok(s),
            other => Err(format!("expected a string, got {other}")),
        }
    }

    fn as_array<const N: usize>(&self) -> Result<[f64; N], String> {
        match self {
            ParamValue::DoubleArray(v) if v.len() == N => {
                let mut out = [0.0; N];
                out.copy_from_slice(v);
                Ok(out)
            }
            ParamValue::DoubleArray(v) => {
                Err(format!("expected {N} numbers, got {} ({self})", v.len()))
            }
            other => Err(format!("expected an array of {N} numbers, got {other}")),
        }
    }
}

/// A configuration error: which key, which value, why.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ParamError {
    #[error("parameter '{key}': {reason}")]
    Invalid { key: String, reason: String },
    #[error("parameter '{key}' is not known{hint}")]
    Unknown { key: String, hint: String },
    #[error("parameter '{key}' is read-only at run time (restart the node to change it)")]
    ReadOnly { key: String },
    #[error("parameter file '{file}': {reason}")]
    File { file: String, reason: String },
}

impl ParamError {
    fn invalid(key: &str, value: &ParamValue, reason: impl fmt::Display) -> ParamError {
        ParamError::Invalid {
            key: key.to_string(),
            reason: format!("value {value}: {reason}"),
        }
    }

    /// The key the error is about, if any.
    pub fn key(&self) -> Option<&str> {
        match self {
            ParamError::Invalid { key, .. }
            | ParamError::Unknown { key, .. }
            | ParamError::ReadOnly { key } => Some(key),
            ParamError::File { .. } => None,
        }
    }
}

/// An axis of a frame, with sign, as written in the parameter file (`x`, `-z`, ...).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    pub index: usize,
    pub sign: f64,
}

impl Axis {
    pub const X: Axis = Axis {
        index: 0,
        sign: 1.0,
    };
    pub const Z: Axis = Axis {
        index: 2,
        sign: 1.0,
    };

    pub fn parse(s: &str) -> Result<Axis, String> {
        let (sign, name) = match s.strip_prefix('-') {
            Some(rest) => (-1.0, rest),
            None => (1.0, s.strip_prefix('+').unwrap_or(s)),
        };
        let index = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return Err(format!("'{s}' is not an axis (x, y, z, -x, -y, -z)")),
        };
        Ok(Axis { index, sign })
    }

    /// The unit vector of this axis in its own frame.
    pub fn unit(&self) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        v[self.index] = self.sign;
        v
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = ["x", "y", "z"][self.index];
        if self.sign < 0.0 {
            write!(f, "-{name}")
        } else {
            write!(f, "{name}")
        }
    }
}

/// Where the end-effector and surface poses come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseSource {
    /// `~/ee_pose` and `~/surface_pose` (PoseStamped).
    Topics,
    /// `/tf` and `/tf_static`, between the configured frames.
    Tf,
}

/// The EKF's first measurement (DESIGN.md section 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementForm {
    /// `y1 = tau_e / fey`, `h1 = dx` (the paper).
    Ratio,
    /// `y1 = tau_e`, `h1 = dx fcy` (no division by the measured force).
    Torque,
}

/// The frame the twist command is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwistFrame {
    Base,
    EndEffector,
}

/// The point whose linear velocity the twist command gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwistPoint {
    EndEffector,
    Grasp,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Frames {
    pub base: String,
    pub end_effector: String,
    pub sensor: String,
    pub surface: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceConfig {
    pub tangent_axis: Axis,
    pub normal_axis: Axis,
    /// Time constant of the low-pass filter on the surface pose [s]; 0: none.
    pub filter_time: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct EndEffectorConfig {
    /// The end-effector axis whose planar angle is `theta_e`.
    pub angle_axis: Axis,
    /// Grasp point in the end-effector frame [m].
    pub grasp_offset: Vector3<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// Sensor frame origin in the end-effector frame [m].
    pub translation: Vector3<f64>,
    /// Sensor frame orientation in the end-effector frame, roll-pitch-yaw [rad].
    pub rotation_rpy: Vector3<f64>,
    /// +1 if the sensor reports the wrench the environment applies to the
    /// robot, -1 if it reports the wrench the robot applies.
    pub sign: f64,
    /// Tool (gripper + object) mass below the sensor [kg], for gravity compensation.
    pub tool_mass: f64,
    /// Tool centre of mass in the sensor frame [m].
    pub tool_com: Vector3<f64>,
    /// Gravity in the base frame [m/s^2].
    pub gravity: Vector3<f64>,
    /// Samples averaged by a tare.
    pub tare_samples: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorConfig {
    pub nominal_rate: f64,
    /// Grasp rest offset `theta_0` [rad]: `tau_e = Ks (theta_c - theta_e + theta_0)`.
    pub theta_0: f64,
    pub measurement_form: MeasurementForm,
    /// Variance of `tau_e / fey`, `theta_e`, `fey` per sample at the nominal rate.
    pub measurement_noise: Vector3<f64>,
    /// Variance of `tau_e` in the torque form (replaces measurement_noise[0]).
    pub torque_noise: f64,
    pub use_height: bool,
    pub height_noise: f64,
    /// Process noise of `xc`, `theta_c`, `fcy` per step at the nominal rate.
    pub process_noise: Vector3<f64>,
    pub adapt_stiffness: bool,
    /// Process noise of `Ks` per step when adapting.
    pub stiffness_noise: f64,
    pub initial_covariance: Vector4<f64>,
    pub ks_initial: f64,
    /// Keep the learnt `Ks` when the filter re-initialises at a new contact.
    pub keep_ks: bool,
    pub ks_min: f64,
    pub ks_max: f64,
    /// Below this `|fey|` [N] the update is skipped: no contact.
    pub contact_force_min: f64,
    /// The filter initialises from the mean of `init_samples` consecutive
    /// samples with `|fey|` above `init_force` [N].
    pub init_force: f64,
    pub init_samples: usize,
    /// Contact lost for longer than this [s] aborts a goal and re-initialises.
    pub contact_loss_time: f64,
    /// Below this `|dx|` [m] the update is skipped: near the singularity.
    pub dx_min: f64,
    /// Reject an update whose NIS exceeds this; 0 disables gating.
    pub nis_gate: f64,
    /// Longest prediction step [s]; a longer gap re-initialises the filter.
    pub max_dt: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    pub regulation_gains: Vector3<f64>,
    pub pivot_gains: Vector3<f64>,
    /// `[f_lower, f_upper]` [N]: pivoting switches to the full controller outside it.
    pub force_guard: [f64; 2],
    /// Per-axis limits of `[xe_dot, ye_dot, theta_e_dot]` [m/s, m/s, rad/s].
    pub max_twist: Vector3<f64>,
    /// Errors smaller than this give no command on that axis.
    pub deadband: Vector3<f64>,
    /// `|dx|` below which the task Jacobian is evaluated at `dx_min` (singularity guard).
    pub dx_min: f64,
    /// Gain holding the position along `k` [1/s].
    pub out_of_plane_position_gain: f64,
    /// Gain holding the orientation about `t` and `n` [1/s].
    pub out_of_plane_orientation_gain: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ApproachConfig {
    pub speed: f64,
    pub force_threshold: f64,
    pub dwell: f64,
    pub timeout: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Timeouts {
    pub wrench: f64,
    pub ee_pose: f64,
    pub surface_pose: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct OutputConfig {
    pub twist_frame: TwistFrame,
    pub twist_point: TwistPoint,
    /// Twist publishing rate [Hz]; 0 publishes with every wrench sample.
    pub twist_rate: f64,
    pub state_rate: f64,
    pub feedback_rate: f64,
    pub markers_rate: f64,
    pub diagnostics_rate: f64,
}

/// The whole configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub frames: Frames,
    pub pose_source: PoseSource,
    pub surface: SurfaceConfig,
    pub end_effector: EndEffectorConfig,
    pub sensor: SensorConfig,
    pub estimator: EstimatorConfig,
    pub controller: ControllerConfig,
    pub approach: ApproachConfig,
    pub timeouts: Timeouts,
    pub output: OutputConfig,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            frames: Frames {
                base: "base_link".into(),
                end_effector: "l_gripper_tool_frame".into(),
                sensor: "l_force_torque_link".into(),
                surface: "table_tag".into(),
            },
            pose_source: PoseSource::Topics,
            surface: SurfaceConfig {
                tangent_axis: Axis::X,
                normal_axis: Axis::Z,
                filter_time: 0.2,
            },
            end_effector: EndEffectorConfig {
                angle_axis: Axis::X,
                grasp_offset: Vector3::zeros(),
            },
            sensor: SensorConfig {
                translation: Vector3::new(-0.18, 0.0, 0.0),
                rotation_rpy: Vector3::zeros(),
                sign: 1.0,
                tool_mass: 0.0,
                tool_com: Vector3::zeros(),
                gravity: Vector3::new(0.0, 0.0, -9.81),
                tare_samples: 200,
            },
            estimator: EstimatorConfig {
                nominal_rate: 1000.0,
                theta_0: 0.0,
                measurement_form: MeasurementForm::Ratio,
                measurement_noise: Vector3::new(200.0, 10.0, 5e3),
                torque_noise: 300.0,
                use_height: false,
                height_noise: 10.0,
                process_noise: Vector3::new(1e-2, 1e-2, 1e-3),
                adapt_stiffness: false,
                stiffness_noise: 3e-5,
                initial_covariance: Vector4::new(0.1, 0.1, 0.1, 1e-5),
                ks_initial: 0.17,
                keep_ks: false,
                ks_min: 0.01,
                ks_max: 10.0,
                contact_force_min: 0.2,
                init_force: 0.5,
                init_samples: 50,
                contact_loss_time: 0.1,
                dx_min: 0.005,
                nis_gate: 0.0,
                max_dt: 0.1,
            },
            controller: ControllerConfig {
                regulation_gains: Vector3::new(1.0, 1.0, 0.7),
                pivot_gains: Vector3::new(0.7, 0.7, 0.0),
                force_guard: [-3.0, -0.5],
                max_twist: Vector3::new(0.1, 0.1, 0.05),
                deadband: Vector3::zeros(),
                dx_min: 0.01,
                out_of_plane_position_gain: 1.0,
                out_of_plane_orientation_gain: 1.0,
            },
            approach: ApproachConfig {
                speed: 0.01,
                force_threshold: 1.0,
                dwell: 0.1,
                timeout: 30.0,
            },
            timeouts: Timeouts {
                wrench: 0.05,
                ee_pose: 0.1,
                surface_pose: 0.5,
            },
            output: OutputConfig {
                twist_frame: TwistFrame::Base,
                twist_point: TwistPoint::EndEffector,
                twist_rate: 0.0,
                state_rate: 100.0,
                feedback_rate: 50.0,
                markers_rate: 10.0,
                diagnostics_rate: 1.0,
            },
        }
    }
}

/// One declared parameter.
pub struct ParamDef {
    pub name: &'static str,
    pub doc: &'static str,
    /// May change with `ros2 param set` while the node runs.
    pub runtime: bool,
    get: fn(&Config) -> ParamValue,
    set: fn(&mut Config, &ParamValue) -> Result<(), String>,
}

impl ParamDef {
    pub fn get(&self, cfg: &Config) -> ParamValue {
        (self.get)(cfg)
    }
}

// --- value checks used by the table -------------------------------------------------

fn positive(x: f64) -> Result<f64, String> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err("must be a finite number > 0".into())
    }
}

fn non_negative(x: f64) -> Result<f64, String> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err("must be a finite number >= 0".into())
    }
}

fn finite(x: f64) -> Result<f64, String> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err("must be finite".into())
    }
}

fn all<const N: usize>(
    v: [f64; N],
    check: fn(f64) -> Result<f64, String>,
) -> Result<[f64; N], String> {
    for (i, x) in v.iter().enumerate() {
        check(*x).map_err(|e| format!("item {i}: {e}"))?;
    }
    Ok(v)
}

fn non_empty(s: &str) -> Result<String, String> {
    if s.trim().is_empty() {
        Err("must not be empty".into())
    } else {
        Ok(s.to_string())
    }
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}

fn arr3(v: &Vector3<f64>) -> ParamValue {
    ParamValue::DoubleArray(v.iter().copied().collect())
}

fn s(x: &str) -> ParamValue {
    ParamValue::String(x.to_string())
}

macro_rules! p {
    ($name:literal, $runtime:literal, $doc:literal, |$c:ident| $get:expr, |$m:ident, $v:ident| $set:expr) => {
        ParamDef {
            name: $name,
            doc: $doc,
            runtime: $runtime,
            get: |$c: &Config| $get,
            set: |$m: &mut Config, $v: &ParamValue| {
                $set;
                Ok(())
            },
        }
    };
}

/// Every parameter of the node, declared once.
pub static PARAMS: &[ParamDef] = &[
    // frames and sources (read-only: they decide the node's subscriptions)
    p!(
        "frames.base",
        false,
        "Base frame: poses and the twist command are expressed in it.",
        |c| s(&c.frames.base),
        |m, v| m.frames.base = non_empty(v.as_str()?)?
    ),
    p!(
        "frames.end_effector",
        false,
        "End-effector (tool) frame; the twist is the velocity of its origin.",
        |c| s(&c.frames.end_effector),
        |m, v| m.frames.end_effector = non_empty(v.as_str()?)?
    ),
    p!(
        "frames.sensor",
        false,
        "F/T sensor frame (the wrench header frame_id is checked against it).",
        |c| s(&c.frames.sensor),
        |m, v| m.frames.sensor = non_empty(v.as_str()?)?
    ),
    p!(
        "frames.surface",
        false,
        "Surface (tag) frame, followed live.",
        |c| s(&c.frames.surface),
        |m, v| m.frames.surface = non_empty(v.as_str()?)?
    ),
    p!(
        "pose_source",
        false,
        "Where poses come from: 'topics' (~/ee_pose, ~/surface_pose) or 'tf' (/tf, /tf_static).",
        |c| s(match c.pose_source {
            PoseSource::Topics => "topics",
            PoseSource::Tf => "tf",
        }),
        |m, v| m.pose_source = match v.as_str()? {
            "topics" => PoseSource::Topics,
            "tf" => PoseSource::Tf,
            other => return Err(format!("'{other}' is not 'topics' or 'tf'")),
        }
    ),
    p!(
        "surface.tangent_axis",
        false,
        "Surface-frame axis used as the tangent t (x, y, z, -x, -y, -z).",
        |c| s(&c.surface.tangent_axis.to_string()),
        |m, v| m.surface.tangent_axis = Axis::parse(v.as_str()?)?
    ),
    p!(
        "surface.normal_axis",
        false,
        "Surface-frame axis used as the normal n, pointing out of the surface.",
        |c| s(&c.surface.normal_axis.to_string()),
        |m, v| m.surface.normal_axis = Axis::parse(v.as_str()?)?
    ),
    p!(
        "surface.filter_time",
        true,
        "Time constant of the low-pass filter on the surface (tag) pose [s]; 0 disables (tag jitter then reaches the estimate).",
        |c| ParamValue::Double(c.surface.filter_time),
        |m, v| m.surface.filter_time = non_negative(v.as_f64()?)?
    ),
    p!(
        "end_effector.angle_axis",
        false,
        "End-effector axis whose planar angle to t is theta_e.",
        |c| s(&c.end_effector.angle_axis.to_string()),
        |m, v| m.end_effector.angle_axis = Axis::parse(v.as_str()?)?
    ),
    p!(
        "end_effector.grasp_offset",
        false,
        "Grasp point (on the fingertip axis) in the end-effector frame [m].",
        |c| arr3(&c.end_effector.grasp_offset),
        |m, v| m.end_effector.grasp_offset = v3(all(v.as_array()?, finite)?)
    ),
    p!(
        "sensor.translation",
        false,
        "F/T sensor origin in the end-effector frame [m].",
        |c| arr3(&c.sensor.translation),
        |m, v| m.sensor.translation = v3(all(v.as_array()?, finite)?)
    ),
    p!(
        "sensor.rotation_rpy",
        false,
        "F/T sensor orientation in the end-effector frame, roll pitch yaw [rad].",
        |c| arr3(&c.sensor.rotation_rpy),
        |m, v| m.sensor.rotation_rpy = v3(all(v.as_array()?, finite)?)
    ),
    p!(
        "sensor.sign",
        false,
        "+1: the sensor reports the wrench on the robot; -1: the wrench the robot applies.",
        |c| ParamValue::Double(c.sensor.sign),
        |m, v| m.sensor.sign = match v.as_f64()? {
            x if x == 1.0 || x == -1.0 => x,
            _ => return Err("must be 1 or -1".into()),
        }
    ),
    p!(
        "sensor.tool_mass",
        true,
        "Mass below the sensor for gravity compensation [kg]; 0 relies on the tare.",
        |c| ParamValue::Double(c.sensor.tool_mass),
        |m, v| m.sensor.tool_mass = non_negative(v.as_f64()?)?
    ),
    p!(
        "sensor.tool_com",
        true,
        "Tool centre of mass in the sensor frame [m].",
        |c| arr3(&c.sensor.tool_com),
        |m, v| m.sensor.tool_com = v3(all(v.as_array()?, finite)?)
    ),
    p!(
        "sensor.gravity",
        false,
        "Gravity in the base frame [m/s^2].",
        |c| arr3(&c.sensor.gravity),
        |m, v| m.sensor.gravity = v3(all(v.as_array()?, finite)?)
    ),
    p!(
        "sensor.tare_samples",
        true,
        "Wrench samples averaged by a tare.",
        |c| ParamValue::Integer(c.sensor.tare_samples as i64),
        |m, v| m.sensor.tare_samples = match v {
            ParamValue::Integer(i) if (1..=100_000).contains(i) => *i as usize,
            _ => return Err("must be an integer from 1 to 100000".into()),
        }
    ),
    // estimator
    p!(
        "estimator.nominal_rate",
        false,
        "Rate the per-step noise values are given at [Hz] (Table I: 1000).",
        |c| ParamValue::Double(c.estimator.nominal_rate),
        |m, v| m.estimator.nominal_rate = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.theta_0",
        true,
        "Grasp rest offset theta_0 [rad] (0 for a grasp taken at rest).",
        |c| ParamValue::Double(c.estimator.theta_0),
        |m, v| m.estimator.theta_0 = finite(v.as_f64()?)?
    ),
    p!(
        "estimator.measurement_form",
        true,
        "'ratio' (y1 = tau_e/fey, the paper) or 'torque' (y1 = tau_e).",
        |c| s(match c.estimator.measurement_form {
            MeasurementForm::Ratio => "ratio",
            MeasurementForm::Torque => "torque",
        }),
        |m, v| m.estimator.measurement_form = match v.as_str()? {
            "ratio" => MeasurementForm::Ratio,
            "torque" => MeasurementForm::Torque,
            other => return Err(format!("'{other}' is not 'ratio' or 'torque'")),
        }
    ),
    p!(
        "estimator.measurement_noise",
        true,
        "Measurement noise variances of [tau_e/fey, theta_e, fey] per sample (Table I: 200, 10, 5000).",
        |c| arr3(&c.estimator.measurement_noise),
        |m, v| m.estimator.measurement_noise = v3(all(v.as_array()?, positive)?)
    ),
    p!(
        "estimator.torque_noise",
        true,
        "Measurement noise variance of tau_e in the 'torque' form.",
        |c| ParamValue::Double(c.estimator.torque_noise),
        |m, v| m.estimator.torque_noise = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.use_height",
        true,
        "Add the grasp height ye as a fourth measurement (h4 = dx tan theta_c).",
        |c| ParamValue::Bool(c.estimator.use_height),
        |m, v| m.estimator.use_height = v.as_bool()?
    ),
    p!(
        "estimator.height_noise",
        true,
        "Measurement noise variance of the height measurement.",
        |c| ParamValue::Double(c.estimator.height_noise),
        |m, v| m.estimator.height_noise = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.process_noise",
        true,
        "Process noise variances of [xc, theta_c, fcy] per step (Table I: 1e-2, 1e-2, 1e-3).",
        |c| arr3(&c.estimator.process_noise),
        |m, v| m.estimator.process_noise = v3(all(v.as_array()?, non_negative)?)
    ),
    p!(
        "estimator.adapt_stiffness",
        true,
        "Adapt Ks online (a random walk with stiffness_noise).",
        |c| ParamValue::Bool(c.estimator.adapt_stiffness),
        |m, v| m.estimator.adapt_stiffness = v.as_bool()?
    ),
    p!(
        "estimator.stiffness_noise",
        true,
        "Process noise variance of Ks per step when adapting (Table I: 3e-5).",
        |c| ParamValue::Double(c.estimator.stiffness_noise),
        |m, v| m.estimator.stiffness_noise = non_negative(v.as_f64()?)?
    ),
    p!(
        "estimator.initial_covariance",
        true,
        "Initial covariance diagonal of [xc, theta_c, fcy, Ks] (authors: 0.1, 0.1, 0.1, 1e-5).",
        |c| ParamValue::DoubleArray(c.estimator.initial_covariance.iter().copied().collect()),
        |m, v| m.estimator.initial_covariance = Vector4::from(all::<4>(v.as_array()?, positive)?)
    ),
    p!(
        "estimator.ks_initial",
        true,
        "Initial grasp stiffness Ks [N m/rad] (Table I: 0.17).",
        |c| ParamValue::Double(c.estimator.ks_initial),
        |m, v| m.estimator.ks_initial = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.keep_ks",
        true,
        "Keep the learnt Ks when the filter re-initialises at a new contact (same grasp); false starts every contact from ks_initial.",
        |c| ParamValue::Bool(c.estimator.keep_ks),
        |m, v| m.estimator.keep_ks = v.as_bool()?
    ),
    p!(
        "estimator.ks_min",
        true,
        "Lower bound of the Ks estimate [N m/rad].",
        |c| ParamValue::Double(c.estimator.ks_min),
        |m, v| m.estimator.ks_min = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.ks_max",
        true,
        "Upper bound of the Ks estimate [N m/rad].",
        |c| ParamValue::Double(c.estimator.ks_max),
        |m, v| m.estimator.ks_max = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.contact_force_min",
        true,
        "|fey| below which there is no contact and the update is skipped [N].",
        |c| ParamValue::Double(c.estimator.contact_force_min),
        |m, v| m.estimator.contact_force_min = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.init_force",
        true,
        "|fey| above which samples count towards initialisation [N].",
        |c| ParamValue::Double(c.estimator.init_force),
        |m, v| m.estimator.init_force = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.init_samples",
        true,
        "Consecutive in-contact samples averaged to initialise the filter (section 4).",
        |c| ParamValue::Integer(c.estimator.init_samples as i64),
        |m, v| m.estimator.init_samples = match v {
            ParamValue::Integer(i) if (1..=10_000).contains(i) => *i as usize,
            _ => return Err("must be an integer from 1 to 10000".into()),
        }
    ),
    p!(
        "estimator.contact_loss_time",
        true,
        "Contact lost for longer than this [s] aborts the goal and re-initialises the filter.",
        |c| ParamValue::Double(c.estimator.contact_loss_time),
        |m, v| m.estimator.contact_loss_time = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.dx_min",
        true,
        "|dx| below which the update is skipped (singularity) [m].",
        |c| ParamValue::Double(c.estimator.dx_min),
        |m, v| m.estimator.dx_min = positive(v.as_f64()?)?
    ),
    p!(
        "estimator.nis_gate",
        true,
        "Reject updates whose normalised innovation squared exceeds this; 0 disables.",
        |c| ParamValue::Double(c.estimator.nis_gate),
        |m, v| m.estimator.nis_gate = non_negative(v.as_f64()?)?
    ),
    p!(
        "estimator.max_dt",
        true,
        "Longest step between samples [s]; a longer gap re-initialises the estimator.",
        |c| ParamValue::Double(c.estimator.max_dt),
        |m, v| m.estimator.max_dt = positive(v.as_f64()?)?
    ),
    // controller
    p!(
        "controller.regulation_gains",
        true,
        "Gamma for regulation, [xc, theta_c, fcy] [1/s] (paper: 1.0, 1.0, 0.7).",
        |c| arr3(&c.controller.regulation_gains),
        |m, v| m.controller.regulation_gains = v3(all(v.as_array()?, positive)?)
    ),
    p!(
        "controller.pivot_gains",
        true,
        "Gamma for pivoting [1/s] (paper: 0.7, 0.7, 0); the force gain is used only by the guard.",
        |c| arr3(&c.controller.pivot_gains),
        |m, v| m.controller.pivot_gains = v3(all(v.as_array()?, non_negative)?)
    ),
    p!(
        "controller.force_guard",
        true,
        "[f_lower, f_upper] [N]: pivoting uses the full controller while the force estimate is outside.",
        |c| ParamValue::DoubleArray(c.controller.force_guard.to_vec()),
        |m, v| m.controller.force_guard = all(v.as_array()?, finite)?
    ),
    p!(
        "controller.max_twist",
        true,
        "Limits of [xe_dot, ye_dot, theta_e_dot] [m/s, m/s, rad/s]; the command is scaled as a whole.",
        |c| arr3(&c.controller.max_twist),
        |m, v| m.controller.max_twist = v3(all(v.as_array()?, positive)?)
    ),
    p!(
        "controller.deadband",
        true,
        "Task errors below these give no command on that axis [m, rad, N].",
        |c| arr3(&c.controller.deadband),
        |m, v| m.controller.deadband = v3(all(v.as_array()?, non_negative)?)
    ),
    p!(
        "controller.dx_min",
        true,
        "Singularity guard: Jt^-1 is evaluated with |dx| at least this [m].",
        |c| ParamValue::Double(c.controller.dx_min),
        |m, v| m.controller.dx_min = positive(v.as_f64()?)?
    ),
    p!(
        "controller.out_of_plane_position_gain",
        true,
        "Gain holding the position along k [1/s].",
        |c| ParamValue::Double(c.controller.out_of_plane_position_gain),
        |m, v| m.controller.out_of_plane_position_gain = non_negative(v.as_f64()?)?
    ),
    p!(
        "controller.out_of_plane_orientation_gain",
        true,
        "Gain holding the orientation about t and n [1/s].",
        |c| ParamValue::Double(c.controller.out_of_plane_orientation_gain),
        |m, v| m.controller.out_of_plane_orientation_gain = non_negative(v.as_f64()?)?
    ),
    // approach
    p!(
        "approach.speed",
        true,
        "Approach speed along -n [m/s].",
        |c| ParamValue::Double(c.approach.speed),
        |m, v| m.approach.speed = positive(v.as_f64()?)?
    ),
    p!(
        "approach.force_threshold",
        true,
        "Normal force that means contact [N] (paper: 1).",
        |c| ParamValue::Double(c.approach.force_threshold),
        |m, v| m.approach.force_threshold = positive(v.as_f64()?)?
    ),
    p!(
        "approach.dwell",
        true,
        "Time the force must stay above the threshold [s] (authors: 0.1).",
        |c| ParamValue::Double(c.approach.dwell),
        |m, v| m.approach.dwell = non_negative(v.as_f64()?)?
    ),
    p!(
        "approach.timeout",
        true,
        "Give up the approach after this long [s].",
        |c| ParamValue::Double(c.approach.timeout),
        |m, v| m.approach.timeout = positive(v.as_f64()?)?
    ),
    // safety
    p!(
        "timeouts.wrench",
        true,
        "Wrench older than this [s] stops the robot (zero twist, goal aborted).",
        |c| ParamValue::Double(c.timeouts.wrench),
        |m, v| m.timeouts.wrench = positive(v.as_f64()?)?
    ),
    p!(
        "timeouts.ee_pose",
        true,
        "End-effector pose older than this [s] stops the robot.",
        |c| ParamValue::Double(c.timeouts.ee_pose),
        |m, v| m.timeouts.ee_pose = positive(v.as_f64()?)?
    ),
    p!(
        "timeouts.surface_pose",
        true,
        "Surface pose older than this [s] stops the robot.",
        |c| ParamValue::Double(c.timeouts.surface_pose),
        |m, v| m.timeouts.surface_pose = positive(v.as_f64()?)?
    ),
    // output
    p!(
        "output.twist_frame",
        false,
        "Frame of the twist command: 'base' or 'end_effector'.",
        |c| s(match c.output.twist_frame {
            TwistFrame::Base => "base",
            TwistFrame::EndEffector => "end_effector",
        }),
        |m, v| m.output.twist_frame = match v.as_str()? {
            "base" => TwistFrame::Base,
            "end_effector" => TwistFrame::EndEffector,
            other => return Err(format!("'{other}' is not 'base' or 'end_effector'")),
        }
    ),
    p!(
        "output.twist_point",
        false,
        "Point whose velocity the twist gives: 'end_effector' (frame origin) or 'grasp'.",
        |c| s(match c.output.twist_point {
            TwistPoint::EndEffector => "end_effector",
            TwistPoint::Grasp => "grasp",
        }),
        |m, v| m.output.twist_point = match v.as_str()? {
            "end_effector" => TwistPoint::EndEffector,
            "grasp" => TwistPoint::Grasp,
            other => return Err(format!("'{other}' is not 'end_effector' or 'grasp'")),
        }
    ),
    p!(
        "output.twist_rate",
        false,
        "Twist publishing rate [Hz]; 0 publishes with every wrench sample.",
        |c| ParamValue::Double(c.output.twist_rate),
        |m, v| m.output.twist_rate = non_negative(v.as_f64()?)?
    ),
    p!(
        "output.state_rate",
        false,
        "~/state, ~/object_pose and ~/contact_wrench rate [Hz]; 0: every sample.",
        |c| ParamValue::Double(c.output.state_rate),
        |m, v| m.output.state_rate = non_negative(v.as_f64()?)?
    ),
    p!(
        "output.feedback_rate",
        false,
        "Action feedback rate [Hz].",
        |c| ParamValue::Double(c.output.feedback_rate),
        |m, v| m.output.feedback_rate = positive(v.as_f64()?)?
    ),
    p!(
        "output.markers_rate",
        false,
        "~/markers rate [Hz].",
        |c| ParamValue::Double(c.output.markers_rate),
        |m, v| m.output.markers_rate = positive(v.as_f64()?)?
    ),
    p!(
        "output.diagnostics_rate",
        false,
        "/diagnostics rate [Hz].",
        |c| ParamValue::Double(c.output.diagnostics_rate),
        |m, v| m.output.diagnostics_rate = positive(v.as_f64()?)?
    ),
];

/// The declaration of `name`, if there is one.
pub fn find(name: &str) -> Option<&'static ParamDef> {
    PARAMS.iter().find(|p| p.name == name)
}

/// Edit distance, for "did you mean" hints.
fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

fn unknown(key: &str) -> ParamError {
    let hint = PARAMS
        .iter()
        .map(|p| (levenshtein(key, p.name), p.name))
        .min()
        .filter(|(d, _)| *d <= 3.max(key.len() / 4))
        .map(|(_, name)| format!(" (did you mean '{name}'?)"))
        .unwrap_or_default();
    ParamError::Unknown {
        key: key.to_string(),
        hint,
    }
}

impl Config {
    /// The value of a declared parameter.
    pub fn get(&self, name: &str) -> Option<ParamValue> {
        find(name).map(|p| p.get(self))
    }

    /// Set one parameter, validating it alone and then the whole configuration;
    /// on error `self` is unchanged.
    pub fn set(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        let def = find(name).ok_or_else(|| unknown(name))?;
        let mut next = self.clone();
        (def.set)(&mut next, value).map_err(|r| ParamError::invalid(name, value, r))?;
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// Like [`Config::set`], but refuses parameters that may not change at run time.
    pub fn set_at_runtime(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        let def = find(name).ok_or_else(|| unknown(name))?;
        if !def.runtime {
            return Err(ParamError::ReadOnly {
                key: name.to_string(),
            });
        }
        self.set(name, value)
    }

    /// Set several parameters at once (a file, or a batch of overrides):
    /// each is checked alone, then the result as a whole.
    pub fn set_many(&mut self, items: &[(String, ParamValue)]) -> Result<(), ParamError> {
        let mut next = self.clone();
        for (name, value) in items {
            let def = find(name).ok_or_else(|| unknown(name))?;
            (def.set)(&mut next, value).map_err(|r| ParamError::invalid(name, value, r))?;
        }
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// Checks across parameters; single values are checked by their setters.
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |key: &str, value: ParamValue, reason: &str| {
            Err(ParamError::invalid(key, &value, reason))
        };
        let e = &self.estimator;
        if e.ks_min >= e.ks_max {
            return bad(
                "estimator.ks_max",
                ParamValue::Double(e.ks_max),
                "must be greater than estimator.ks_min",
            );
        }
        if !(e.ks_min..=e.ks_max).contains(&e.ks_initial) {
            return bad(
                "estimator.ks_initial",
                ParamValue::Double(e.ks_initial),
                "must lie within [estimator.ks_min, estimator.ks_max]",
            );
        }
        let g = self.controller.force_guard;
        if g[0] >= g[1] {
            return bad(
                "controller.force_guard",
                ParamValue::DoubleArray(g.to_vec()),
                "f_lower must be below f_upper",
            );
        }
        if self.surface.tangent_axis.index == self.surface.normal_axis.index {
            return bad(
                "surface.normal_axis",
                s(&self.surface.normal_axis.to_string()),
                "must be a different axis from surface.tangent_axis",
            );
        }
        if e.init_force <= e.contact_force_min {
            return bad(
                "estimator.init_force",
                ParamValue::Double(e.init_force),
                "must exceed estimator.contact_force_min",
            );
        }
        if self.approach.force_threshold <= e.contact_force_min {
            return bad(
                "approach.force_threshold",
                ParamValue::Double(self.approach.force_threshold),
                "must exceed estimator.contact_force_min, or contact is declared before the estimator sees it",
            );
        }
        Ok(())
    }

    /// Read a ROS 2 parameter file, taking the section for the node `node_fqn`
    /// (e.g. `/left_arm/compliant_pivot`): `/**`, `/**/name`, `name`, `/name`
    /// and the full name all match, applied in that order so the most specific wins.
    pub fn from_file(path: &Path, node_fqn: &str) -> Result<Config, ParamError> {
        let mut cfg = Config::default();
        cfg.apply_file(path, node_fqn)?;
        Ok(cfg)
    }

    /// Apply a ROS 2 parameter file on top of this configuration.
    pub fn apply_file(&mut self, path: &Path, node_fqn: &str) -> Result<(), ParamError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ParamError::File {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        let items = parse_param_file(&text, node_fqn).map_err(|reason| ParamError::File {
            file: file.clone(),
            reason,
        })?;
        self.set_many(&items).map_err(|e| ParamError::File {
            file,
            reason: e.to_string(),
        })
    }
}

/// The `(name, value)` pairs a ROS 2 parameter file gives the node `node_fqn`.
pub fn parse_param_file(text: &str, node_fqn: &str) -> Result<Vec<(String, ParamValue)>, String> {
    let doc: serde_yaml::Value =
        serde_yaml::from_str(text).map_err(|e| format!("not valid YAML: {e}"))?;
    let top = match &doc {
        serde_yaml::Value::Mapping(m) => m,
        serde_yaml::Value::Null => return Ok(Vec::new()),
        _ => return Err("the top level must be a mapping of node names".into()),
    };
    let fqn = if node_fqn.starts_with('/') {
        node_fqn.to_string()
    } else {
        format!("/{node_fqn}")
    };
    let name = fqn.rsplit('/').next().unwrap_or("").to_string();
    // Most general first, so later (more specific) sections override.
    let mut patterns = vec![
        "/**".to_string(),
        format!("/**/{name}"),
        name.clone(),
        format!("/{name}"),
        fqn.clone(),
    ];
    patterns.dedup();
    let mut out = Vec::new();
    let mut matched = false;
    for pattern in patterns.iter() {
        for (k, v) in top {
            let Some(key) = k.as_str() else {
                return Err(format!("node name {k:?} is not a string"));
            };
            if key != pattern {
                continue;
            }
            matched = true;
            let params = v
                .get("ros__parameters")
                .ok_or_else(|| format!("section '{key}' has no 'ros__parameters'"))?;
            flatten("", params, &mut out)?;
        }
    }
    if !matched && !top.is_empty() {
        let names: Vec<String> = top
            .keys()
            .filter_map(|k| k.as_str().map(String::from))
            .collect();
        return Err(format!(
            "no section for node '{fqn}' (found: {}); use '{name}:' or '/**:'",
            names.join(", ")
        ));
    }
    Ok(out)
}

fn flatten(
    prefix: &str,
    v: &serde_yaml::Value,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<(), String> {
    match v {
        serde_yaml::Value::Mapping(m) => {
            for (k, child) in m {
                let k = k
                    .as_str()
                    .ok_or_else(|| format!("key {k:?} under '{prefix}' is not a string"))?;
                let name = if prefix.is_empty() {
                    k.to_string()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, child, out)?;
            }
            Ok(())
        }
        serde_yaml::Value::Null if prefix.is_empty() => Ok(()),
        other => {
            let value =
                ParamValue::from_yaml(other).map_err(|e| format!("parameter '{prefix}': {e}"))?;
            out.push((prefix.to_string(), value));
            Ok(())
        }
    }
}

/// A Markdown table of every parameter: name, default, run-time settable, meaning.
pub fn reference_table() -> String {
    let d = Config::default();
    let mut out = String::from("| parameter | default | runtime | meaning |\n|---|---|---|---|\n");
    for p in PARAMS {
        out.push_str(&format!(
            "| `{}` | `{}` | {} | {} |\n",
            p.name,
            p.get(&d),
            if p.runtime { "yes" } else { "no" },
            p.doc
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_default_round_trips_through_its_setter() {
        let d = Config::default();
        d.validate().unwrap();
        for p in PARAMS {
            let mut c = d.clone();
            c.set(p.name, &p.get(&d))
                .unwrap_or_else(|e| panic!("{}: {e}", p.name));
            assert_eq!(c, d, "{}", p.name);
        }
    }

    #[test]
    fn names_are_unique() {
        for (i, a) in PARAMS.iter().enumerate() {
            assert!(
                PARAMS[i + 1..].iter().all(|b| b.name != a.name),
                "{}",
                a.name
            );
        }
    }
}
