//! The result (docs/design.md §11): the grasp fits on the plateaus, the
//! check that they tell the forms apart, the lever check.

use super::{CalibrationInput, FreeSpace};
use crate::calibrate::grasp::{self, GraspFit};
use crate::calibrate::{CalibrationResult, CheckFailure, Estimate, Frame, LeverCheck};

impl super::Calibration {
    /// The grasp fits, the lever check and the result.
    pub(super) fn finish(
        &self,
        i: &CalibrationInput,
        now: f64,
    ) -> Result<CalibrationResult, CheckFailure> {
        let fs = self
            .free
            .ok_or(CheckFailure::Grasp(grasp::GraspError::TooFew(0)))?;
        let (spring, with) = self.grasp_fits()?;
        self.check_apart(&spring)?;
        self.check_lever(&spring, with.as_ref())?;
        let lever = self.lever_check(i, &spring, with);
        let (com, bias) = free_space_estimates(&fs, i);
        let fit = &fs.fit;
        Ok(CalibrationResult {
            tool_mass: Estimate::new(fit.mass, fit.mass_std, Frame::None),
            tool_com: com,
            bias,
            noise: fs.noise,
            free_space_residual: fit.max_torque_residual,
            free_space_pivot_bound: fit.max_torque_residual / i.ks_prior.max(1e-9),
            theta_0: Estimate::new(spring.theta_0, spring.theta_0_std, Frame::Grasp),
            ks_secant: Estimate::new(spring.secant, spring.secant_std, Frame::Grasp),
            ks_tangent: Estimate::new(spring.tangent, spring.tangent_std, Frame::Grasp),
            stiffening: spring.stiffening,
            working_deflection: spring.working_deflection,
            working_point: spring.working_point,
            lever,
            duration: now - self.start.unwrap_or(now),
        })
    }

    /// The form chosen, and the same spring with the lever's error fitted:
    /// the chosen itself when it has it (design §11, "Lever").
    fn grasp_fits(&self) -> Result<(GraspFit, Option<GraspFit>), CheckFailure> {
        // The lever's error fitted when it explains the plateaus better than
        // the configured lever.
        let wf = self.req.working_force;
        let spring = grasp::fit_grasp(&self.plateaus, &self.common, wf, true)
            .map_err(CheckFailure::Grasp)?;
        let with = match spring.delta {
            Some(_) => Some(spring),
            None => grasp::fit_form(
                &self.plateaus,
                &self.common,
                wf,
                true,
                Some((spring.stiffening, true)),
            )
            .ok(),
        };
        Ok((spring, with))
    }

    /// The best form of the other family (with the lever's error if the
    /// chosen has none, and the other way): a stiffening spring and a lever
    /// error bend the plateaus alike. Fitting as well and disagreeing on
    /// theta_0, the plateaus cannot tell them apart: ambiguous.
    fn check_apart(&self, spring: &GraspFit) -> Result<(), CheckFailure> {
        let wf = self.req.working_force;
        let other = if spring.delta.is_some() {
            grasp::fit_grasp(&self.plateaus, &self.common, wf, false).ok()
        } else {
            [false, true]
                .iter()
                .filter_map(|&c| {
                    grasp::fit_form(&self.plateaus, &self.common, wf, true, Some((c, true))).ok()
                })
                .min_by(|a, b| a.score.total_cmp(&b.score))
        };
        if let Some(o) = other {
            let apart = (o.theta_0 - spring.theta_0).abs();
            let sd = (o.theta_0_std.powi(2) + spring.theta_0_std.powi(2)).sqrt();
            if o.score - spring.score < grasp::EXTRA_PARAMETER && apart > 3.0 * sd {
                return Err(CheckFailure::Ambiguous {
                    theta_0: spring.theta_0,
                    other: o.theta_0,
                });
            }
        }
        Ok(())
    }

    /// A form chosen without the lever's error while the fit `with` it finds
    /// the error beyond `lever_sigmas`: the chi2 margin and the error's own
    /// z disagree, and the chosen form's stds do not cover the lever it
    /// leaves out (on one hand angle, a lever error hid in the length and
    /// the spring so: theta_0 0.16 rad off, |z| 50).
    fn check_lever(&self, spring: &GraspFit, with: Option<&GraspFit>) -> Result<(), CheckFailure> {
        let Some((g, (eps, sd))) = with.and_then(|g| g.lever.map(|l| (g, l))) else {
            return Ok(());
        };
        let sigmas = eps.abs() / sd.max(f64::MIN_POSITIVE);
        if spring.delta.is_none() && sigmas > self.req.lever_sigmas {
            let delta = g.delta.map_or(0.0, |d| d.0);
            return Err(CheckFailure::LeverUnresolved { delta, sigmas });
        }
        Ok(())
    }

    /// The lever check from the fit `with` the lever's error: the
    /// translation corrected when the chosen form has the error, it is
    /// beyond `lever_sigmas` and the angle axis is not across the surface
    /// at the working point.
    fn lever_check(
        &self,
        i: &CalibrationInput,
        spring: &GraspFit,
        with: Option<GraspFit>,
    ) -> Option<LeverCheck> {
        let a_ee = i.geom.angle_axis.unit();
        with.and_then(|g| g.delta.zip(g.lever).map(|d| (g, d))).map(
            |(g, ((delta, sd), (eps, eps_sd)))| {
                let cos = g.working_point.1.cos();
                let significant = spring.delta.is_some()
                    && eps.abs() > self.req.lever_sigmas * eps_sd
                    && cos.abs() > 0.1;
                // dx_measured = dx_true + eps cos(theta_e) for a sensor eps along the
                // angle axis further than told (design §11, "Lever").
                let corrected =
                    significant.then(|| i.geom.sensor_in_ee.translation.vector + eps * a_ee);
                LeverCheck {
                    delta: Estimate::new(delta, sd, Frame::Grasp),
                    length: g.length,
                    corrected_translation: corrected,
                }
            },
        )
    }
}

/// The free-space fit's centre of mass (when its mass is significant) and
/// bias in the sign of the raw reading, sensor frame.
fn free_space_estimates(
    fs: &FreeSpace,
    i: &CalibrationInput,
) -> (Option<[Estimate; 3]>, [Estimate; 6]) {
    let fit = &fs.fit;
    let com = fit.com_identified().then(|| {
        std::array::from_fn(|k| {
            Estimate::new(fit.com[k], fit.com_cov[(k, k)].sqrt(), Frame::Sensor)
        })
    });
    // The fit's bias; replaced by the one measured at the end (final_bias).
    let b = [fit.bias_force, fit.bias_torque];
    let bias = std::array::from_fn(|k| {
        Estimate::new(
            i.geom.sign * b[k / 3][k % 3],
            fit.bias_std[k],
            Frame::Sensor,
        )
    });
    (com, bias)
}
