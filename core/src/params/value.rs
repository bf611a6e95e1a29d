//! Parameter values as ROS 2 types them, the declarative checks of a
//! declaration, and the conversion of each Rust field type to and from a value.

use nalgebra::{Vector3, Vector4};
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
mod tests {
    use super::*;

    fn yaml(text: &str) -> Result<ParamValue, String> {
        ParamValue::parse(text)
    }

    #[test]
    fn yaml_is_typed_as_rcl_types_it() {
        assert_eq!(yaml("true"), Ok(ParamValue::Bool(true)));
        assert_eq!(yaml("3"), Ok(ParamValue::Integer(3)));
        assert_eq!(yaml("-3"), Ok(ParamValue::Integer(-3)));
        assert_eq!(yaml("3.0"), Ok(ParamValue::Double(3.0)));
        assert_eq!(yaml("1e-3"), Ok(ParamValue::Double(1e-3)));
        // Beyond i64: a double, as rcl's parser falls back to one.
        assert_eq!(
            yaml("18446744073709551615"),
            Ok(ParamValue::Double(18446744073709551615.0))
        );
        assert_eq!(yaml("abc"), Ok(ParamValue::String("abc".into())));
        assert_eq!(yaml("[1, 2]"), Ok(ParamValue::IntegerArray(vec![1, 2])));
        assert_eq!(
            yaml("[1.0, 2.5]"),
            Ok(ParamValue::DoubleArray(vec![1.0, 2.5]))
        );
        // An empty array has no item to type it: a double array.
        assert_eq!(yaml("[]"), Ok(ParamValue::DoubleArray(vec![])));
        let mixed = yaml("[1, 2.0]").unwrap_err();
        assert!(mixed.contains("mixes integers and doubles"), "{mixed}");
        let mixed = yaml("[1.0, 2]").unwrap_err();
        assert!(mixed.contains("mixes integers and doubles"), "{mixed}");
        assert!(yaml("[a, 1]").unwrap_err().contains("must be numbers"));
        assert_eq!(yaml("~"), Err("empty value".into()));
        assert!(yaml("{a: 1}").unwrap_err().contains("unsupported value"));
        assert!(yaml("[1, ").unwrap_err().contains("not a YAML value"));
    }

    #[test]
    fn kinds_are_rcl_interfaces_numbers() {
        let cases = [
            (ParamValue::Bool(false), ParamKind::Bool, 1),
            (ParamValue::Integer(0), ParamKind::Integer, 2),
            (ParamValue::Double(0.0), ParamKind::Double, 3),
            (ParamValue::String(String::new()), ParamKind::String, 4),
            (ParamValue::IntegerArray(vec![]), ParamKind::IntegerArray, 7),
            (ParamValue::DoubleArray(vec![]), ParamKind::DoubleArray, 8),
        ];
        for (v, kind, number) in cases {
            assert_eq!(v.kind(), kind, "{v:?}");
            assert_eq!(kind as u8, number);
        }
    }

