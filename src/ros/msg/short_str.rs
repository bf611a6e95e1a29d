//! A `string` field held inline when short ([`ShortStr`]): frame names and
//! labels in every message header without a heap allocation per sample.

use super::RosType;
use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// Bytes a [`ShortStr`] holds without a heap allocation.
pub const SHORT_STR_INLINE: usize = 62;

/// A `string` field held inline up to [`SHORT_STR_INLINE`] bytes, on the
/// heap beyond: frame names and short labels. Built from a `&str`, cloned and
/// deserialised without a heap allocation when it fits (every frame name the
/// node meets does), so a message header per sample costs none. Serialised as
/// a `string`, like `String`; it derefs to `str`.
#[derive(Clone)]
pub struct ShortStr(ShortRepr);

#[derive(Clone)]
enum ShortRepr {
    Inline {
        len: u8,
        buf: [u8; SHORT_STR_INLINE],
    },
    Heap(Box<str>),
}

impl ShortStr {
    pub const fn new() -> ShortStr {
        ShortStr(ShortRepr::Inline {
            len: 0,
            buf: [0; SHORT_STR_INLINE],
        })
    }

    pub fn as_str(&self) -> &str {
        match &self.0 {
            ShortRepr::Inline { len, buf } => {
                std::str::from_utf8(&buf[..*len as usize]).expect("copied from a str")
            }
            ShortRepr::Heap(s) => s,
        }
    }

    /// Whether it is held inline (no heap allocation).
    pub fn is_inline(&self) -> bool {
        matches!(self.0, ShortRepr::Inline { .. })
    }

    /// `x`'s `Display` text, written in place (no intermediate `String`).
    pub fn display(x: &impl fmt::Display) -> ShortStr {
        use fmt::Write;
        let mut s = ShortStr::new();
        let _ = write!(s, "{x}");
        s
    }
}

impl Default for ShortStr {
    fn default() -> Self {
        ShortStr::new()
    }
}

impl fmt::Write for ShortStr {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        match &mut self.0 {
            ShortRepr::Inline { len, buf } => {
                let (l, n) = (*len as usize, s.len());
                if l + n <= SHORT_STR_INLINE {
                    buf[l..l + n].copy_from_slice(s.as_bytes());
                    *len = (l + n) as u8;
                } else {
                    let mut h = String::with_capacity(l + n);
                    h.push_str(std::str::from_utf8(&buf[..l]).expect("copied from a str"));
                    h.push_str(s);
                    self.0 = ShortRepr::Heap(h.into_boxed_str());
                }
            }
            ShortRepr::Heap(h) => {
                let mut t = String::from(std::mem::take(h));
                t.push_str(s);
                *h = t.into_boxed_str();
            }
        }
        Ok(())
    }
}

impl From<&str> for ShortStr {
    fn from(s: &str) -> ShortStr {
        if s.len() <= SHORT_STR_INLINE {
            let mut buf = [0; SHORT_STR_INLINE];
            buf[..s.len()].copy_from_slice(s.as_bytes());
            ShortStr(ShortRepr::Inline {
                len: s.len() as u8,
                buf,
            })
        } else {
            ShortStr(ShortRepr::Heap(s.into()))
        }
    }
}

impl From<&String> for ShortStr {
    fn from(s: &String) -> ShortStr {
        ShortStr::from(s.as_str())
    }
}

impl From<String> for ShortStr {
    fn from(s: String) -> ShortStr {
        if s.len() <= SHORT_STR_INLINE {
            ShortStr::from(s.as_str())
        } else {
            ShortStr(ShortRepr::Heap(s.into_boxed_str()))
        }
    }
}

impl std::ops::Deref for ShortStr {
    type Target = str;
    fn deref(&self) -> &str {
        self.as_str()
    }
}

impl AsRef<str> for ShortStr {
    fn as_ref(&self) -> &str {
        self.as_str()
    }
}

impl fmt::Debug for ShortStr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl fmt::Display for ShortStr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl PartialEq for ShortStr {
    fn eq(&self, other: &ShortStr) -> bool {
        self.as_str() == other.as_str()
    }
}

impl Eq for ShortStr {}

impl PartialEq<str> for ShortStr {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<&str> for ShortStr {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl PartialEq<String> for ShortStr {
    fn eq(&self, other: &String) -> bool {
        self.as_str() == other.as_str()
    }
}

impl PartialEq<ShortStr> for &str {
    fn eq(&self, other: &ShortStr) -> bool {
        *self == other.as_str()
    }
}

impl PartialEq<ShortStr> for str {
    fn eq(&self, other: &ShortStr) -> bool {
        self == other.as_str()
    }
}

impl RosType for ShortStr {
    fn ros_type() -> String {
        "string".to_string()
    }
}

impl Serialize for ShortStr {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for ShortStr {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = ShortStr;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a string")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<ShortStr, E> {
                Ok(ShortStr::from(s))
            }
            fn visit_string<E: de::Error>(self, s: String) -> Result<ShortStr, E> {
                Ok(ShortStr::from(s))
            }
        }
        d.deserialize_string(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fmt::Write;

    type Le = byteorder::LittleEndian;

    #[test]
    fn a_short_string_is_a_string_on_the_wire_and_inline_when_short() {
        for text in [
            "",
            "base_link",
            &"x".repeat(SHORT_STR_INLINE),
            &"y".repeat(SHORT_STR_INLINE + 1),
        ] {
            let s = ShortStr::from(text);
            assert_eq!(s.is_inline(), text.len() <= SHORT_STR_INLINE);
            assert_eq!(s, text);
            assert_eq!(s.to_string(), text);
            let wire = cdr_encoding::to_vec::<_, Le>(&s).unwrap();
            assert_eq!(
                wire,
                cdr_encoding::to_vec::<_, Le>(&text.to_string()).unwrap()
            );
            let (back, _) = cdr_encoding::from_bytes::<ShortStr, Le>(&wire).unwrap();
            assert_eq!(back, s);
            assert_eq!(ShortStr::from(text.to_string()), s);
        }
        let mut w = ShortStr::from("a");
        write!(w, "{}", "b".repeat(SHORT_STR_INLINE)).unwrap();
        write!(w, "c").unwrap();
        assert!(!w.is_inline());
        assert_eq!(w.len(), SHORT_STR_INLINE + 2);
        assert!(w.starts_with("ab") && w.ends_with("bc"));
        assert_eq!(ShortStr::display(&1.5), "1.5");
    }
}
