//! The example's markdown tables: truth against calibrated, the time
//! taken and the goals' accuracy after.

use super::*;

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64).sqrt()
}

/// The truth and the calibrated estimate of one quantity, if it has one.
type Pick<'a> = &'a dyn Fn(&Truth, &CalibrationResult) -> Option<(f64, Estimate)>;

/// One row: truth, calibrated mean ± seed-to-seed std, mean reported std,
/// RMS and largest |err|/std.
fn row(md: &mut String, name: &str, unit: &str, pairs: &[(f64, Estimate)]) {
    if pairs.is_empty() {
        return;
    }
    let truth: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    let vals: Vec<f64> = pairs.iter().map(|p| p.1.value).collect();
    let stds: Vec<f64> = pairs.iter().map(|p| p.1.std).collect();
    let z: Vec<f64> = pairs.iter().map(|(t, e)| (e.value - t) / e.std).collect();
    let rms = (z.iter().map(|x| x * x).sum::<f64>() / z.len() as f64).sqrt();
    let zmax = z.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let within = z.iter().filter(|x| x.abs() <= 2.0).count();
    let _ = writeln!(
        md,
        "| | {name} [{unit}] | {:.4} | {:.4} ± {:.4} | {:.4} | {:.2} | {:.2} | {}/{} |",
        mean(&truth),
        mean(&vals),
        std(&vals),
        mean(&stds),
        rms,
        zmax,
        within,
        z.len()
    );
}

/// The markdown: the calibrated values against the truth, then the time
/// and the goals after it, per profile; then the failed calibrations.
pub(super) fn tables(specs: &[Spec], rs: &[RunOut], seeds: u64, duration: f64) -> String {
    let mut md = String::new();
    accuracy_header(&mut md, seeds);
    let names: Vec<&str> = {
        let mut v: Vec<&str> = specs.iter().map(|s| s.profile.name).collect();
        v.dedup();
        v
    };
    for name in &names {
        accuracy_rows(&mut md, specs, rs, name);
    }
    time_header(&mut md, duration);
    for name in &names {
        time_row(&mut md, specs, rs, name);
    }
    failures(&mut md, specs, rs);
    md
}

/// The title, the set-up, and the head of the table against the truth.
fn accuracy_header(md: &mut String, seeds: u64) {
    let _ = writeln!(
        md,
        "# Calibration on the mock PR2's physics\n\n\
         Simulated time, no ROS (`core/examples/calibrate/`): the sim crate's physics (bar 0.12 m, \
         1 kHz sensor, white noise 0.13 N / 0.007 N m at the sensor), an untared sensor bias of \
         {BIAS_FORCE:?} N / {BIAS_TORQUE:?} N m in every profile, the start in free space \
         (grasp 0.10 m above the surface, hand at 0.75 rad). `CalibrationRequest::default()`; \
         {seeds} seeds per profile. Values in the frame design §11 gives each: the centre of mass \
         in the sensor frame, `theta_0` and `K_s` about `k` at the grasp. `K_s` truth: the spring's \
         secant (tangent) at the true deflection of the plateau nearest 1.25 N (the working point). z = (calibrated - truth) / reported std.\n"
    );
    let _ = writeln!(
        md,
        "## Calibrated against the truth\n\n\
         | profile | quantity | truth | calibrated (mean ± std) | reported std | RMS z | max \\|z\\| | \\|z\\| ≤ 2 |\n\
         |---|---|---|---|---|---|---|---|"
    );
}

/// A calibrated run's truth and result.
type Calibrated<'a> = (&'a Truth, &'a CalibrationResult);

/// The truth and estimate `f` picks from each calibrated run that has one.
fn pick(ok: &[Calibrated], f: Pick) -> Vec<(f64, Estimate)> {
    ok.iter().filter_map(|(t, r)| f(t, r)).collect()
}

/// One profile's rows against the truth: how many calibrated, then the
/// grasp, the free space and the lever.
fn accuracy_rows(md: &mut String, specs: &[Spec], rs: &[RunOut], name: &str) {
    let runs: Vec<(&Spec, &RunOut)> = specs
        .iter()
        .zip(rs)
        .filter(|(s, _)| s.profile.name == name)
        .collect();
    let ok: Vec<Calibrated> = runs
        .iter()
        .filter_map(|(s, r)| r.result.as_ref().map(|c| (&s.profile.truth, c)))
        .collect();
    let _ = writeln!(
        md,
        "| **{name}** | {} of {} calibrated | | | | | | |",
        ok.len(),
        runs.len()
    );
    grasp_rows(md, &ok);
    free_space_rows(md, &ok);
    lever_rows(md, &ok, spec_lever(specs, name));
}

/// `theta_0`, the secant and (for a stiffening spring) the tangent.
fn grasp_rows(md: &mut String, ok: &[Calibrated]) {
    row(
        md,
        "theta_0",
        "rad",
        &pick(ok, &|t, r| Some((t.theta_0, r.theta_0))),
    );
    row(
        md,
        "K_s secant",
        "N m/rad",
        &pick(ok, &|t, r| {
            Some((t.secant(true_deflection(t, r)), r.ks_secant))
        }),
    );
    if ok.iter().any(|(t, _)| t.c3 != 0.0) {
        row(
            md,
            "K_s tangent",
            "N m/rad",
            &pick(ok, &|t, r| {
                Some((t.tangent(true_deflection(t, r)), r.ks_tangent))
            }),
        );
    }
}

