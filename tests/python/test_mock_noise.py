"""Tests of the mock PR2's F/T noise models (scripts/mock_pr2/physics.py,
"Noise models"; the profiles of scripts/mock_pr2/params.py), numpy only."""

import math

import numpy as np
import pytest

from mock_frames import QUIET, grasp_wrench_from_sensor, rot, rpy
from mock_pr2.physics import MockPR2Physics, PhysicsParams

# ---------------------------------------------------------------------------
# F/T noise models (module doc of physics.py, "Noise models"), measured on a
# still arm out of contact: the true wrench is zero, the reading is the noise.
#
# Statistical tolerances.  For N independent gaussian samples of covariance S
# the sample covariance entry has variance (S_ij^2 + S_ii S_jj) / N (Wishart);
# for first-order coloured noise (lag-1 autocorrelation a on every channel) the
# same with N_eff = N (1 - a^2) / (1 + a^2) (Bartlett).  The lag-1
# autocorrelation estimate of an AR(1) sequence has standard error
# sqrt((1 - a^2) / N), and the mean of 6 independent channels that / sqrt 6.
# Every check allows K_SIGMA = 5 standard errors: with fixed seeds the tests
# are deterministic, and a wrong model (a missing sqrt(1 - a^2), the lever
# arm at the wrong point, a transposed factor) is off by many.

from mock_pr2.physics import noise_profiles  # noqa: E402

K_SIGMA = 5.0
STILL = dict(lag_tau=0.0, arm_stiffness=0.0)


def readings(params, n, dt=0.001):
    """n sensor readings of a still arm out of contact (n x 6) and the sim."""
    sim = MockPR2Physics(params)
    W = np.empty((n, 6))
    zero = np.zeros(6)
    for i in range(n):
        sim.step(dt, zero)
        W[i] = sim.sensor_wrench()
    assert not sim.true_state().in_contact
    assert np.array_equal(sim.sensor_wrench(noisy=False), np.r_[params.sensor_bias_force, params.sensor_bias_torque])
    return W, sim


def grasp_rows_ee(sim, params, W):
    """Readings -> wrench at the grasp point in ee axes (the frame of the PR2
    recording), vectorised grasp_wrench_from_sensor for a still arm."""
    p_ee, q_ee = sim.ee_pose()
    R_ee = rot(q_ee)
    R_es = rpy(*params.sensor_rpy)
    d_ee = np.asarray(params.grasp_offset, float) - np.asarray(params.sensor_translation, float)
    F = W[:, :3] @ R_es.T                      # ee axes
    M = W[:, 3:] @ R_es.T - np.cross(d_ee, F)  # M_g = M_s - d x F
    # The same as the per-sample inverse of the sensor model:
    F0, M0 = grasp_wrench_from_sensor(sim, params, W[0])
    assert np.allclose(R_ee @ F[0], F0, atol=1e-12) and np.allclose(R_ee @ M[0], M0, atol=1e-12)
    return np.hstack([F, M])


def assert_cov(X, S, n_eff, what):
    """Sample covariance of X (zero mean) matches S within K_SIGMA standard
    errors entry by entry."""
    C = X.T @ X / len(X)
    tol = K_SIGMA * np.sqrt((S ** 2 + np.outer(np.diag(S), np.diag(S))) / n_eff)
    bad = np.argwhere(np.abs(C - S) > tol)
    assert bad.size == 0, f"{what}: covariance entries {bad.tolist()} off: {C[tuple(bad[0])]:.3e} vs " \
                          f"{S[tuple(bad[0])]:.3e} (tol {tol[tuple(bad[0])]:.1e})"


def lag1(X):
    return np.array([np.corrcoef(X[:-1, j], X[1:, j])[0, 1] for j in range(X.shape[1])])


def sensor_white_cov(sf=0.13, st=0.007):
    return np.diag([sf ** 2] * 3 + [st ** 2] * 3)


