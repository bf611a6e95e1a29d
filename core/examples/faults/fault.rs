//! The faults: what each is called in the table, the sets of them, and how
//! one makes a sample or a goal what the engine must survive.

use crate::common::Plant;
use compliant_pivot_core::engine::Sample;
use compliant_pivot_core::modes::{Goal, GoalKind};
use compliant_pivot_core::types::Wrench;
use nalgebra::Vector3;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Fault {
    WrenchNan,
    EeNan,
    EeHuge,
    SurfaceHuge,
    EeJumpTangent,
    EeJumpK,
    SurfaceJump,
    WrenchHuge,
    StampAhead,
    StampBack,
    Burst,
    Gap,
    Stale,
    CancelStorm,
    RefusedGoals,
    Params,
    IdleStill,
    IdleDrift,
}

impl Fault {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Fault::WrenchNan => "NaN in the wrench",
            Fault::EeNan => "NaN in ee pose x",
            Fault::EeHuge => "1e300 in ee pose x",
            Fault::SurfaceHuge => "1e300 in surface pose x",
            Fault::EeJumpTangent => "ee pose +0.5 m along t (in plane)",
            Fault::EeJumpK => "ee pose +0.5 m along k (out of plane)",
            Fault::SurfaceJump => "surface pose +0.5 m along t",
            Fault::WrenchHuge => "wrench of 1e4 N",
            Fault::StampAhead => "wrench stamps +3600 s",
            Fault::StampBack => "wrench stamps -1 s",
            Fault::Burst => "10 kHz burst (9 duplicates per sample)",
            Fault::Gap => "no samples (gap, no stale timer)",
            Fault::Stale => "no samples + raise_fault(Stale), inputs_fresh()",
            Fault::CancelStorm => "50 cancel_goal()",
            Fault::RefusedGoals => "20 goals refused",
            Fault::Params => "unknown parameter (refused) + controller.deadband",
            Fault::IdleStill => "idle in contact, arm still",
            Fault::IdleDrift => "idle in contact, arm drifting",
        }
    }

    /// Faults of the samples, over a window of time.
    pub(crate) const SAMPLES: [Fault; 13] = [
        Fault::WrenchNan,
        Fault::EeNan,
        Fault::EeHuge,
        Fault::SurfaceHuge,
        Fault::EeJumpTangent,
        Fault::EeJumpK,
        Fault::SurfaceJump,
        Fault::WrenchHuge,
        Fault::StampAhead,
        Fault::StampBack,
        Fault::Burst,
        Fault::Gap,
        Fault::Stale,
    ];
    /// Calls made once.
    pub(crate) const INSTANT: [Fault; 3] = [Fault::CancelStorm, Fault::RefusedGoals, Fault::Params];
}

/// The sample as the fault makes it, before the engine gets it.
pub(crate) fn corrupt(fault: Fault, s: &mut Sample, plant: &Plant) {
    let ee = &mut s.ee_pose.translation.vector;
    match fault {
        Fault::WrenchNan => s.wrench.force.x = f64::NAN,
        Fault::EeNan => ee.x = f64::NAN,
        Fault::EeHuge => ee.x = 1e300,
        Fault::SurfaceHuge => s.surface_pose.translation.vector.x = 1e300,
        Fault::EeJumpTangent => *ee += 0.5 * plant.t(),
        Fault::EeJumpK => *ee += 0.5 * plant.k(),
        Fault::SurfaceJump => s.surface_pose.translation.vector += 0.5 * plant.t(),
        Fault::WrenchHuge => {
            s.wrench = Wrench::new(Vector3::new(0.0, 1e4, 0.0), Vector3::zeros());
        }
        Fault::StampAhead => s.stamp += 3600.0,
        Fault::StampBack => s.stamp -= 1.0,
        _ => {}
    }
}

/// The goals `start_goal` must refuse (safety::check_goal).
pub(crate) fn absurd(i: usize) -> Goal {
    let mut g = Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 15.0,
    };
    match i % 5 {
        0 => g.x_d = 1e9,
        1 => g.theta_d = f64::NAN,
        2 => g.f_d = 5.0,
        3 => g.duration = -1.0,
        _ => g.duration = 1e9,
    }
    g
}
