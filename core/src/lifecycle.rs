//! The estimator's lifecycle (docs/design.md §4, "Lifecycle"): one state,
//! owned here, that says whether the estimate can be trusted, with the
//! transitions written down in one place.
//!
//! ```text
//!   Uninitialised --good sample--> FreeSpace --initialised--> Acquired --converged--> Converged
//!         ^                           ^  ^                        |                       |
//!         |                           |  +----contact lost--------+-----------------------+
//!   any state --input fault or health problem--> Suspect --good sample--> FreeSpace (estimate dropped)
//! ```
//!
//! An input fault (a non-finite or absurd sample, a pose jump, a stamp that
//! cannot be used, a force over the limit) or a standing health problem
//! makes the estimate suspect: the engine drops it at once, so that the
//! filter re-initialises from the samples that come after the fault, never
//! from the state it held during it. Re-initialisation is what "suspect,
//! inputs good again" always leads to, however often.

use crate::params::HealthConfig;
use crate::status::FaultKind;
use nalgebra::Matrix4;
use std::fmt;

/// Where the estimate stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Lifecycle {
    /// No good sample yet.
    #[default]
    Uninitialised,
    /// Good samples, no contact estimate (out of contact, or averaging the
    /// first in-contact samples).
    FreeSpace,
    /// Initialised from a contact, not yet converged.
    Acquired,
    /// Past the warm-up, the covariance within `health.converged_sigmas`
    /// and no health problem standing.
    Converged,
    /// An input fault or a health problem: the estimate was dropped and is
    /// not trusted until it re-initialises.
    Suspect,
}

impl Lifecycle {
    pub fn word(&self) -> &'static str {
        match self {
            Lifecycle::Uninitialised => "uninitialised",
            Lifecycle::FreeSpace => "free space",
            Lifecycle::Acquired => "contact acquired",
            Lifecycle::Converged => "converged",
            Lifecycle::Suspect => "suspect",
        }
    }
}

impl fmt::Display for Lifecycle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.word())
    }
}

/// A transition, for the one INFO line each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    pub from: Lifecycle,
    pub to: Lifecycle,
    /// The fault that made the estimate suspect.
    pub cause: Option<FaultKind>,
}

impl fmt::Display for Transition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "estimator: {} -> {}", self.from, self.to)?;
        match self.cause {
            Some(c) => write!(
                f,
                " ({c}): the estimate is dropped and re-initialises from the samples after it"
            ),
            None => Ok(()),
        }
    }
}

/// What the lifecycle sees of one sample.
#[derive(Debug, Clone, Copy)]
pub struct Seen<'a> {
    /// An input fault of this sample, or a health problem standing now.
    pub fault: Option<FaultKind>,
    pub initialised: bool,
    /// Past `health.nis_warmup_time` after the initialisation.
    pub settled: bool,
    pub p: &'a Matrix4<f64>,
    /// A health problem flagged (not yet standing).
    pub flagged: bool,
}

/// The lifecycle's state machine. See the module documentation.
#[derive(Debug, Clone, Copy, Default)]
pub struct Tracker {
    state: Lifecycle,
}

impl Tracker {
    pub fn state(&self) -> Lifecycle {
        self.state
    }

    /// The covariance within the bounds of "converged":
    /// `sqrt(P[x_c]) < health.converged_x_c`, `sqrt(P[theta_c]) < health.converged_theta_c`.
    pub fn converged(p: &Matrix4<f64>, cfg: &HealthConfig) -> bool {
        p[(0, 0)].max(0.0).sqrt() < cfg.converged_x_c
            && p[(1, 1)].max(0.0).sqrt() < cfg.converged_theta_c
    }