def test_noise_profiles_table():
    table = noise_profiles()
    assert list(table) == ["grasp", "sensor_white", "lowpass_10hz", "lowpass_100hz", "lowpass_500hz",
                           "ar1_0.9", "quantised", "drift", "pr2_recording"]
    for name, over in table.items():
        p = PhysicsParams.from_dict(over)
        # The profile name as a parameter gives the same parameters.
        assert PhysicsParams(noise_profile=name) == p.replace(noise_profile=name), name
    assert table["grasp"]["noise_reference"] == "grasp"
    assert table["sensor_white"] == dict(noise_force=0.13, noise_torque=0.007, noise_reference="sensor")
    assert table["lowpass_500hz"]["noise_lowpass_hz"] == 500.0 and table["ar1_0.9"]["noise_ar1"] == 0.9
    assert table["drift"]["noise_drift_force"] == 0.03
    # The default is a datasheet's: white at the sensor origin, no extras.
    d = PhysicsParams()
    assert (d.noise_reference, d.noise_force, d.noise_torque, d.noise_profile) == ("sensor", 0.13, 0.007, None)
    assert d.noise_lowpass_hz == d.noise_ar1 == d.noise_quantum_force == d.noise_drift_force == 0.0
    # An explicit non-default value wins over the profile's.
    q = PhysicsParams(noise_profile="lowpass_10hz", noise_lowpass_hz=50.0)
    assert q.noise_lowpass_hz == 50.0 and q.noise_reference == "sensor"
    # The config's overrides reach it.
    pytest.importorskip("yaml")
    from mock_pr2.config import load_config, physics_params
    r = physics_params(load_config(overrides=["noise_profile=pr2_recording"]))
    assert r.noise_reference == "covariance" and r.noise_covariance_frame == "grasp"


def test_noise_covariance_sensor_frame():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(6, 6)) * np.r_[[0.1] * 3, [0.008] * 3][:, None]
    S = A @ A.T                                     # dense, well away from diagonal
    p = PhysicsParams.from_dict(STILL, noise_reference="covariance", noise_covariance=S.ravel().tolist(),
                                sensor_rpy=[0.2, -0.3, 0.5], seed=11)
    assert np.array_equal(np.asarray(p.noise_covariance), 0.5 * (S + S.T))   # 36 numbers -> 6x6
    n = 4000
    W, _ = readings(p, n)
    assert_cov(W, S, n, "covariance")
    assert np.all(np.abs(lag1(W)) < K_SIGMA / math.sqrt(n))     # white
    # A semi-definite covariance (one force axis only) is drawn too.
    S1 = np.zeros((6, 6))
    S1[2, 2] = 0.01
    W1, _ = readings(p.replace(noise_covariance=S1.tolist()), 200)
    assert np.all(W1[:, [0, 1, 3, 4, 5]] == 0.0) and W1[:, 2].std() > 0.05


@pytest.mark.parametrize("profile, dt", [("lowpass_100hz", 0.001), ("lowpass_10hz", 0.01)])
def test_noise_lowpass_keeps_variance_and_has_exact_lag1(profile, dt):
    p = PhysicsParams(**STILL, noise_profile=profile, seed=5)
    a = math.exp(-2 * math.pi * p.noise_lowpass_hz * dt)   # 0.533 in both cases
    n = 4000
    W, sim = readings(p, n, dt)
    assert_cov(W, sensor_white_cov(), n * (1 - a * a) / (1 + a * a), profile)
    r1 = lag1(W)
    assert abs(r1.mean() - a) < K_SIGMA * math.sqrt((1 - a * a) / (6 * n)), (r1, a)
    # A step of no time (a pose reset) holds the filtered noise.
    w = sim.sensor_wrench()
    sim.set_ee_pose(*sim.ee_pose_integrated())
    assert np.array_equal(sim.sensor_wrench(), w)
    # The 500 Hz filter at 1 kHz is almost white.
    assert math.exp(-2 * math.pi * 500 * 0.001) < 0.05


