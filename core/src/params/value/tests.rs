//! Unit tests of `params/value.rs`: rcl's YAML typing, kinds, checks, conversions.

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