    /// One sample: the new state, and the transition if it changed.
    pub fn step(&mut self, s: &Seen, cfg: &HealthConfig) -> Option<Transition> {
        use Lifecycle::*;
        let next = match (s.fault, self.state) {
            (Some(_), _) => Suspect,
            (None, _) if !s.initialised => FreeSpace,
            (None, Suspect | Uninitialised | FreeSpace) => Acquired,
            (None, Acquired) if s.settled && !s.flagged && Self::converged(s.p, cfg) => Converged,
            (None, Converged) if s.flagged => Acquired,
            (None, state) => state,
        };
        let from = std::mem::replace(&mut self.state, next);
        (from != next).then_some(Transition {
            from,
            to: next,
            cause: s.fault,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(p: &Matrix4<f64>) -> Seen<'_> {
        Seen {
            fault: None,
            initialised: false,
            settled: false,
            p,
            flagged: false,
        }
    }

    #[test]
    fn a_contact_goes_from_free_space_to_converged() {
        let cfg = HealthConfig::default();
        let wide = Matrix4::identity();
        let tight = Matrix4::identity() * 1e-8;
        let mut t = Tracker::default();
        assert_eq!(t.state(), Lifecycle::Uninitialised);
        let tr = t.step(&seen(&wide), &cfg).unwrap();
        assert_eq!(
            (tr.from, tr.to),
            (Lifecycle::Uninitialised, Lifecycle::FreeSpace)
        );
        assert_eq!(t.step(&seen(&wide), &cfg), None, "logged once");
        let init = Seen {
            initialised: true,
            ..seen(&wide)
        };
        assert_eq!(t.step(&init, &cfg).unwrap().to, Lifecycle::Acquired);
        // Settled but the covariance too wide, then tight but a problem flagged: not yet.
        let settled = Seen {
            settled: true,
            ..init
        };
        assert_eq!(t.step(&settled, &cfg), None);
        let flagged = Seen {
            p: &tight,
            flagged: true,
            ..settled
        };
        assert_eq!(t.step(&flagged, &cfg), None);
        let ok = Seen {
            p: &tight,
            ..settled
        };
        assert_eq!(t.step(&ok, &cfg).unwrap().to, Lifecycle::Converged);
        // A flag takes it back to acquired; contact lost, to free space.
        assert_eq!(t.step(&flagged, &cfg).unwrap().to, Lifecycle::Acquired);
        assert_eq!(t.step(&seen(&wide), &cfg).unwrap().to, Lifecycle::FreeSpace);
    }

    #[test]
    fn a_fault_makes_any_state_suspect_and_good_samples_start_again() {
        let cfg = HealthConfig::default();
        let p = Matrix4::identity() * 1e-8;
        for initialised in [false, true] {
            let mut t = Tracker::default();
            let base = Seen {
                initialised,
                settled: true,
                ..seen(&p)
            };
            t.step(&base, &cfg);
            t.step(&base, &cfg);
            let fault = Seen {
                fault: Some(FaultKind::NonFiniteInput),
                ..base
            };
            let tr = t.step(&fault, &cfg).unwrap();
            assert_eq!(tr.to, Lifecycle::Suspect);
            assert_eq!(tr.cause, Some(FaultKind::NonFiniteInput));
            assert!(tr.to_string().contains("re-initialises"), "{tr}");
            assert_eq!(
                t.step(&fault, &cfg),
                None,
                "stays suspect while the fault lasts"
            );
            // The engine dropped the estimate: the next good sample is free space.
            let after = Seen {
                initialised: false,
                ..base
            };
            assert_eq!(t.step(&after, &cfg).unwrap().to, Lifecycle::FreeSpace);
        }
    }

    #[test]
    fn converged_is_a_bound_on_the_covariance() {
        let cfg = HealthConfig::default();
        let mut p = Matrix4::zeros();
        p[(0, 0)] = (cfg.converged_x_c * 0.99).powi(2);
        p[(1, 1)] = (cfg.converged_theta_c * 0.99).powi(2);
        assert!(Tracker::converged(&p, &cfg));
        p[(0, 0)] = (cfg.converged_x_c * 1.01).powi(2);
        assert!(!Tracker::converged(&p, &cfg));
        p[(0, 0)] = 0.0;
        p[(1, 1)] = (cfg.converged_theta_c * 1.01).powi(2);
        assert!(!Tracker::converged(&p, &cfg));
    }

    #[test]
    fn each_state_and_transition_has_its_words() {
        use Lifecycle::*;
        let words: Vec<String> = [Uninitialised, FreeSpace, Acquired, Converged, Suspect]
            .iter()
            .map(|l| l.to_string())
            .collect();
        assert_eq!(
            words,
            [
                "uninitialised",
                "free space",
                "contact acquired",
                "converged",
                "suspect"
            ]
        );
        let plain = Transition {
            from: FreeSpace,
            to: Acquired,
            cause: None,
        };
        assert_eq!(
            plain.to_string(),
            "estimator: free space -> contact acquired"
        );
        let faulted = Transition {
            from: Converged,
            to: Suspect,
            cause: Some(FaultKind::NonFiniteInput),
        };
        assert_eq!(
            faulted.to_string(),
            "estimator: converged -> suspect (non-finite input (wrench, pose or stamp)): \
             the estimate is dropped and re-initialises from the samples after it"
        );
    }

    #[test]
    fn a_covariance_exactly_at_a_bound_is_not_converged() {
        // sqrt(x * x) is x exactly: each bound met with equality.
        let cfg = HealthConfig::default();
        let mut p = Matrix4::zeros();
        p[(0, 0)] = cfg.converged_x_c * cfg.converged_x_c;
        assert!(!Tracker::converged(&p, &cfg), "x_c at its bound");
        p[(0, 0)] = 0.0;
        p[(1, 1)] = cfg.converged_theta_c * cfg.converged_theta_c;
        assert!(!Tracker::converged(&p, &cfg), "theta_c at its bound");
        // Both well inside; a negative variance (rounding) counts as zero.
        p[(1, 1)] = -1e-30;
        assert!(Tracker::converged(&p, &cfg));
        // theta_c alone too wide.
        p[(1, 1)] = 1.0;
        assert!(!Tracker::converged(&p, &cfg));
    }

    #[test]
    fn each_transition_is_taken_only_under_its_condition() {
        let cfg = HealthConfig::default();
        let tight = Matrix4::identity() * 1e-8;
        let ready = Seen {
            initialised: true,
            settled: true,
            ..seen(&tight)
        };
        // Converged but not settled: stays acquired; settled: converges.
        let mut t = Tracker::default();
        assert_eq!(t.step(&ready, &cfg).unwrap().to, Lifecycle::Acquired);
        let early = Seen {
            settled: false,
            ..ready
        };
        assert_eq!(t.step(&early, &cfg), None);
        assert_eq!(t.state(), Lifecycle::Acquired);
        let tr = t.step(&ready, &cfg).unwrap();
        assert_eq!(
            tr,
            Transition {
                from: Lifecycle::Acquired,
                to: Lifecycle::Converged,
                cause: None
            }
        );
        // Converged stays converged while nothing is flagged, even unsettled.
        assert_eq!(t.step(&ready, &cfg), None);
        assert_eq!(t.step(&early, &cfg), None);
        assert_eq!(t.state(), Lifecycle::Converged);
        // A fault from converged, then good and initialised: acquired, no cause.
        let fault = Seen {
            fault: Some(FaultKind::NonFiniteCommand),
            ..ready
        };
        assert_eq!(
            t.step(&fault, &cfg),
            Some(Transition {
                from: Lifecycle::Converged,
                to: Lifecycle::Suspect,
                cause: Some(FaultKind::NonFiniteCommand)
            })
        );
        assert_eq!(t.state(), Lifecycle::Suspect);
        assert_eq!(
            t.step(&ready, &cfg),
            Some(Transition {
                from: Lifecycle::Suspect,
                to: Lifecycle::Acquired,
                cause: None
            })
        );
        // Uninitialised straight to acquired by an initialised sample.
        let mut t = Tracker::default();
        assert_eq!(
            t.step(&ready, &cfg).map(|tr| (tr.from, tr.to)),
            Some((Lifecycle::Uninitialised, Lifecycle::Acquired))
        );
        // Free space, initialised: acquired; not initialised in acquired: free space.
        let mut t = Tracker::default();
        t.step(&seen(&tight), &cfg);
        assert_eq!(t.state(), Lifecycle::FreeSpace);
        assert_eq!(t.step(&early, &cfg).unwrap().to, Lifecycle::Acquired);
        assert_eq!(
            t.step(&seen(&tight), &cfg).unwrap().to,
            Lifecycle::FreeSpace
        );
    }
}
