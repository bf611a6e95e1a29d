"""The paper's experiments, short: scripts/run_experiments.py headless (its
default: the node's core against the mock PR2's physics in Rust, one
process a run, src/headless), with the mock's "paper" profile (PR2 sensor
noise, a spring that stiffens at large deflection, arm lag and deflection,
grasp rest offset); and beside it the real node binary against the rclpy
mock over DDS in lock-step (--dds), which must give the same trace.

Run with the venv of scripts/setup_venv.sh:

    .venv/bin/python -m pytest tests/python/test_experiments.py          # all (~1-2 min)
    .venv/bin/python -m pytest -m "not slow" tests/python/test_experiments.py   # offline parts only

The closed-loop tests (marked slow) run the runner once per module: 4 runs
each (seeds 2000..2003; targets drawn from Table I with those seeds) of
regulation and pivoting with the default estimator (Ks adaptation, torque
form, height measurement: config/default.yaml) and pivoting with the
paper's estimator (config/paper.yaml) without adaptation, 10 s after the
approach each.  The thresholds are the paper's figures (docs/design.md
section 7), which are means over the runs, here too: regulation mean final
estimate error at most 2 mm and 0.04 rad, pivoting with adaptation at most
0.02 rad; pivoting without adaptation must be measurably worse (its mean
theta_c estimate error at least twice, and 0.02 rad more than, that with
adaptation); every run must keep contact and end with a zero twist.
Nothing is hard-coded: every figure comes from the recorded ground truth.

Over DDS (on a private random ROS_DOMAIN_ID, discovery on localhost): two
lock-step runs of one seed give the same trace byte for byte, and a run with
noise and tag jitter off gives the headless run's trace (at the CSV's
7 significant digits).

The binaries (conftest.py): the debug node ($COMPLIANT_PIVOT_BIN if set) and
the debug headless runner, both built by scripts/test.sh (the math is
optimised in debug builds too: Cargo.toml's profile.dev). Without rclpy and
the interfaces the DDS tests are skipped (failed under CI).
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from experiments import analysis, protocol

RUNNER = Path(__file__).resolve().parents[2] / "scripts" / "run_experiments.py"

RUNS = 4
DURATION = 10.0
SEED = 2000
EXPS = ["regulation_default", "pivoting_default", "pivoting"]


# ---------------------------------------------------------------------------
# Offline: the metrics on synthetic series

def _series(n=300, dt=0.01, mode=analysis.MODE_REGULATE, approach=50):
    """A synthetic run: ``approach`` samples in APPROACH, then ``n`` in
    ``mode``; estimate = truth + an error decaying to 1 mm / 0.01 rad."""
    t0 = 1000.0
    states, gts = [], []
    for i in range(approach + n):
        stamp = t0 + i * dt
        m = 1 if i < approach else mode
        tt = max(0.0, (i - approach) * dt)
        x_true, th_true, f_true = 0.2 + 0.01 * math.exp(-tt), 0.3 + 0.05 * math.exp(-tt), -1.2
        x_hat, th_hat, f_hat = x_true + 0.001, th_true + 0.01, f_true - 0.05
        states.append(analysis.StateRow(
            stamp=stamp, mode=m, x_c=x_hat, theta_c=th_hat, f_c=f_hat, k_s=0.2,
            var_x_c=0, var_theta_c=0, var_f_c=0, var_k_s=0,
            x_e=0.3, y_e=0.04, theta_e=0.7, f_e=-1.2, tau_e=-0.1, nis=1.0, x_d=0.2, theta_d=0.3, f_d=-1.25,
            cmd_x=0, cmd_y=0, cmd_theta=0, in_contact=1.0, saturated=0.0, force_guard=0.0, initialised=1.0,
            fault=""))
        if i % 2 == 0:   # ground truth at half the rate, offset stamps
            gts.append(analysis.GtRow(stamp=stamp + 0.002, in_contact=1.0, x_c=x_true, theta_c=th_true,
                                      f_c=f_true, k_s=0.25, x_e=0.3, y_e=0.04, theta_e=0.7, deflection=-0.4))
    return states, gts


def test_join_and_metrics_on_synthetic_run():
    states, gts = _series()
    cols = analysis.join(states, gts)
    assert abs(cols["t"][50]) < 1e-9 and cols["t"][0] < 0   # time from the end of the approach
    m = analysis.run_metrics(cols, "regulation")
    assert m["manipulated"] and m["contact_kept"]
    assert m["final_est_x_c"] == pytest.approx(0.001, abs=2e-5)
    assert m["final_est_theta_c"] == pytest.approx(0.01, abs=2e-4)
    assert m["final_est_f_c"] == pytest.approx(0.05, abs=1e-6)
    # task error: x_true - x_d decays as 0.01 e^-t: < 2 mm after ln(5) = 1.61 s;
    # theta: 0.05 e^-t < 0.02 after ln(2.5) = 0.92 s
    assert m["t_converge"] == pytest.approx(math.log(5.0), abs=0.02)


def test_consistency_of_an_honest_and_of_a_too_large_covariance():
    """scripts/consistency.py: errors drawn with the reported variances give
    about 68 % 1-sigma coverage and 95 % of the NEES in its band; the same
    errors under a covariance 100 times too large give coverage near 1 and
    almost no NEES in the band."""
    sys.path.insert(0, str(RUNNER.parent))
    import consistency
    rng = np.random.default_rng(7)
    n = 20000
    t = np.arange(n) * 0.001
    sig = np.array([1e-3, 1e-2, 5e-2])
    cols = {"t": t, "mode": np.full(n, float(analysis.MODE_REGULATE))}
    for i, q in enumerate(analysis.QUANTITIES):
        cols["gt_" + q] = np.zeros(n)
        cols[q] = rng.normal(0.0, sig[i], n)
        cols["var_" + q] = np.full(n, sig[i] ** 2)
    cols["nis"] = rng.chisquare(3, n)
    honest = consistency.run_consistency(cols, 0.0, 3)
    for q in analysis.QUANTITIES:
        assert honest["cover_" + q] == pytest.approx(0.683, abs=0.015), q
    assert honest["nees_in_band"] == pytest.approx(0.95, abs=0.01)
    assert honest["nees_median"] == pytest.approx(2.37, abs=0.1)
    assert honest["nis_in_band"] == pytest.approx(0.95, abs=0.01)
    for q in analysis.QUANTITIES:
        cols["var_" + q] = cols["var_" + q] * 100.0
    cols["nis"] = cols["nis"] / 100.0
    big = consistency.run_consistency(cols, 0.0, 3)
    assert all(big["cover_" + q] > 0.99 for q in analysis.QUANTITIES)
    assert big["nees_in_band"] < 0.01 and big["nis_in_band"] < 0.01
    # The first seconds are left out.
    assert consistency.run_consistency(cols, 10.0, 3)["samples"] == pytest.approx(n / 2, abs=2)


def test_contact_loss_and_no_convergence_are_reported():
    states, gts = _series()
    gts = [g if not (1000.9 < g.stamp < 1001.0) else g._replace(in_contact=0.0) for g in gts]
    cols = analysis.join(states, gts)
    m = analysis.run_metrics(cols, "pivoting")
    assert not m["contact_kept"] and m["contact_lost_samples"] > 0
    assert math.isnan(m["final_task_f_c"])
    t = np.linspace(0, 5, 501)
    assert analysis.convergence_time(t, np.full_like(t, 0.01), np.zeros_like(t)) is None
    assert analysis.convergence_time(t, np.zeros_like(t), np.zeros_like(t)) == 0.0


def test_csv_round_trip(tmp_path):
    cols = analysis.join(*_series(n=20, approach=5))
    analysis.write_csv(tmp_path / "r.csv", cols)
    back = analysis.read_csv(tmp_path / "r.csv")
    for k in ("t", "x_c", "gt_theta_c", "mode"):
        np.testing.assert_allclose(back[k], cols[k], rtol=1e-6, atol=1e-9)


def test_summary_counts_failures():
    ok = {"ok": True, "run": 0, "metrics": {k: 0.001 for k in analysis.METRIC_KEYS} | {"t_converge": 2.0}}
    bad = {"ok": False, "run": 1, "failure": "goal rejected", "metrics": {}}
    s = analysis.summarize([ok, bad])
    assert s["runs"] == 2 and s["ok"] == 1 and s["failed"] == [(1, "goal rejected")]
    table = analysis.markdown_table([("x", s, "paper")])
    assert "1/2" in table


def test_targets_from_seed_in_table_i_ranges():
    a, b = protocol.draw_targets(7), protocol.draw_targets(7)
    assert a == b and protocol.draw_targets(8) != a
    for k, (lo, hi) in protocol.TARGET_RANGES.items():
        assert lo <= a[k] <= hi


def test_runner_rejects_bad_arguments():
    py = sys.executable
    r = subprocess.run([py, str(RUNNER), "--experiments", "nonsense", "--runs", "1"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "unknown experiment" in r.stderr
    r = subprocess.run([py, str(RUNNER), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "pivoting_default" in r.stdout


def test_papers_rows_load_paper_yaml_and_the_default_rows_do_not():
    for key, exp in protocol.EXPERIMENTS.items():
        args = exp.param_args()
        assert args[:2] == ["--params-file", str(protocol.DEFAULT_PARAMS)], key
        assert (str(protocol.PAPER_PARAMS) in args) == ("paper" in exp.label), key
    assert protocol.PAPER_PARAMS.exists()


def test_robustness_rows_and_verdict():
    import run_robustness as rb
    # The rows, each a change of the plant or of the mount.
    for key in ("bar_0.07", "bar_0.09", "bar_0.14", "ks_0.08_linear", "ks_0.5_stiffening",
                "rest_offset_+0.04", "rest_offset_-0.04", "tilt_0.1", "tilt_0.2", "tag_yaw_0.3",
                "tag_yaw_1", "sensor_roll_90", "sensor_roll_180", "noise_x2", "lag_50ms", "bias_0.5N",
                "friction_hard"):
        assert key in rb.ROWS, key
    # A told sensor roll is told to both sides, the same angle.
    roll = rb.ROWS["sensor_roll_90"]
    assert roll.mock_set[0].split("=", 1)[1] == roll.node_params[0].split(":=", 1)[1]
    # A shorter bar starts with its tip 2 cm above the table.
    x_e, y_e, _ = rb.ROWS["bar_0.07"].start
    assert abs(y_e - 0.07 * math.sin(rb.REST_ANGLE) - 0.02) < 1e-3
    args = rb.parse_args(["--rows", "bar_0.07", "--runs", "3", "--domain", "77"])
    argv = rb.row_argv(args, rb.ROWS["bar_0.07"])
    assert argv[argv.index("--start") + 1] == f"{x_e:g},{y_e:g},0.75"
    assert argv[argv.index("--runs") + 1] == "3" and "physics.bar_length=0.07" in argv
    good = {"runs": 2, "ok": 2, "final_est_x_c": {"mean": 0.0015, "worst": 0.003},
            "final_task_x_c": {"mean": 0.001, "worst": 0.002},
            "final_est_theta_c": {"mean": 0.005, "worst": 0.02},
            "final_task_theta_c": {"mean": 0.004, "worst": 0.01}}
    assert rb.verdict(good) == "yes"
    assert rb.verdict({**good, "ok": 1}).startswith("no: 1 run(s) lost")
    assert "est_x_c 2.5 mm" in rb.verdict({**good, "final_est_x_c": {"mean": 0.0025, "worst": 0.003}})
    assert "task_theta_c" in rb.verdict({**good, "final_task_theta_c": {"mean": 0.011, "worst": 0.02}})
    with pytest.raises(SystemExit):
        rb.parse_args(["--rows", "nonsense"])
    # Noise is never told: the tare measures it; every mock noise profile is a row.
    assert rb.ROWS["noise_x2"].node_params == ()
    for name in ("lowpass_10hz", "ar1_0.9", "quantised", "drift", "pr2_recording"):
        row = rb.ROWS[f"noise_{name}"]
        assert row.mock_set == (f"physics.noise_profile={name}",) and row.node_params == (), row
    # Headless by default; --dds runs the node binary over DDS.
    assert "--dds" not in argv and "--node-bin" not in argv
    dds = rb.row_argv(rb.parse_args(["--rows", "bar_0.07", "--dds"]), rb.ROWS["bar_0.07"])
    assert "--dds" in dds and "--node-bin" in dds


def test_the_mock_line_survives_a_run_that_stepped_no_time():
    """A run whose node never came up leaves a lock-step mock with no time
    stepped: the report says so instead of dividing by zero."""
    import run_experiments
    stats = {"lockstep": True, "sim_time": 0.0, "elapsed": 0.0, "step_timeouts": 0, "late_twists": 0}
    line = run_experiments.mock_line({"e": [{"mock": stats}]})
    assert "no time stepped" in line, line
    stats = {**stats, "sim_time": 10.0, "elapsed": 20.0}
    assert "0.500x real time" in run_experiments.mock_line({"e": [{"mock": stats}]})


def test_results_document_is_assembled_from_the_reports(tmp_path):
    """scripts/assemble_results.py: the rows of each invocation, in the
    protocol's order, every invocation's provenance and its report, the
    robustness reports with their headings demoted."""
    sys.path.insert(0, str(RUNNER.parent))
    import assemble_results as ar
    head = ("| experiment | runs ok | estimate error x_c [mm] |\n|---|---|---|\n")
    labels = {k: e.label for k, e in protocol.EXPERIMENTS.items()}
    dirs = []
    for name, keys in (("a", ["pivoting_default"]), ("b", ["regulation", "regulation_default"])):
        d = tmp_path / name
        d.mkdir()
        rows = "".join(f"| {labels[k]} | 1/1 | 0.{i}1 |\n" for i, k in enumerate(keys))
        (d / "results.md").write_text(f"# Experiments\n\nCommand: `run {name}`  \nCode: git abc{name}\n\n"
                                      f"{head}{rows}\n## Against the targets\n")
        (d / "summary.json").write_text(json.dumps({"summaries": {}}))
        dirs.append(d)
    rob = tmp_path / "rob"
    rob.mkdir()
    (rob / "robustness.md").write_text("# Robustness\n\nCommand: `rob`\n\n| row |\n|---|\n| nominal |\n")
    doc = ar.assemble(dirs, [rob], notes="A note.")
    order = [doc.index(f"| {labels[k]} | 1/1") for k in ("regulation", "regulation_default", "pivoting_default")]
    assert order == sorted(order), doc
    for needle in ("- Command: `run a`", "- Code: git abcb", "- Command: `rob`", "### Robustness",
                   "| nominal |", "A note.", "### Experiments", "#### Against the targets"):
        assert needle in doc, needle


# ---------------------------------------------------------------------------
# Closed loop: headless (the runner's default), and the DDS path beside it

@pytest.fixture(scope="module")
def experiments(headless_binary, tmp_path_factory):
    """The runner, once, headless: the node's core against the mock's
    physics in one process (src/headless), on two jobs."""
    out = tmp_path_factory.mktemp("experiments")
    argv = [sys.executable, str(RUNNER), "--runs", str(RUNS), "--duration", str(DURATION),
            "--seed", str(SEED), "--experiments", ",".join(EXPS), "--out", str(out),
            "--headless-bin", str(headless_binary), "--jobs", "2"]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    log = f"runner exit {r.returncode}\n--- stdout\n{r.stdout}\n--- stderr\n{r.stderr[-4000:]}"
    assert r.returncode in (0, 1), log
    recs = {}
    for key in EXPS:
        files = sorted((out / key).glob("run_*.json"))
        assert len(files) == RUNS, f"{key}: {len(files)} run records\n{log}"
        recs[key] = [json.loads(f.read_text()) for f in files]
    assert (out / "results.md").exists()
    return {"recs": recs, "log": log, "out": out}


def _why(experiments, key):
    return "\n".join(f"{key} run {r['run']}: ok={r['ok']} failure={r.get('failure')} "
                     f"metrics={ {k: v for k, v in (r.get('metrics') or {}).items() if k.startswith('final')} }"
                     for r in experiments["recs"][key]) + "\n" + experiments["log"][-3000:]


def _mean(experiments, key, metric):
    return float(np.mean([r["metrics"][metric] for r in experiments["recs"][key]]))


@pytest.mark.slow
def test_every_run_succeeds_keeps_contact_and_ends_with_zero_twist(experiments):
    for key, recs in experiments["recs"].items():
        for r in recs:
            assert r["goal"].get("success"), f"goal failed\n{_why(experiments, key)}"
            assert r["metrics"]["manipulated"] and r["metrics"]["contact_kept"], _why(experiments, key)
            assert r["twist_after"]["n"] > 0 and r["twist_after"]["zero"], _why(experiments, key)
            assert r["ok"], _why(experiments, key)
            # the phase after the approach lasted the goal's duration
            assert r["metrics"]["manip_duration"] == pytest.approx(DURATION, abs=0.3), _why(experiments, key)


@pytest.mark.slow
def test_regulation_estimate_within_the_papers_figures(experiments):
    key = "regulation_default"
    assert _mean(experiments, key, "final_est_x_c") <= 0.002, _why(experiments, key)
    assert _mean(experiments, key, "final_est_theta_c") <= 0.04, _why(experiments, key)


@pytest.mark.slow
def test_pivoting_with_adaptation_within_the_papers_figure(experiments):
    key = "pivoting_default"
    assert _mean(experiments, key, "final_est_theta_c") <= 0.02, _why(experiments, key)


@pytest.mark.slow
def test_pivoting_without_adaptation_measurably_worse(experiments):
    without = _mean(experiments, "pivoting", "final_est_theta_c")
    with_ = _mean(experiments, "pivoting_default", "final_est_theta_c")
    assert without >= 2.0 * with_ and without - with_ >= 0.02, (
        f"pivoting theta_c estimate error without adaptation {without:.4f} rad, with {with_:.4f} rad\n"
        + _why(experiments, "pivoting") + _why(experiments, "pivoting_default"))


# Lock-step's cost is per step (a DDS round trip, about 4 ms on a loaded
# 2-core machine), so the closed loops over DDS step at 250 Hz, a rate wrist
# sensors publish at (the node's windows are times, not sample counts).
RATE = ["--mock-set", "node.loop_rate=250", "--mock-set", "node.pose_rate=250"]


@pytest.mark.slow
def test_lockstep_runs_of_one_seed_are_identical(ros_environment, node_binary, tmp_path):
    """Lock-step (the runner's default): two runs of one experiment with one
    seed give the same CSV trace byte for byte (the node on /clock with its
    default timeouts, the mock stepping in sim time).  A difference names
    the first differing row and columns."""
    outs = []
    for i in range(2):
        out = tmp_path / f"r{i}"
        argv = [sys.executable, str(RUNNER), "--dds", "--runs", "1", "--duration", "2", "--seed", str(SEED),
                "--experiments", "pivoting_default", "--out", str(out), *RATE,
                "--node-bin", str(node_binary), "--domain", os.environ["ROS_DOMAIN_ID"]]
        r = subprocess.run(argv, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"runner exit {r.returncode}\n{r.stdout}\n{r.stderr[-3000:]}"
        outs.append((out / "pivoting_default" / "run_0.csv").read_text().splitlines())
    a, b = outs
    if a != b:
        head = a[0].split(",")
        i = next((k for k, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
        cols = ([h for h, x, y in zip(head, a[i].split(","), b[i].split(",")) if x != y]
                if i < min(len(a), len(b)) else "length")
        pytest.fail(f"{len(a)} vs {len(b)} rows; first difference at row {i}: {cols}\n{a[i] if i < len(a) else ''}\n"
                    f"{b[i] if i < len(b) else ''}")


# Noise and tag jitter off: both paths then compute the same numbers (the
# physics agree to rounding: test_sim_equivalence.py; the node's core is the
# same code), so the traces agree to within rounding carried by the loop.
# The twist's consumer is a Servo-like one (100 Hz, 20 ms: consumer.py),
# so that both mocks' consumer models are compared too.
QUIET = ["--mock-set", "physics.noise_force=0", "--mock-set", "physics.noise_torque=0",
         "--mock-set", "node.tag_jitter_position=0", "--mock-set", "node.tag_jitter_angle=0",
         "--mock-set", "node.consumer_rate=100", "--mock-set", "node.consumer_delay=0.02"]


def _trace(out, key="pivoting_default"):
    lines = (out / key / "run_0.csv").read_text().splitlines()
    return lines[0].split(","), [ln.split(",") for ln in lines[1:]]


def _isnum(v):
    try:
        float(v)
        return True
    except ValueError:
        return False


@pytest.mark.slow
def test_headless_equals_the_lockstep_run_over_dds(ros_environment, node_binary, headless_binary, tmp_path):
    """One seed, noise and jitter off: the headless run and the real node
    against the rclpy mock over DDS give the same trace, row for row, at
    the CSV's precision (7 significant digits): at least 99.9 % of the
    cells identical, the others one unit of the last digit apart (a value
    that rounding puts on the other side of a digit)."""
    outs = {}
    for mode in ("dds", "headless"):
        out = tmp_path / mode
        argv = [sys.executable, str(RUNNER), "--runs", "1", "--duration", "2", "--seed", str(SEED),
                "--experiments", "pivoting_default", "--out", str(out), *QUIET, *RATE]
        argv += (["--dds", "--node-bin", str(node_binary), "--domain", os.environ["ROS_DOMAIN_ID"]]
                 if mode == "dds" else ["--headless-bin", str(headless_binary), "--fixed-tare"])
        r = subprocess.run(argv, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"{mode}: runner exit {r.returncode}\n{r.stdout}\n{r.stderr[-3000:]}"
        outs[mode] = _trace(out)
    (hd, d), (hh, h) = outs["dds"], outs["headless"]
    assert hd == hh and len(d) == len(h) and len(d) > 100, (len(d), len(h))
    cells = [(i, c, a, b) for i, (ra, rb) in enumerate(zip(d, h)) for c, (a, b) in enumerate(zip(ra, rb))]
    # -0 and 0 are the same number (the sign of a zero force is not kept alike).
    differ = [(i, hd[c], a, b) for i, c, a, b in cells
              if a != b and not (_isnum(a) and _isnum(b) and float(a) == float(b))]
    assert len(differ) <= 0.001 * len(cells), f"{len(differ)} of {len(cells)} cells differ: {differ[:5]}"
    for i, col, a, b in differ:
        assert _isnum(a) and _isnum(b), (i, col, a, b)
        assert abs(float(a) - float(b)) <= 1.1e-6 * max(abs(float(a)), abs(float(b))), (i, col, a, b)


def test_headless_results_do_not_depend_on_the_jobs(headless_binary, tmp_path):
    """Two seeds on one job and on two: the same traces, byte for byte."""
    texts = []
    for jobs in (1, 2):
        out = tmp_path / f"j{jobs}"
        argv = [sys.executable, str(RUNNER), "--runs", "2", "--duration", "1", "--seed", str(SEED),
                "--experiments", "regulation_default", "--out", str(out), "--jobs", str(jobs),
                "--headless-bin", str(headless_binary)]
        r = subprocess.run(argv, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"runner exit {r.returncode}\n{r.stdout}\n{r.stderr[-3000:]}"
        texts.append([(out / "regulation_default" / f"run_{k}.csv").read_text() for k in range(2)])
    assert texts[0] == texts[1]
    assert texts[0][0] != texts[0][1], "two seeds, two traces"


@pytest.mark.slow
@pytest.mark.parametrize("sets", [
    ("node.consumer_rate=100", "node.consumer_delay=0.02", "physics.lag_tau=0.5"),
    ("node.consumer_delay=1.0",),
], ids=["servo_like_and_arm_lag_500ms", "consumer_delay_1s"])
def test_the_stated_consumer_limits_hold(headless_binary, tmp_path, sets):
    """docs/consumers.md: the default gains tolerate a Servo-like consumer
    behind an arm lag of 0.5 s, and a consumer latency of 1 s: every goal
    succeeds, keeps contact, ends within 2 mm and 0.01 rad of its targets."""
    argv = [sys.executable, str(RUNNER), "--runs", "2", "--duration", "15", "--seed", str(SEED),
            "--experiments", "regulation_default,pivoting_default", "--out", str(tmp_path),
            "--headless-bin", str(headless_binary), "--jobs", "2"]
    for s in sets:
        argv += ["--mock-set", s]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"runner exit {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-2000:]}"
    for key in ("regulation_default", "pivoting_default"):
        recs = [json.loads(f.read_text()) for f in sorted((tmp_path / key).glob("run_*.json"))]
        assert len(recs) == 2 and all(rec["ok"] for rec in recs), [rec.get("failure") for rec in recs]
        for rec in recs:
            m = rec["metrics"]
            assert m["final_task_x_c"] <= 0.002 and m["final_task_theta_c"] <= 0.01, (key, m)
