//! Parameter values as ROS 2 types them, the declarative checks of a
//! declaration, and the conversion of each Rust field type to and from a value.

use nalgebra::{Matrix6, Vector3, Vector4};
use std::fmt;
use thiserror::Error;

/// A parameter value, as ROS 2 types it (`rcl_interfaces/ParameterValue`).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
}

/// The ROS 2 type of a parameter (`rcl_interfaces/ParameterType` numbering).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    Bool = 1,
    Integer = 2,
    Double = 3,
    String = 4,
    IntegerArray = 7,
    DoubleArray = 8,
}

impl fmt::Display for ParamKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // rcl's own words for the types, as in its type-mismatch errors.
        f.write_str(match self {
            ParamKind::Bool => "bool",
            ParamKind::Integer => "integer",
            ParamKind::Double => "double",
            ParamKind::String => "string",
            ParamKind::IntegerArray => "integer_array",
            ParamKind::DoubleArray => "double_array",
        })
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn list<T: fmt::Display>(f: &mut fmt::Formatter<'_>, v: &[T]) -> fmt::Result {
            f.write_str("[")?;
            for (i, x) in v.iter().enumerate() {
                if i > 0 {
                    f.write_str(", ")?;
                }
                write!(f, "{x}")?;
            }
            f.write_str("]")
        }
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Integer(i) => write!(f, "{i}"),
            ParamValue::Double(x) => write!(f, "{x:?}"),
            ParamValue::String(s) => write!(f, "'{s}'"),
            ParamValue::IntegerArray(v) => list(f, v),
            ParamValue::DoubleArray(v) => {
                let shown: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
                list(f, &shown)
            }
        }
    }
}

impl ParamValue {
    pub fn kind(&self) -> ParamKind {
        match self {
            ParamValue::Bool(_) => ParamKind::Bool,
            ParamValue::Integer(_) => ParamKind::Integer,
            ParamValue::Double(_) => ParamKind::Double,
            ParamValue::String(_) => ParamKind::String,
            ParamValue::IntegerArray(_) => ParamKind::IntegerArray,
            ParamValue::DoubleArray(_) => ParamKind::DoubleArray,
        }
    }

    /// Parse a `-p key:=value` text the way ROS 2 does (as YAML).
    pub fn parse(text: &str) -> Result<ParamValue, String> {
        let v: serde_yaml::Value =
            serde_yaml::from_str(text).map_err(|e| format!("not a YAML value: {e}"))?;
        ParamValue::from_yaml(&v)
    }