    #[test]
    fn ranges_are_closed_and_every_number_finite() {
        let r = Check::Range(-1.0, 2.0);
        for ok in [-1.0, 0.0, 2.0] {
            assert_eq!(r.check(&ParamValue::Double(ok)), Ok(()), "{ok}");
        }
        for bad in [-1.0 - 1e-12, 2.0 + 1e-12, 1e300] {
            let e = r.check(&ParamValue::Double(bad)).unwrap_err();
            assert!(e.contains("must lie within [-1, 2]"), "{bad}: {e}");
        }
        assert_eq!(r.check(&ParamValue::Integer(2)), Ok(()));
        assert!(r.check(&ParamValue::Integer(3)).is_err());
        for check in [Check::Any, r] {
            for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                assert_eq!(
                    check.check(&ParamValue::Double(x)),
                    Err("must be finite".into())
                );
            }
        }
        assert_eq!(Check::Any.check(&ParamValue::Double(1e300)), Ok(()));
        assert_eq!(r.range(), Some((-1.0, 2.0)));
        assert_eq!(Check::Any.range(), None);
        assert_eq!(Check::NonEmpty.range(), None);
    }

    #[test]
    fn arrays_are_checked_item_by_item_naming_the_item() {
        let r = Check::Range(0.0, 1.0);
        assert_eq!(r.check(&ParamValue::DoubleArray(vec![0.0, 1.0])), Ok(()));
        assert_eq!(
            r.check(&ParamValue::DoubleArray(vec![0.5, 1.5])),
            Err("item 1: must lie within [0, 1]".into())
        );
        assert_eq!(
            r.check(&ParamValue::DoubleArray(vec![f64::NAN])),
            Err("item 0: must be finite".into())
        );
        assert_eq!(r.check(&ParamValue::IntegerArray(vec![0, 1])), Ok(()));
        assert_eq!(
            r.check(&ParamValue::IntegerArray(vec![0, 1, 2])),
            Err("item 2: must lie within [0, 1]".into())
        );
    }

    #[test]
    fn one_of_and_non_empty() {
        let one = Check::OneOf(&[1.0, 4.0]);
        assert_eq!(one.check(&ParamValue::Double(4.0)), Ok(()));
        assert_eq!(one.check(&ParamValue::Integer(1)), Ok(()));
        assert!(
            one.check(&ParamValue::Double(2.0))
                .unwrap_err()
                .contains("must be one of")
        );
        let s = |t: &str| ParamValue::String(t.into());
        assert_eq!(Check::NonEmpty.check(&s("base")), Ok(()));
        assert_eq!(
            Check::NonEmpty.check(&s("  ")),
            Err("must not be empty".into())
        );
        // Only NonEmpty looks at strings.
        assert_eq!(Check::Any.check(&s("")), Ok(()));
        assert_eq!(Check::Any.check(&ParamValue::Bool(true)), Ok(()));
    }

    #[test]
    fn every_error_but_a_file_s_names_its_key() {
        let k = "a.b".to_string();
        let errors = [
            ParamError::invalid("a.b", &ParamValue::Integer(1), "no"),
            ParamError::Unknown {
                key: k.clone(),
                hint: String::new(),
            },
            ParamError::ReadOnly { key: k.clone() },
            ParamError::WrongType {
                key: k.clone(),
                expected: ParamKind::Double,
                got: ParamKind::Integer,
                value: "1".into(),
            },
        ];
        for e in &errors {
            assert_eq!(e.key(), Some("a.b"), "{e:?}");
        }
        assert_eq!(
            errors[0],
            ParamError::Invalid {
                key: k,
                reason: "value 1: no".into()
            }
        );
        let file = ParamError::File {
            file: "f.yaml".into(),
            reason: "r".into(),
        };
        assert_eq!(file.key(), None);
    }

    #[test]
    fn each_field_type_converts_both_ways_and_refuses_other_kinds() {
        assert_eq!(f64::from_value(&2.5.to_value()), Ok(2.5));
        assert_eq!(2.5.to_value(), ParamValue::Double(2.5));
        assert!(f64::from_value(&ParamValue::Integer(2)).is_err());
        assert_eq!(bool::from_value(&true.to_value()), Ok(true));
        assert_eq!(bool::from_value(&false.to_value()), Ok(false));
        assert!(bool::from_value(&ParamValue::Integer(1)).is_err());
        assert_eq!(7usize.to_value(), ParamValue::Integer(7));
        assert_eq!(usize::from_value(&ParamValue::Integer(7)), Ok(7));
        assert_eq!(
            usize::from_value(&ParamValue::Integer(-1)),
            Err("must be >= 0".into())
        );
        assert!(usize::from_value(&ParamValue::Double(7.0)).is_err());
        let s = "tool".to_string();
        assert_eq!(s.to_value(), ParamValue::String("tool".into()));
        assert_eq!(String::from_value(&s.to_value()), Ok(s));
        assert!(String::from_value(&ParamValue::Bool(true)).is_err());
        let a = [1.5, -2.0];
        assert_eq!(a.to_value(), ParamValue::DoubleArray(vec![1.5, -2.0]));
        assert_eq!(<[f64; 2]>::from_value(&a.to_value()), Ok(a));
        let v3 = Vector3::new(1.0, 2.0, 3.0);
        assert_eq!(v3.to_value(), ParamValue::DoubleArray(vec![1.0, 2.0, 3.0]));
        assert_eq!(Vector3::from_value(&v3.to_value()), Ok(v3));
        let v4 = Vector4::new(1.0, 2.0, 3.0, 4.0);
        assert_eq!(
            v4.to_value(),
            ParamValue::DoubleArray(vec![1.0, 2.0, 3.0, 4.0])
        );
        assert_eq!(Vector4::from_value(&v4.to_value()), Ok(v4));
        assert_eq!(
            Vector3::from_value(&ParamValue::DoubleArray(vec![1.0, 2.0])),
            Err("expected 3 numbers, got 2".into())
        );
        assert_eq!(
            Vector4::from_value(&ParamValue::DoubleArray(vec![0.0; 5])),
            Err("expected 4 numbers, got 5".into())
        );
        assert_eq!(
            <[f64; 2]>::from_value(&ParamValue::IntegerArray(vec![1, 2])),
            Err("expected an array of 2 doubles".into())
        );
        // Only choices list words.
        assert!(f64::choices().is_empty());
    }

    #[test]
    fn values_are_shown_as_yaml_would_read_them_back() {
        assert_eq!(ParamValue::Double(1.0).to_string(), "1.0");
        assert_eq!(ParamValue::Integer(1).to_string(), "1");
        assert_eq!(
            ParamValue::DoubleArray(vec![1.0, 0.5]).to_string(),
            "[1.0, 0.5]"
        );
        assert_eq!(ParamValue::IntegerArray(vec![1, 2]).to_string(), "[1, 2]");
        assert_eq!(ParamValue::String("a".into()).to_string(), "'a'");
        for v in [
            ParamValue::Double(1.0),
            ParamValue::Integer(-4),
            ParamValue::DoubleArray(vec![1.0, 0.5]),
            ParamValue::IntegerArray(vec![1, 2]),
            ParamValue::Bool(false),
        ] {
            assert_eq!(yaml(&v.to_string()), Ok(v));
        }
    }
}
