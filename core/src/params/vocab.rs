//! The words of the configuration: axes and the few choices a parameter can
//! name. Each word is mapped once, in its [`param_choice!`] or `impl`.

use super::value::{ParamKind, ParamType, ParamValue};
use crate::model::MeasurementForm;
use crate::param_choice;
use nalgebra::Vector3;
use std::fmt;

/// An axis of a frame, with sign, as written in a parameter file (`x`, `-z`, ...).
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
    pub const NEG_X: Axis = Axis {
        index: 0,
        sign: -1.0,
    };
    pub const Z: Axis = Axis {
        index: 2,
        sign: 1.0,
    };
    const WORDS: &'static [&'static str] = &["x", "y", "z", "-x", "-y", "-z"];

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

impl ParamType for Axis {
    const KIND: ParamKind = ParamKind::String;
    fn to_value(&self) -> ParamValue {
        ParamValue::String(self.to_string())
    }
    fn from_value(v: &ParamValue) -> Result<Axis, String> {
        match v {
            ParamValue::String(s) => Axis::parse(s),
            _ => Err("expected a string".into()),
        }
    }
    fn choices() -> &'static [&'static str] {
        Axis::WORDS
    }
}

impl ParamType for MeasurementForm {
    const KIND: ParamKind = ParamKind::String;
    fn to_value(&self) -> ParamValue {
        ParamValue::String(
            match self {
                MeasurementForm::Ratio => "ratio",
                MeasurementForm::Torque => "torque",
            }
            .into(),
        )
    }
    fn from_value(v: &ParamValue) -> Result<MeasurementForm, String> {
        match v {
            ParamValue::String(s) if s == "ratio" => Ok(MeasurementForm::Ratio),
            ParamValue::String(s) if s == "torque" => Ok(MeasurementForm::Torque),
            _ => Err(format!("must be one of {:?}", Self::choices())),
        }
    }
    fn choices() -> &'static [&'static str] {
        &["ratio", "torque"]
    }
}

param_choice! {
    /// Where the end-effector and surface poses come from.
    pub enum PoseSource {
        /// `~/ee_pose` and `~/surface_pose` (PoseStamped).
        Topics = "topics",
        /// `/tf` and `/tf_static`, between the configured frames.
        Tf = "tf",
    }
}

param_choice! {
    /// The frame the twist command is expressed in.
    pub enum TwistFrame {
        Base = "base",
        EndEffector = "end_effector",
    }
}

param_choice! {
    /// The point whose linear velocity the twist command gives.
    pub enum TwistPoint {
        EndEffector = "end_effector",
        Grasp = "grasp",
    }
}

param_choice! {
    /// Where the noise of the wrench rows of the measurement comes from.
    pub enum WrenchNoise {
        /// `sensor.noise_covariance` (measured at every tare) mapped through
        /// the measurement's linear map, cross terms included.
        Sensor = "sensor",
        /// `estimator.torque_variance` or `measurement_variance[0]`, and
        /// `measurement_variance[2]`, per sample at `estimator.nominal_rate`
        /// (the paper's Table I: config/paper.yaml).
        Parameters = "parameters",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_parse_with_either_sign_and_print_back() {
        for (word, index, sign) in [
            ("x", 0, 1.0),
            ("y", 1, 1.0),
            ("z", 2, 1.0),
            ("-x", 0, -1.0),
            ("-y", 1, -1.0),
            ("-z", 2, -1.0),
            ("+y", 1, 1.0),
        ] {
            let a = Axis::parse(word).unwrap();
            assert_eq!(a, Axis { index, sign }, "{word}");
            let mut unit = Vector3::zeros();
            unit[index] = sign;
            assert_eq!(a.unit(), unit, "{word}");
            assert_eq!(a.to_string(), word.trim_start_matches('+'));
            assert_eq!(Axis::from_value(&a.to_value()), Ok(a));
        }
        for bad in ["", "w", "--x", "-", "xy", "X"] {
            let e = Axis::parse(bad).unwrap_err();
            assert!(e.contains("is not an axis"), "{bad}: {e}");
        }
        assert!(Axis::from_value(&ParamValue::Integer(0)).is_err());
        assert_eq!(Axis::choices(), ["x", "y", "z", "-x", "-y", "-z"]);
        assert_eq!(Axis::X.unit(), Vector3::x());
        assert_eq!(Axis::NEG_X.unit(), -Vector3::x());
        assert_eq!(Axis::Z.unit(), Vector3::z());
    }

    #[test]
    fn the_measurement_form_is_one_of_two_words() {
        for (f, w) in [
            (MeasurementForm::Ratio, "ratio"),
            (MeasurementForm::Torque, "torque"),
        ] {
            assert_eq!(f.to_value(), ParamValue::String(w.into()));
            assert_eq!(MeasurementForm::from_value(&f.to_value()), Ok(f));
        }
        let e = MeasurementForm::from_value(&ParamValue::String("Ratio".into())).unwrap_err();
        assert!(e.contains("must be one of [\"ratio\", \"torque\"]"), "{e}");
        assert!(MeasurementForm::from_value(&ParamValue::Integer(1)).is_err());
    }

    #[test]
    fn choices_map_each_word_one_way_and_back() {
        for (v, w) in [(PoseSource::Topics, "topics"), (PoseSource::Tf, "tf")] {
            assert_eq!(v.word(), w);
            assert_eq!(PoseSource::from_word(w), Some(v));
            assert_eq!(PoseSource::from_value(&v.to_value()), Ok(v));
        }
        for (v, w) in [
            (TwistFrame::Base, "base"),
            (TwistFrame::EndEffector, "end_effector"),
        ] {
            assert_eq!(TwistFrame::from_value(&v.to_value()), Ok(v));
            assert_eq!(v.to_string(), w);
        }
        for (v, w) in [
            (TwistPoint::EndEffector, "end_effector"),
            (TwistPoint::Grasp, "grasp"),
        ] {
            assert_eq!(TwistPoint::from_value(&v.to_value()), Ok(v));
            assert_eq!(v.to_string(), w);
        }
        assert_eq!(PoseSource::from_word("TF"), None);
        assert!(PoseSource::from_value(&ParamValue::Bool(true)).is_err());
        assert_eq!(PoseSource::choices(), ["topics", "tf"]);
    }
}
