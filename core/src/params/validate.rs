//! The checks across parameters ([`Config::validate`]): bounds against each
//! other, naming in a conflict the parameter being set.

use super::{Config, ParamError, ParamValue};

impl Config {
    /// Checks across parameters; single values are checked by their declarations.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.validate_setting(&[])
    }

    /// [`Config::validate`], naming in a conflict between two parameters the
    /// one of `set` (being set), with the other and its value.
    pub(super) fn validate_setting(&self, set: &[&str]) -> Result<(), ParamError> {
        let blame = Blame { cfg: self, set };
        self.validate_ranges(&blame)?;
        self.validate_approach(&blame)
    }

    /// The estimator's, the controller's, the surface's and the safety's
    /// bounds against each other.
    fn validate_ranges(&self, blame: &Blame) -> Result<(), ParamError> {
        let e = &self.estimator;
        if e.ks_min >= e.ks_max {
            return blame.order("estimator.ks_min", "estimator.ks_max");
        }
        if !(e.ks_min..=e.ks_max).contains(&e.ks_initial) {
            return blame.bad(
                "estimator.ks_initial",
                "must lie within [estimator.ks_min, estimator.ks_max]",
            );
        }
        let g = self.controller.force_guard;
        if g[0] >= g[1] {
            return blame.bad("controller.force_guard", "f_lower must be below f_upper");
        }
        if self.surface.tangent_axis.index == self.surface.normal_axis.index {
            return blame.bad(
                "surface.normal_axis",
                "must be a different axis from surface.tangent_axis",
            );
        }
        if e.init_force <= e.contact_force_min {
            return blame.order("estimator.contact_force_min", "estimator.init_force");
        }
        let sf = &self.safety;
        if sf.x_range[0] >= sf.x_range[1] {
            return blame.bad("safety.x_range", "the lower bound must be below the upper");
        }
        if sf.height_range[0] >= sf.height_range[1] {
            return blame.bad(
                "safety.height_range",
                "the lower bound must be below the upper",
            );
        }
        Ok(())
    }

    /// The approach's force threshold against the forces it must lie between.
    fn validate_approach(&self, blame: &Blame) -> Result<(), ParamError> {
        let e = &self.estimator;
        if self.approach.force_threshold >= self.safety.max_force {
            return blame.bad(
                "approach.force_threshold",
                "must be below safety.max_force, or contact stops the robot",
            );
        }
        if self.approach.force_threshold < e.init_force {
            return blame.bad(
                "approach.force_threshold",
                "must be at least estimator.init_force, or the approach ends at a force the estimator never initialises from (for a soft grasp lower both)",
            );
        }
        if self.approach.force_threshold <= e.contact_force_min {
            return blame.bad(
                "approach.force_threshold",
                "must exceed estimator.contact_force_min, or contact is declared before the estimator sees it",
            );
        }
        Ok(())
    }
}

/// The error of a check across parameters, naming the one being set.
struct Blame<'a> {
    cfg: &'a Config,
    /// The parameters being set.
    set: &'a [&'a str],
}

impl Blame<'_> {
    fn value(&self, key: &str) -> ParamValue {
        self.cfg.get(key).expect("a declared parameter")
    }

    /// `key`'s value is wrong, for `reason`.
    fn bad(&self, key: &str, reason: &str) -> Result<(), ParamError> {
        Err(ParamError::invalid(key, &self.value(key), reason))
    }

    /// `lower` must be below `upper`: blame the one being set.
    fn order(&self, lower: &str, upper: &str) -> Result<(), ParamError> {
        if self.set.contains(&lower) && !self.set.contains(&upper) {
            self.bad(
                lower,
                &format!("must be below {upper} ({})", self.value(upper)),
            )
        } else {
            self.bad(
                upper,
                &format!("must be greater than {lower} ({})", self.value(lower)),
            )
        }
    }
}