/// The tool's mass and centre of mass, and the bias's `f_z` and `tau_y`.
fn free_space_rows(md: &mut String, ok: &[Calibrated]) {
    row(
        md,
        "tool mass",
        "kg",
        &pick(ok, &|t, r| Some((t.tool_mass, r.tool_mass))),
    );
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let label = format!("tool CoM {axis}");
        row(
            md,
            &label,
            "m",
            &pick(ok, &|t, r| {
                r.tool_com.map(|c| (t.tool_com_sensor()[k], c[k]))
            }),
        );
    }
    row(
        md,
        "bias f_z",
        "N",
        &pick(ok, &|t, r| Some((t.bias_force[2], r.bias[2]))),
    );
    row(
        md,
        "bias tau_y",
        "N m",
        &pick(ok, &|t, r| Some((t.bias_torque[1], r.bias[4]))),
    );
}

/// The lever's `delta` against the `lever_error` told, and the corrected
/// `sensor.translation` x when any run corrected it.
fn lever_rows(md: &mut String, ok: &[Calibrated], lever_error: f64) {
    row(
        md,
        "lever delta",
        "m",
        &pick(ok, &|_, r| {
            r.lever.map(|l| (lever_truth(lever_error, r), l.delta))
        }),
    );
    let corrected: Vec<f64> = ok
        .iter()
        .filter_map(|(_, r)| r.lever.and_then(|l| l.corrected_translation))
        .map(|t| t.x)
        .collect();
    if !corrected.is_empty() {
        let _ = writeln!(
            md,
            "| | sensor.translation x corrected [m] | {:.4} | {:.4} ± {:.4} | | | | {}/{} corrected |",
            compliant_pivot_sim::PhysicsParams::default().sensor_translation[0],
            mean(&corrected),
            std(&corrected),
            corrected.len(),
            ok.len()
        );
    }
}

/// The second table's title, what its goals are, and its head.
fn time_header(md: &mut String, duration: f64) {
    let _ = writeln!(
        md,
        "\n## Time, and the goals after it\n\n\
         A pivoting goal with approach of {duration} s right after the calibration (which ends 1 cm \
         above the contact it released, the values applied), against the same goal by a node told the truth after a tare in free \
         space; targets x_d 0.2±0.05 m, theta_d 0.3±0.05 rad, f_d -1.25±0.2 N per seed. Errors at \
         the goal's end, mean ± seed-to-seed std: the estimate's `theta_c` and `x_c` against the \
         truth, and the task's `theta_c` against the target.\n\n\
         For `lever 5 cm` (the mount told 5 cm wrong, read-only at run time) the goal is the \
         next start's: the file parameters (`CalibrationResult::file_parameters`, the corrected \
         `sensor.translation` in them), a tare, the goal.\n\n\
         | profile | calibrated | time [s] mean (max) | max speed [m/s, rad/s] | goals done (cal. / told) | \\|θc est err\\| cal. | told | \\|x_c est err\\| [mm] cal. | told | \\|θc task err\\| cal. | told |\n\
         |---|---|---|---|---|---|---|---|---|---|---|"
    );
}

/// The mean ± seed-to-seed std of `|f| * scale` over the goals `g`.
fn stat(g: &[&GoalErrors], f: &dyn Fn(&GoalErrors) -> f64, scale: f64) -> String {
    let v: Vec<f64> = g.iter().map(|e| f(e).abs() * scale).collect();
    format!("{:.4} ± {:.4}", mean(&v), std(&v))
}

/// One profile's time, speed and goals' errors (calibrated against told).
fn time_row(md: &mut String, specs: &[Spec], rs: &[RunOut], name: &str) {
    let runs: Vec<&RunOut> = specs
        .iter()
        .zip(rs)
        .filter(|(s, _)| s.profile.name == name)
        .map(|(_, r)| r)
        .collect();
    let ok: Vec<&&RunOut> = runs.iter().filter(|r| r.result.is_some()).collect();
    let times: Vec<f64> = ok.iter().map(|r| r.time).collect();
    let tmax = times.iter().fold(0.0f64, |a, b| a.max(*b));
    let (vmax, wmax) = ok.iter().fold((0.0f64, 0.0f64), |a, r| {
        (a.0.max(r.max_speed.0), a.1.max(r.max_speed.1))
    });
    let cal: Vec<&GoalErrors> = ok.iter().map(|r| &r.calibrated).filter(|g| g.ok).collect();
    let told: Vec<&GoalErrors> = runs.iter().map(|r| &r.told).filter(|g| g.ok).collect();
    let _ = writeln!(
        md,
        "| {name} | {}/{} | {:.1} ({:.1}) | {:.3}, {:.3} | {}/{} | {} | {} | {} | {} | {} | {} |",
        ok.len(),
        runs.len(),
        mean(&times),
        tmax,
        vmax,
        wmax,
        cal.len(),
        told.len(),
        stat(&cal, &|e| e.estimate[1], 1.0),
        stat(&told, &|e| e.estimate[1], 1.0),
        stat(&cal, &|e| e.estimate[0], 1e3),
        stat(&told, &|e| e.estimate[0], 1e3),
        stat(&cal, &|e| e.task[1], 1.0),
        stat(&told, &|e| e.task[1], 1.0),
    );
}

/// The failed calibrations' list, if any failed.
fn failures(md: &mut String, specs: &[Spec], rs: &[RunOut]) {
    let failures: Vec<String> = specs
        .iter()
        .zip(rs)
        .filter_map(|(s, r)| {
            r.failure
                .as_ref()
                .map(|f| format!("- {} seed {}: {f}", s.profile.name, s.seed))
        })
        .collect();
    if !failures.is_empty() {
        let _ = writeln!(md, "\nFailed calibrations:\n\n{}", failures.join("\n"));
    }
}
