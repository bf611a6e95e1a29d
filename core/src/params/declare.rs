//! The one declaration of every parameter: [`declare_params!`] turns each
//! line `name: Type = default, runtime|fixed, check;` with its doc comment
//! into the field of a group struct, its `Default`, and a row of the
//! [`PARAMS`](super::PARAMS) table (name, type, doc, run-time flag, check,
//! getter and setter). The README's reference, `--help`, the ROS 2
//! descriptors and the validation all read that table. A `macro_rules!`
//! macro rather than a derive: no proc-macro crate to build, and the whole
//! declaration stays readable in one file.

use super::value::{Check, ParamKind, ParamValue};

/// One declared parameter (a row of [`PARAMS`](super::PARAMS)).
pub struct ParamDef<C: 'static> {
    /// Dotted name, as in a parameter file (`estimator.ks_initial`).
    pub name: &'static str,
    /// The doc comment of the declaration, one line per `///`.
    pub doc_lines: &'static str,
    /// May change with `ros2 param set` while the node runs.
    pub runtime: bool,
    pub kind: ParamKind,
    pub check: Check,
    /// The accepted words of a choice (empty for others).
    pub choices: fn() -> &'static [&'static str],
    pub(crate) get: fn(&C) -> ParamValue,
    pub(crate) set: fn(&mut C, &ParamValue) -> Result<(), String>,
}

impl<C> ParamDef<C> {
    pub fn get(&self, cfg: &C) -> ParamValue {
        (self.get)(cfg)
    }

    /// The documentation as one line.
    pub fn doc(&self) -> String {
        self.doc_lines
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// What values it takes, in words: `double in [0, 1]`, `one of x, -x`, ...
    pub fn domain(&self) -> String {
        let choices = (self.choices)();
        if !choices.is_empty() {
            return format!("one of {}", choices.join(", "));
        }
        match self.check {
            Check::Range(lo, hi) => format!("{} in [{lo}, {hi}]", self.kind),
            Check::OneOf(set) => format!("{} in {set:?}", self.kind),
            Check::NonEmpty => format!("non-empty {}", self.kind),
            Check::Any => self.kind.to_string(),
        }
    }
}

/// See the module documentation.
#[macro_export]
macro_rules! declare_params {
    (
        $(
            $(#[doc = $gdoc:literal])*
            $group:ident : $Group:ident $prefix:literal {
                $(
                    $(#[doc = $doc:literal])+
                    $field:ident : $ty:ty = $default:expr, $rt:ident, $check:expr;
                )*
            }
        )*
    ) => {
        $(
            $(#[doc = $gdoc])*
            #[derive(Debug, Clone, PartialEq)]
            pub struct $Group {
                $( $(#[doc = $doc])+ pub $field: $ty, )*
            }

            impl Default for $Group {
                fn default() -> Self {
                    $Group { $( $field: ($default).into(), )* }
                }
            }
        )*

        /// The whole configuration, one field per group of parameters.
        #[derive(Debug, Clone, PartialEq, Default)]
        pub struct Config {
            $( $(#[doc = $gdoc])* pub $group: $Group, )*
        }

        /// Every parameter of the node, declared once (see [`declare_params!`]).
        pub static PARAMS: &[$crate::params::ParamDef<Config>] = &[
            $( $(
                $crate::params::ParamDef {
                    name: concat!($prefix, stringify!($field)),
                    doc_lines: concat!($($doc, "\n"),+),
                    runtime: $crate::declare_params!(@rt $rt),
                    kind: <$ty as $crate::params::ParamType>::KIND,
                    check: $check,
                    choices: <$ty as $crate::params::ParamType>::choices,
                    get: |c: &Config| $crate::params::ParamType::to_value(&c.$group.$field),
                    set: |c: &mut Config, v: &$crate::params::ParamValue| {
                        c.$group.$field = <$ty as $crate::params::ParamType>::from_value(v)?;
                        Ok(())
                    },
                },
            )* )*
        ];
    };
    (@rt runtime) => { true };
    (@rt fixed) => { false };
}