def test_noise_ar1():
    p = PhysicsParams(**STILL, noise_profile="ar1_0.9", seed=9)
    rho = 0.9
    n = 4000
    W, sim = readings(p, n)
    assert_cov(W, sensor_white_cov(), n * (1 - rho ** 2) / (1 + rho ** 2), "ar1")
    w = sim.sensor_wrench()
    sim.set_ee_pose(*sim.ee_pose_integrated())     # a step of no time: AR(1) does not advance
    assert np.array_equal(sim.sensor_wrench(), w)
    sim.step(0.001, np.zeros(6))
    assert not np.array_equal(sim.sensor_wrench(), w)
    r1 = lag1(W)
    assert abs(r1.mean() - rho) < K_SIGMA * math.sqrt((1 - rho ** 2) / (6 * n)), r1
    # Without the sqrt(1 - rho^2) scaling the variance would be 5.3x: pooled
    # over the 6 channels the ratio is within 25 % of 1.
    ratio = (W ** 2).mean(axis=0) / np.diag(sensor_white_cov())
    assert abs(ratio.mean() - 1) < 0.25


def test_noise_quantised_readings_are_counts():
    p = PhysicsParams(**STILL, noise_profile="quantised", seed=3, sensor_bias_force=[0.3, -0.2, 0.011])
    qf, qt = p.noise_quantum_force, p.noise_quantum_torque
    assert (qf, qt) == (1 / 32, 1 / 1000)
    n = 2000
    W, sim = readings(p, n)
    for cols, q in ((slice(0, 3), qf), (slice(3, 6), qt)):
        k = W[:, cols] / q
        assert np.all(np.abs(k - np.round(k)) < 1e-9)
        assert len(np.unique(k)) > 10            # still noise, not a constant
    # Rounding adds q^2/12 (Sheppard); the bias is in the reading, not the noise.
    X = W - np.r_[p.sensor_bias_force, p.sensor_bias_torque]
    S = sensor_white_cov() + np.diag([qf ** 2 / 12] * 3 + [qt ** 2 / 12] * 3)
    assert_cov(X - X.mean(axis=0), S, n, "quantised")
    # The noise-free reading is not quantised.
    assert sim.sensor_wrench(noisy=False)[2] == pytest.approx(0.011, abs=1e-15)


def test_noise_drift_moves_the_mean_at_the_rate():
    rate = 0.03                                   # N per minute per axis (the "drift" profile)
    # Noise-free: exactly +-rate t / 60 on each force axis, signs from the seed.
    quiet = PhysicsParams(**STILL, **QUIET, noise_drift_force=rate, noise_drift_torque=0.002, seed=4)
    sim = MockPR2Physics(quiet)
    for _ in range(10):
        sim.step(6.0, np.zeros(6))                # one minute
    w = sim.sensor_wrench()
    assert np.allclose(np.abs(w), [rate] * 3 + [0.002] * 3, rtol=1e-12)
    assert np.array_equal(MockPR2Physics(quiet).sensor_wrench(), np.zeros(6))   # t = 0
    signs = {tuple(np.sign(run_drift(quiet.replace(seed=s)))) for s in range(8)}
    assert len(signs) > 1                         # the direction is drawn, not fixed
    # With the profile's white noise: the fitted slope of each force axis.
    p = PhysicsParams(**STILL, noise_profile="drift", seed=8)
    n, dt = 2000, 0.5                             # 1000 s
    W, _ = readings(p, n, dt)
    t = dt * np.arange(1, n + 1)
    se = 0.13 / math.sqrt(((t - t.mean()) ** 2).sum())          # N/s, slope standard error
    for j in range(3):
        slope = np.polyfit(t, W[:, j], 1)[0]
        assert abs(abs(slope) - rate / 60) < K_SIGMA * se, (j, slope * 60)
    for j in range(3, 6):                         # no torque drift in the profile
        assert abs(np.polyfit(t, W[:, j], 1)[0]) < K_SIGMA * 0.007 / math.sqrt(((t - t.mean()) ** 2).sum())


def run_drift(params):
    sim = MockPR2Physics(params)
    sim.step(60.0, np.zeros(6))
    return sim.sensor_wrench()


