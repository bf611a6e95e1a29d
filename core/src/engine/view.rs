//! What the node reads of the engine: its configuration, mode, fault, goal,
//! health, report and lifecycle, the output of a cycle and the poses.

use super::Engine;
use crate::lifecycle::Lifecycle;
use crate::measurement::SurfaceFrame;
use crate::modes::{Events, GoalTicket, Mode};
use crate::params::Config;
use crate::report::{self, Health, Output, Poses, Report};
use crate::status::FaultKind;
use crate::types::Twist;
use nalgebra::Vector3;

impl Engine {
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    pub fn mode(&self) -> Mode {
        self.sup.mode()
    }

    /// The fault that stands, if any.
    pub fn standing_fault(&self) -> Option<FaultKind> {
        self.sup.fault()
    }

    /// The ticket of the goal being worked on.
    pub fn active_goal(&self) -> Option<GoalTicket> {
        self.sup.goal().map(|g| g.ticket)
    }

    pub fn health(&self) -> Health {
        let c = self.est.counters();
        Health {
            covariance_ok: self.est.covariance().cholesky().is_some(),
            nis: c.nis,
            updates: c.updates,
            skipped: c.skipped,
            last_skip: c.last_skip,
            problems: self.health.flags(),
            reinitialisations: c.reinitialisations,
            geometry: self.geometry,
            tare_bias: self.bias,
            tared: self.tared,
            noise_scale: self.est.noise_scale().scale(),
            noise_saturated: self
                .est
                .noise_scale()
                .saturated(self.cfg.estimator.noise_scale_max),
            inconsistent: self.health.flags().contains(crate::health::Flags::NIS),
        }
    }

    /// The latest report (what `~/state` carries).
    pub fn report(&self) -> &Report {
        &self.report
    }

    /// Where the estimate stands (docs/design.md §4, "Lifecycle").
    pub fn lifecycle(&self) -> Lifecycle {
        self.lifecycle.state()
    }

    /// The output while no sample can be formed (an input missing or stale): zero twist.
    pub fn idle_output(&self, stamp: f64) -> Output {
        let report = Report {
            stamp,
            mode: self.sup.mode(),
            command: [0.0; 3],
            saturated: false,
            fault: self.sup.fault(),
            ..self.report
        };
        self.output(Twist::default(), &report, Events::default())
    }

    /// The report by reference: it is copied once, into the output (each
    /// copy of it is a memcpy).
    pub(super) fn output(&self, twist: Twist, report: &Report, events: Events) -> Output {
        Output {
            twist,
            report: *report,
            contact_force: -report.f_c * self.geom.normal_axis.unit(),
            events,
        }
    }

    /// The object pose with its covariance and the target pose of the last
    /// output ([`Engine::step`] or [`Engine::idle_output`]), from the surface
    /// frame and the estimate that output reported.
    pub fn poses(&self) -> Poses {
        let s = self.surface.unwrap_or(SurfaceFrame {
            o: Vector3::zeros(),
            t: Vector3::x(),
            n: Vector3::z(),
            k: -Vector3::y(),
        });
        let r = &self.report;
        Poses {
            object_pose: report::pose_on_surface(&s, r.x_c, r.theta_c),
            object_covariance: report::object_covariance(&s, &r.covariance),
            target_pose: self
                .sup
                .goal()
                .map(|g| report::pose_on_surface(&s, g.goal.x_d, g.goal.theta_d)),
        }
    }
}
