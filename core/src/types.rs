//! Plain value types shared by every layer: a wrench and a twist with their
//! arithmetic. A leaf module: it depends on nothing of this crate.

use nalgebra::Vector3;
use std::ops::{Add, Mul, Neg, Sub};

/// A wrench: force [N] and torque [N m].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

/// A twist: linear [m/s] and angular [rad/s] velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    pub linear: Vector3<f64>,
    pub angular: Vector3<f64>,
}

impl Wrench {
    pub fn new(force: Vector3<f64>, torque: Vector3<f64>) -> Wrench {
        Wrench { force, torque }
    }

    pub fn is_finite(&self) -> bool {
        all_finite(&self.force) && all_finite(&self.torque)
    }
}

impl Twist {
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Twist {
        Twist { linear, angular }
    }

    #[inline]
    pub fn is_zero(&self) -> bool {
        self.linear == Vector3::zeros() && self.angular == Vector3::zeros()
    }

    pub fn is_finite(&self) -> bool {
        all_finite(&self.linear) && all_finite(&self.angular)
    }
}

fn all_finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// Every number finite. All are looked at, no early exit, so the test
/// vectorises (a non-finite number is the rare case): for the filter's
/// input, measurement, state and covariance, 48 numbers a cycle. (Three are
/// cheaper with `all`: a twist's or a wrench's vectors keep it.)
#[inline]
pub fn finite<'a>(values: impl IntoIterator<Item = &'a f64>) -> bool {
    values.into_iter().fold(true, |ok, c| ok & c.is_finite())
}

macro_rules! arithmetic {
    ($T:ident, $a:ident, $b:ident) => {
        impl Add for $T {
            type Output = $T;
            fn add(self, o: $T) -> $T {
                $T {
                    $a: self.$a + o.$a,
                    $b: self.$b + o.$b,
                }
            }
        }
        impl Sub for $T {
            type Output = $T;
            fn sub(self, o: $T) -> $T {
                $T {
                    $a: self.$a - o.$a,
                    $b: self.$b - o.$b,
                }
            }
        }
        impl Neg for $T {
            type Output = $T;
            fn neg(self) -> $T {
                $T {
                    $a: -self.$a,
                    $b: -self.$b,
                }
            }
        }
        impl Mul<$T> for f64 {
            type Output = $T;
            fn mul(self, o: $T) -> $T {
                $T {
                    $a: self * o.$a,
                    $b: self * o.$b,
                }
            }
        }
    };
}

arithmetic!(Wrench, force, torque);
arithmetic!(Twist, linear, angular);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_is_per_component() {
        let a = Wrench::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(4.0, 5.0, 6.0));
        let b = Wrench::new(Vector3::new(0.5, 0.5, 0.5), Vector3::new(1.0, 1.0, 1.0));
        assert_eq!((a - b).force, Vector3::new(0.5, 1.5, 2.5));
        assert_eq!((a + b).torque, Vector3::new(5.0, 6.0, 7.0));
        assert_eq!((2.0 * a).torque, Vector3::new(8.0, 10.0, 12.0));
        assert_eq!((-a).force, Vector3::new(-1.0, -2.0, -3.0));
        let t = Twist::new(Vector3::x(), Vector3::zeros());
        assert!(!t.is_zero() && t.is_finite());
        assert!(!Twist::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros()).is_finite());
        assert!(Twist::default().is_zero());
    }
}
