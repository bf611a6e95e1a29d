//! The table: a row per case.

use crate::{CaseOut, Phase, Spec};
use compliant_pivot_core::params::Config;
use std::fmt::Write as _;

pub(crate) fn table(specs: &[Spec], rs: &[CaseOut], md: &mut String) {
    let cfg = Config::default();
    writeln!(
        md,
        "| fault | duration | phase | seed | twist bound: max \\|v\\| [m/s] / \\|ω\\| [rad/s], finite | goal 1 | recovery goal | est. err x_c [mm] | est. err θ_c [rad] | task err x_c [mm] / θ_c [rad] | converged after clearing [s] | pass |"
    )
    .unwrap();
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|").unwrap();
    for (s, r) in specs.iter().zip(rs) {
        let dur = if s.duration == 0.0 {
            "instant".to_string()
        } else if s.phase == Phase::Idle {
            format!("{} s idle", s.duration)
        } else {
            format!("{} s", s.duration)
        };
        let goal1 = if r.note.is_empty() {
            r.goal1.clone()
        } else {
            format!("{} [{}]", r.goal1, r.note)
        };
        writeln!(
            md,
            "| {} | {dur} | {} | {} | {} {:.4} / {:.4}, {} | {} | {} | {:.3} | {:.4} | {:.2} / {:.4} | {} | {} |",
            s.fault.name(),
            s.phase.name(),
            s.seed,
            if r.twist_ok(&cfg) { "held" } else { "**broken**" },
            r.max_lin,
            r.max_ang,
            if r.finite { "finite" } else { "**non-finite**" },
            goal1.replace('|', "\\|"),
            r.recovery.replace('|', "\\|"),
            1e3 * r.est_err[0],
            r.est_err[1],
            1e3 * r.task_err[0],
            r.task_err[1],
            r.converged
                .map_or("not converged".to_string(), |c| format!("{c:.2}")),
            if r.pass(&cfg) { "yes" } else { "**NO**" },
        )
        .unwrap();
    }
}
