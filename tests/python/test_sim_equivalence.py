"""The two physics agree: the Python mock's (scripts/mock_pr2/physics.py,
which the DDS lock-step path runs) and its Rust port (sim/, which the
headless runs use), on the same parameters and the same commanded twists.

Without noise the two are the same equations in the same order, so they
agree to rounding: every quantity within 1e-9 of its scale over 4 s of
approach, contact, pivoting motion and sliding, on every mock profile.
With noise the generators differ (numpy's PCG64 and ziggurat; the port's
SplitMix64 and Box-Muller): the per-axis standard deviations of the
reading's noise agree within their sampling error.
"""

import dataclasses
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from mock_pr2.config import load_config, physics_params
from mock_pr2.physics import MockPR2Physics

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def trace_bin():
    subprocess.run(["cargo", "build", "-q", "-p", "compliant_pivot_sim", "--example", "trace"],
                   cwd=ROOT, check=True)
    return ROOT / "target" / "debug" / "examples" / "trace"


def script(n_down=1500, n_pivot=1500, n_slide=1000):
    """(dt, twist, frame) steps: down along base z, a rotation in the ee
    frame (pivoting), a slide along base x."""
    steps = [(0.001, [0.0, 0.0, -0.02, 0.0, 0.0, 0.0], "base")] * n_down
    steps += [(0.001, [0.0, 0.0, -0.002, 0.0, 0.15, 0.0], "ee")] * n_pivot
    steps += [(0.001, [0.01, 0.0, 0.0, 0.0, 0.0, 0.0], "base")] * n_slide
    return steps


def python_trace(params, steps):
    sim = MockPR2Physics(params)

    def line():
        s = sim.true_state()
        p, q = sim.ee_pose()
        return [float(s.in_contact), s.x_c, s.theta_c, s.f_c, s.k_s, s.x_e, s.y_e, s.theta_e, s.deflection,
                *p, *q, *sim.sensor_wrench(noisy=False), *sim.sensor_wrench(noisy=True)]

    rows = [line()]
    for dt, tw, frame in steps:
        sim.step(dt, tw, frame)
        rows.append(line())
    return np.array(rows)


def rust_trace(trace_bin, params, steps, tmp_path):
    path = tmp_path / "physics.yaml"
    path.write_text(yaml.safe_dump({"physics": dataclasses.asdict(params)}))
    text = "".join(f"{dt!r} {' '.join(repr(float(v)) for v in tw)} {frame}\n" for dt, tw, frame in steps)
    r = subprocess.run([str(trace_bin), str(path)], input=text, capture_output=True, text=True, check=True)
    return np.array([[float(v) for v in ln.split()] for ln in r.stdout.splitlines()])


@pytest.mark.parametrize("profile", ["paper", "hard", "ideal"])
def test_noise_free_traces_agree_to_rounding(trace_bin, tmp_path, profile):
    cfg = load_config(profile=profile)
    params = dataclasses.replace(physics_params(cfg), noise_force=0.0, noise_torque=0.0, seed=1)
    steps = script()
    py, rs = python_trace(params, steps), rust_trace(trace_bin, params, steps, tmp_path)
    assert py.shape == rs.shape, (py.shape, rs.shape)
    contact = py[:, 0] == 1.0
    assert contact.any() and not contact.all(), "the script makes and keeps contact"
    scale = np.maximum(np.abs(py).max(axis=0), 1e-3)
    err = np.abs(py - rs) / scale
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() < 1e-9, f"{profile}: step {worst[0]}, column {worst[1]}: {py[worst]} vs {rs[worst]}"


def test_noise_has_the_same_size_in_both(trace_bin, tmp_path):
    cfg = load_config(profile="paper")
    params = dataclasses.replace(physics_params(cfg), seed=5, noise_reference="grasp")
    steps = [(0.001, [0.0] * 6, "base")] * 20000
    py, rs = python_trace(params, steps), rust_trace(trace_bin, params, steps, tmp_path)
    for name, t in (("python", py), ("rust", rs)):
        noise = t[:, 22:28] - t[:, 16:22]
        sd = noise.std(axis=0)
        # Independent at the grasp point: the torque at the sensor also
        # carries the lever times the force noise (0.18 m x 0.13 N).
        want = np.array([0.13, 0.13, 0.13, 0.007, np.hypot(0.007, 0.18 * 0.13), np.hypot(0.007, 0.18 * 0.13)])
        # 20000 samples: the sd's relative sampling error is 0.5 %.
        assert np.all(np.abs(sd / want - 1.0) < 0.03), (name, sd, want)