def test_sensor_white_noise_at_grasp_has_lever_arm_term():
    p = PhysicsParams(**STILL, noise_profile="sensor_white", seed=21)
    sf, st = 0.13, 0.007
    n = 3000
    W, sim = readings(p, n)
    G = grasp_rows_ee(sim, p, W)
    # Sensor 0.18 m behind the grasp point along ee x: at the grasp point the
    # torques about y and z carry l x (force noise), about x (the lever) none.
    lever = 0.18
    expected = [st, math.hypot(st, lever * sf), math.hypot(st, lever * sf)]
    for i in range(3):
        # std of a std estimate: sigma / sqrt(2 N).
        assert G[:, 3 + i].std() == pytest.approx(expected[i], abs=K_SIGMA * expected[i] / math.sqrt(2 * n)), i
    # The cross term: M_g = M_s - d x F, d = +0.18 x  =>  ty_g = ty_s + 0.18 fz, tz_g = tz_s - 0.18 fy.
    assert np.corrcoef(G[:, 4], G[:, 2])[0, 1] == pytest.approx(lever * sf / expected[1], abs=0.05)
    assert np.corrcoef(G[:, 5], G[:, 1])[0, 1] == pytest.approx(-lever * sf / expected[2], abs=0.05)
    # ... while at the sensor the six channels are independent.
    assert_cov(W, sensor_white_cov(), n, "sensor_white")


def test_pr2_recording_profile_reproduces_the_file():
    from mock_pr2.physics import load_noise_file
    data = load_noise_file()
    S = np.asarray(data["covariance"])
    assert data["channels"] == ["fx", "fy", "fz", "tx", "ty", "tz"] and data["frame"] == "grasp"
    assert data["source"] == "Manipulation_Experiment_1.bag" and data["samples"] > 900
    assert np.allclose(np.sqrt(np.diag(S)), data["std"], rtol=1e-3)
    p = PhysicsParams(**STILL, noise_profile="pr2_recording", seed=13)
    assert np.array_equal(np.asarray(p.noise_covariance), S)
    n = 4000
    W, sim = readings(p, n)
    G = grasp_rows_ee(sim, p, W)
    assert_cov(G, S, n, "pr2_recording at the grasp point")
    C = np.corrcoef(G, rowvar=False)
    assert C[2, 4] == pytest.approx(0.77, abs=0.05)      # fz / ty, the recording's strongest
    # At the sensor the same noise has the lever arm: ty and tz grow.
    assert W[:, 4].std() > 1.3 * math.sqrt(S[4, 4])


@pytest.mark.parametrize("overrides, key, message", [
    (dict(noise_reference="datasheet"), "noise_reference", "covariance"),
    (dict(noise_reference="covariance"), "noise_covariance", "needed"),
    (dict(noise_covariance=np.eye(6).tolist()), "noise_covariance", "only with"),
    (dict(noise_reference="covariance", noise_covariance=np.eye(5).tolist()), "noise_covariance", "6x6"),
    (dict(noise_reference="covariance", noise_covariance=(np.eye(6) + np.eye(6, k=1)).tolist()),
     "noise_covariance", "symmetric"),
    (dict(noise_reference="covariance", noise_covariance=np.diag([1, 1, -1, 1, 1, 1.0]).tolist()),
     "noise_covariance", "semi-definite"),
    (dict(noise_reference="covariance", noise_covariance=np.eye(6).tolist(), noise_covariance_frame="ee"),
     "noise_covariance_frame", "grasp"),
    (dict(noise_lowpass_hz=-10.0), "noise_lowpass_hz", ">= 0"),
    (dict(noise_lowpass_hz=float("nan")), "noise_lowpass_hz", "finite"),
    (dict(noise_ar1=1.0), "noise_ar1", r"\[0, 1\)"),
    (dict(noise_ar1=-0.2), "noise_ar1", r"\[0, 1\)"),
    (dict(noise_ar1=0.5, noise_lowpass_hz=100.0), "noise_ar1", "noise_lowpass_hz"),
    (dict(noise_quantum_force=-0.01), "noise_quantum_force", ">= 0"),
    (dict(noise_quantum_torque="fine"), "noise_quantum_torque", "finite"),
    (dict(noise_drift_force=-0.03), "noise_drift_force", ">= 0"),
    (dict(noise_drift_torque=True), "noise_drift_torque", "finite"),
    (dict(noise_profile="ati_nano17"), "noise_profile", "pr2_recording"),
])
def test_noise_params_validation(overrides, key, message):
    with pytest.raises(ValueError, match=r"physics\." + key + ":.*" + message):
        PhysicsParams.from_dict(overrides)
