//! The report: its preamble, the main table (a row per profile and task)
//! and the faults' table (a row per fault and task).

use crate::common::sensor::Profile;
use crate::{CHI2_3, FLAGS, Fault, RETARE_AFTER, RETARED, RMS_WINDOW, RunOut, Spec};
use compliant_pivot_core::modes::GoalKind;
use std::collections::BTreeMap;
use std::fmt::Write as _;

fn task_name(k: GoalKind) -> &'static str {
    match k {
        GoalKind::Regulate => "regulation",
        GoalKind::Pivot => "pivoting",
        GoalKind::Calibrate => "calibration",
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn counts(rs: &[&RunOut]) -> String {
    let mut c: BTreeMap<&str, usize> = BTreeMap::new();
    for r in rs {
        if let Some(a) = &r.abort {
            *c.entry(a.as_str()).or_default() += 1;
        }
    }
    if c.is_empty() {
        return "—".into();
    }
    c.iter()
        .map(|(k, n)| format!("{k} ×{n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The runs grouped by `key` (`None`: in no group), the groups in the order
/// of their first runs.
fn groups<'a, K: PartialEq + Copy>(
    specs: &[Spec],
    rs: &'a [RunOut],
    key: impl Fn(&Spec) -> Option<K>,
) -> Vec<(K, Vec<&'a RunOut>)> {
    let mut keys: Vec<K> = Vec::new();
    for s in specs {
        if let Some(k) = key(s)
            && !keys.contains(&k)
        {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|k| {
            let group = specs
                .iter()
                .zip(rs)
                .filter(|(s, _)| key(s) == Some(k))
                .map(|(_, r)| r)
                .collect();
            (k, group)
        })
        .collect()
}

pub(crate) fn main_table(specs: &[Spec], rs: &[RunOut], md: &mut String) {
    writeln!(
        md,
        "| profile | task | completed | false aborts (reasons) | x_c err final / RMS [mm] | θ_c err final / RMS [rad] | f_c err final / RMS [N] | task err x_c / θ_c / f_c | contact phase [s] | converge [s] (runs) | NEES in 95 % band | {} |",
        FLAGS.map(|(_, n)| n).join(" | ")
    )
    .unwrap();
    writeln!(
        md,
        "|---|---|---|---|---|---|---|---|---|---|---|{}",
        "---|".repeat(FLAGS.len())
    )
    .unwrap();
    for ((profile, kind), group) in groups(specs, rs, |s| Some((s.profile, s.kind))) {
        main_row(profile, kind, &group, md);
    }
}

/// The row of a profile and task, over its runs `group`.
fn main_row(profile: &str, kind: GoalKind, group: &[&RunOut], md: &mut String) {
    let n = group.len();
    let done = group.iter().filter(|r| r.completed).count();
    let est: Vec<&&RunOut> = group.iter().filter(|r| r.had_contact_phase).collect();
    let m = |f: &dyn Fn(&RunOut) -> f64| mean(est.iter().map(|r| f(r)));
    let conv: Vec<f64> = group.iter().filter_map(|r| r.converge).collect();
    let samples: usize = group.iter().map(|r| r.samples).sum();
    let frac = |x: usize| {
        if samples == 0 {
            "—".to_string()
        } else {
            format!("{:.2}", x as f64 / samples as f64)
        }
    };
    let flags: Vec<String> = (0..FLAGS.len())
        .map(|k| frac(group.iter().map(|r| r.flags[k]).sum()))
        .collect();
    writeln!(
        md,
        "| {profile} | {} | {done}/{n} | {} ({}) | {:.2} / {:.2} | {:.4} / {:.4} | {:.3} / {:.3} | {:.2} mm / {:.4} / {:.3} | {:.1} | {} ({}/{n}) | {} | {} |",
        task_name(kind),
        n - done,
        counts(group),
        1e3 * m(&|r| r.final_err[0].abs()),
        1e3 * m(&|r| r.rms_err[0]),
        m(&|r| r.final_err[1].abs()),
        m(&|r| r.rms_err[1]),
        m(&|r| r.final_err[2].abs()),
        m(&|r| r.rms_err[2]),
        1e3 * mean(group.iter().map(|r| r.task_err[0].abs())),
        mean(group.iter().map(|r| r.task_err[1].abs())),
        mean(group.iter().map(|r| r.task_err[2].abs())),
        mean(group.iter().map(|r| r.contact_phase)),
        if conv.is_empty() {
            "—".to_string()
        } else {
            format!("{:.1}", mean(conv.iter().copied()))
        },
        conv.len(),
        frac(group.iter().map(|r| r.nees_in).sum()),
        flags.join(" | "),
    )
    .unwrap();
}

pub(crate) fn fault_table(specs: &[Spec], rs: &[RunOut], md: &mut String) {
    writeln!(
        md,
        "| fault | task | detected (health abort) | other aborts | completed | detect after goal start [s] mean / max | detect after first contact [s] mean / max | completed runs' task err x_c [mm] / θ_c [rad] mean / max | outcomes |"
    )
    .unwrap();
    writeln!(md, "|---|---|---|---|---|---|---|---|---|").unwrap();
    for ((fault, kind), group) in groups(specs, rs, |s| s.fault.map(|f| (f, s.kind))) {
        fault_row(fault, kind, &group, md);
    }
}

/// The row of a fault and task, over its runs `group`.
fn fault_row(fault: Fault, kind: GoalKind, group: &[&RunOut], md: &mut String) {
    let n = group.len();
    let det: Vec<&&RunOut> = group.iter().filter(|r| r.health_abort).collect();
    let done = group.iter().filter(|r| r.completed).count();
    let other = n - det.len() - done;
    let after_start: Vec<f64> = det.iter().filter_map(|r| r.ended_after).collect();
    let after_contact: Vec<f64> = det
        .iter()
        .filter_map(|r| Some(r.ended_after? - r.contact_after?))
        .collect();
    let ok: Vec<&&RunOut> = group.iter().filter(|r| r.completed).collect();
    writeln!(
        md,
        "| {} | {} | {}/{n} ({:.0} %) | {other} | {done} | {} | {} | {} | {} |",
        fault.name(),
        task_name(kind),
        det.len(),
        100.0 * det.len() as f64 / n.max(1) as f64,
        mean_max(&after_start),
        mean_max(&after_contact),
        harm(&ok),
        counts(group),
    )
    .unwrap();
}

/// "mean / max" of `v`, or a dash.
fn mean_max(v: &[f64]) -> String {
    if v.is_empty() {
        "—".to_string()
    } else {
        format!(
            "{:.2} / {:.2}",
            mean(v.iter().copied()),
            v.iter().copied().fold(f64::MIN, f64::max)
        )
    }
}

/// The task errors of the completed runs `ok`: mean / max of |x_c| and |θ_c|.
fn harm(ok: &[&&RunOut]) -> String {
    if ok.is_empty() {
        return "—".to_string();
    }
    let x: Vec<f64> = ok.iter().map(|r| 1e3 * r.task_err[0].abs()).collect();
    let th: Vec<f64> = ok.iter().map(|r| r.task_err[1].abs()).collect();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    format!(
        "{:.2} / {:.2} mm, {:.4} / {:.4} rad",
        mean(x.iter().copied()),
        max(&x),
        mean(th.iter().copied()),
        max(&th)
    )
}

/// The faults' heading.
pub(crate) fn faults_section(md: &mut String, fault_profile: &str, fault_seeds: u64) {
    writeln!(
        md,
        "## Faults ({fault_profile} profile, {fault_seeds} seeds per fault and task; the control row: no fault)\n"
    )
    .unwrap();
}

/// The report's title, what the runs are, and the profiles' sensor models.
pub(crate) fn preamble(
    md: &mut String,
    chosen: &[(&'static str, Profile)],
    seeds: u64,
    duration: f64,
) {
    writeln!(
        md,
        "# Robustness of the default estimator to sensor models\n"
    )
    .unwrap();
    writeln!(
        md,
        "Simulated time, no ROS: the ideal plant (bar 0.12 m, grasp k0 0.17 N m/rad, c3 3) read through each sensor model, `Config::default()` (a profile's sensor mount told to it), tare in free space, then a goal with approach of {duration} s; targets x_d 0.2±0.05 m, theta_d 0.3±0.05 rad, f_d -1.25±0.2 N; {seeds} seeds per profile and task. Errors: the estimate against the plant's truth over the contact phase (regulation/pivoting), mean over runs of |final| and of the RMS over the last {RMS_WINDOW} s; task error: the truth against the target at the end. Converge: from the start of regulation/pivoting, the first time after which |x_c err| < 1 mm and |theta_c err| < 0.01 rad stay (runs that converged). NEES of [x_c, theta_c, f_c] with the 3x3 block of P, in [{}, {}]; flags: fraction of the contact phase's samples with each health flag set.\n",
        CHI2_3.0, CHI2_3.1
    )
    .unwrap();
    writeln!(md, "| profile | sensor model |\n|---|---|").unwrap();
    for (name, p) in chosen {
        writeln!(md, "| {name} | {} |", p.describe()).unwrap();
        if *name == RETARED.0 {
            writeln!(
                md,
                "| {} | the same, tared twice {RETARE_AFTER} s apart before the goal: the second tare learns the drift |",
                RETARED.1
            )
            .unwrap();
        }
    }
    writeln!(md).unwrap();
}