    /// A YAML scalar or sequence as rcl's YAML parser types it: `1` is an
    /// integer, `1.0` a double, a sequence takes the type of its items (all alike).
    pub fn from_yaml(v: &serde_yaml::Value) -> Result<ParamValue, String> {
        use serde_yaml::Value as Y;
        match v {
            Y::Bool(b) => Ok(ParamValue::Bool(*b)),
            // An integer that fits i64 is an integer; anything else a double.
            Y::Number(n) => match n.as_i64() {
                Some(i) => Ok(ParamValue::Integer(i)),
                None => n
                    .as_f64()
                    .map(ParamValue::Double)
                    .ok_or_else(|| format!("number {n} out of range")),
            },
            Y::String(s) => Ok(ParamValue::String(s.clone())),
            Y::Sequence(items) => {
                let nums: Vec<&serde_yaml::Number> = items
                    .iter()
                    .map(|i| match i {
                        Y::Number(n) => Ok(n),
                        other => Err(format!("array items must be numbers, got {other:?}")),
                    })
                    .collect::<Result<_, _>>()?;
                if !nums.is_empty() && nums.iter().all(|n| n.is_i64()) {
                    Ok(ParamValue::IntegerArray(
                        nums.iter().filter_map(|n| n.as_i64()).collect(),
                    ))
                } else if nums.iter().all(|n| !n.is_i64()) {
                    Ok(ParamValue::DoubleArray(
                        nums.iter().filter_map(|n| n.as_f64()).collect(),
                    ))
                } else {
                    Err(
                        "array mixes integers and doubles (write every item as a double, e.g. 0.0)"
                            .into(),
                    )
                }
            }
            Y::Null => Err("empty value".into()),
            other => Err(format!("unsupported value {other:?}")),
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
    #[error("parameter '{key}' has type {expected}, not {got} (value {value})")]
    WrongType {
        key: String,
        expected: ParamKind,
        got: ParamKind,
        value: String,
    },
    #[error("parameter file '{file}': {reason}")]
    File { file: String, reason: String },
    /// Every error of a batch (a file, the -p overrides), not only the first.
    #[error("{} errors: {}", .0.len(), .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Several(Vec<ParamError>),
}

impl ParamError {
    pub(crate) fn invalid(key: &str, value: &ParamValue, reason: impl fmt::Display) -> ParamError {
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
            | ParamError::ReadOnly { key }
            | ParamError::WrongType { key, .. } => Some(key),
            ParamError::File { .. } => None,
            ParamError::Several(all) => all.first().and_then(|e| e.key()),
        }
    }
}

/// The declarative check of one parameter; ranges are closed, as ROS 2
/// descriptors' `floating_point_range` / `integer_range` are, and apply to
/// every item of an array. Every number must also be finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Check {
    /// Finite, nothing more.
    Any,
    /// `min <= x <= max`.
    Range(f64, f64),
    /// A non-empty string.
    NonEmpty,
    /// Exactly one of the given numbers.
    OneOf(&'static [f64]),
}

impl Check {
    /// Check a value (already of the declared kind).
    pub fn check(&self, v: &ParamValue) -> Result<(), String> {
        let num = |x: f64| -> Result<(), String> {
            if !x.is_finite() {
                return Err("must be finite".into());
            }
            match *self {
                Check::Range(lo, hi) if !(lo..=hi).contains(&x) => {
                    Err(format!("must lie within [{lo}, {hi}]"))
                }
                Check::OneOf(set) if !set.contains(&x) => Err(format!("must be one of {set:?}")),
                _ => Ok(()),
            }
        };
        let items = |xs: &mut dyn Iterator<Item = f64>| -> Result<(), String> {
            for (i, x) in xs.enumerate() {
                num(x).map_err(|e| format!("item {i}: {e}"))?;
            }
            Ok(())
        };
        match v {
            ParamValue::Double(x) => num(*x),
            ParamValue::Integer(i) => num(*i as f64),
            ParamValue::DoubleArray(a) => items(&mut a.iter().copied()),
            ParamValue::IntegerArray(a) => items(&mut a.iter().map(|i| *i as f64)),
            ParamValue::String(s) if *self == Check::NonEmpty && s.trim().is_empty() => {
                Err("must not be empty".into())
            }
            _ => Ok(()),
        }
    }

    /// The closed range, for the ROS 2 descriptor.
    pub fn range(&self) -> Option<(f64, f64)> {
        match *self {
            Check::Range(lo, hi) => Some((lo, hi)),
            _ => None,
        }
    }
}

/// A Rust field type a parameter can have: its ROS 2 kind and the
/// conversions. Choices (enums, axes) also list what they accept.
pub trait ParamType: Sized {
    const KIND: ParamKind;
    fn to_value(&self) -> ParamValue;
    /// From a value of [`ParamType::KIND`]; the reason when it does not fit.
    fn from_value(v: &ParamValue) -> Result<Self, String>;
    /// The accepted strings, for a choice.
    fn choices() -> &'static [&'static str] {
        &[]
    }
}

impl ParamType for f64 {
    const KIND: ParamKind = ParamKind::Double;
    fn to_value(&self) -> ParamValue {
        ParamValue::Double(*self)
    }
    fn from_value(v: &ParamValue) -> Result<f64, String> {
        match v {
            ParamValue::Double(x) => Ok(*x),
            _ => Err("expected a double".into()),
        }
    }
}

impl ParamType for bool {
    const KIND: ParamKind = ParamKind::Bool;
    fn to_value(&self) -> ParamValue {
        ParamValue::Bool(*self)
    }
    fn from_value(v: &ParamValue) -> Result<bool, String> {
        match v {
            ParamValue::Bool(b) => Ok(*b),
            _ => Err("expected true or false".into()),
        }
    }
}

impl ParamType for usize {
    const KIND: ParamKind = ParamKind::Integer;
    fn to_value(&self) -> ParamValue {
        ParamValue::Integer(*self as i64)
    }
    fn from_value(v: &ParamValue) -> Result<usize, String> {
        match v {
            ParamValue::Integer(i) => usize::try_from(*i).map_err(|_| "must be >= 0".into()),
            _ => Err("expected an integer".into()),
        }
    }
}

impl ParamType for String {
    const KIND: ParamKind = ParamKind::String;
    fn to_value(&self) -> ParamValue {
        ParamValue::String(self.clone())
    }
    fn from_value(v: &ParamValue) -> Result<String, String> {
        match v {
            ParamValue::String(s) => Ok(s.clone()),
            _ => Err("expected a string".into()),
        }
    }
}

fn fixed<const N: usize>(v: &ParamValue) -> Result<[f64; N], String> {
    match v {
        ParamValue::DoubleArray(a) if a.len() == N => {
            let mut out = [0.0; N];
            out.copy_from_slice(a);
            Ok(out)
        }
        ParamValue::DoubleArray(a) => Err(format!("expected {N} numbers, got {}", a.len())),
        _ => Err(format!("expected an array of {N} doubles")),
    }
}

impl ParamType for [f64; 2] {
    const KIND: ParamKind = ParamKind::DoubleArray;
    fn to_value(&self) -> ParamValue {
        ParamValue::DoubleArray(self.to_vec())
    }
    fn from_value(v: &ParamValue) -> Result<[f64; 2], String> {
        fixed(v)
    }
}

impl ParamType for Vector3<f64> {
    const KIND: ParamKind = ParamKind::DoubleArray;
    fn to_value(&self) -> ParamValue {
        ParamValue::DoubleArray(self.iter().copied().collect())
    }
    fn from_value(v: &ParamValue) -> Result<Vector3<f64>, String> {
        fixed::<3>(v).map(Vector3::from)
    }
}

impl ParamType for Vector4<f64> {
    const KIND: ParamKind = ParamKind::DoubleArray;
    fn to_value(&self) -> ParamValue {
        ParamValue::DoubleArray(self.iter().copied().collect())
    }
    fn from_value(v: &ParamValue) -> Result<Vector4<f64>, String> {
        fixed::<4>(v).map(Vector4::from)
    }
}

impl ParamType for [f64; 6] {
    const KIND: ParamKind = ParamKind::DoubleArray;
    fn to_value(&self) -> ParamValue {
        ParamValue::DoubleArray(self.to_vec())
    }
    fn from_value(v: &ParamValue) -> Result<[f64; 6], String> {
        fixed(v)
    }
}

/// A covariance, row-major: 36 numbers, symmetric and positive semi-definite
/// with a positive diagonal.
impl ParamType for Matrix6<f64> {
    const KIND: ParamKind = ParamKind::DoubleArray;
    fn to_value(&self) -> ParamValue {
        ParamValue::DoubleArray(self.transpose().iter().copied().collect())
    }
    fn from_value(v: &ParamValue) -> Result<Matrix6<f64>, String> {
        let a = fixed::<36>(v)?;
        let m = Matrix6::from_row_slice(&a);
        let scale = m.diagonal().amax();
        if m.diagonal().iter().any(|d| *d <= 0.0) {
            return Err("a covariance needs a positive diagonal".into());
        }
        if (m - m.transpose()).amax() > 1e-9 * scale {
            return Err("a covariance must be symmetric".into());
        }
        if m.symmetric_eigenvalues().min() < -1e-9 * scale {
            return Err("a covariance must be positive semi-definite".into());
        }
        Ok(m)
    }
}

/// A parameter whose value is one of a few words: the enum, its words (one
/// mapping, used both ways) and its [`ParamType`].
#[macro_export]
macro_rules! param_choice {
    ($(#[$m:meta])* pub enum $T:ident { $($(#[$vm:meta])* $V:ident = $word:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $T { $($(#[$vm])* $V),+ }

        impl $T {
            pub const WORDS: &'static [&'static str] = &[$($word),+];
            pub fn word(&self) -> &'static str {
                match self { $($T::$V => $word),+ }
            }
            pub fn from_word(w: &str) -> Option<$T> {
                match w { $($word => Some($T::$V),)+ _ => None }
            }
        }

        impl std::fmt::Display for $T {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.word())
            }
        }

        impl $crate::params::ParamType for $T {
            const KIND: $crate::params::ParamKind = $crate::params::ParamKind::String;
            fn to_value(&self) -> $crate::params::ParamValue {
                $crate::params::ParamValue::String(self.word().to_string())
            }
            fn from_value(v: &$crate::params::ParamValue) -> Result<$T, String> {
                let $crate::params::ParamValue::String(s) = v else {
                    return Err("expected a string".into());
                };
                $T::from_word(s).ok_or_else(|| format!("must be one of {:?}", $T::WORDS))
            }
            fn choices() -> &'static [&'static str] {
                $T::WORDS
            }
        }
    };
}

#[cfg(test)]
mod tests;
