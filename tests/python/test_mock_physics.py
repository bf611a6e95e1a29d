"""Tests of the mock PR2's physics (scripts/mock_pr2/physics.py), numpy only.

The expected values are computed here from the geometry and statics of
docs/design.md section 2, with an independent rotation helper and an independent
inverse of the sensor transform, so a sign or frame error in the mock fails.
"""

import math

import numpy as np
import pytest

from mock_frames import (QUIET, axis_angle, grasp_wrench_from_sensor, planar_measurement, planar_twist,
                         pushed, rot, rpy, run, spring, surface)
from mock_pr2.physics import MockPR2Physics, PhysicsParams

# ---------------------------------------------------------------------------

@pytest.mark.parametrize("c3", [0.0, 3.0])
@pytest.mark.parametrize("depth", [0.005, 0.02, 0.04])
def test_static_equilibrium_frictionless(c3, depth):
    p = PhysicsParams(**QUIET, spring_c3=c3)
    sim = pushed(p, depth)
    s = sim.true_state()
    o, t, n, k = surface(p)
    L = p.bar_length
    assert s.in_contact
    # Geometry: the tip is on the surface, at distance L from the grasp point.
    tip = sim.tip_position()
    pe = sim.grasp_point()
    assert abs((tip - o) @ n) < 1e-12
    assert np.linalg.norm(tip - pe) == pytest.approx(L, abs=1e-12)
    assert math.sin(s.theta_c) == pytest.approx(s.y_e / L, abs=1e-12)
    assert math.cos(s.theta_c) > 0
    assert s.x_c == pytest.approx((tip - o) @ t, abs=1e-12)
    dx = s.x_e - s.x_c
    assert dx == pytest.approx(L * math.cos(s.theta_c), abs=1e-12)
    # Spring: d = theta_c - theta_e + theta_0 < 0 pushing down, tau_e = tau(d).
    assert s.deflection == pytest.approx(s.theta_c - s.theta_e + p.theta_0, abs=1e-12)
    assert s.deflection < 0
    meas = planar_measurement(sim, p)
    assert meas["tau_e"] == pytest.approx(spring(s.deflection, p), rel=1e-9)
    assert meas["tau_e"] < 0
    # Contact statics without friction: tau_e = dx * fcy, fey = fcy = -N < 0.
    assert meas["tau_e"] == pytest.approx(dx * s.f_c, rel=1e-9)
    assert meas["fey"] == pytest.approx(s.f_c, rel=1e-9)
    assert s.f_c < 0
    assert abs(meas["fex"]) < 1e-12
    # The force on the robot is along +n only (no k component, no moment off k).
    assert abs(meas["F"] @ k) < 1e-12
    assert np.linalg.norm(meas["M"] - (meas["M"] @ k) * k) < 1e-12


def test_friction_balance_and_direction():
    mu = 0.3
    p = PhysicsParams(**QUIET, friction_mu=mu, friction_v_smooth=1e-4, lag_tau=0.0, arm_stiffness=0.0)
    sim = pushed(p, 0.02)
    L = p.bar_length
    for vt in (+0.01, -0.01):
        run(sim, planar_twist(p, vt=vt), 0.05)
        s = sim.true_state()
        meas = planar_measurement(sim, p)
        dx = s.x_e - s.x_c
        # ye constant -> theta_c constant -> the tip slides with the grasp point.
        assert s.tip_velocity == pytest.approx(vt, rel=1e-6)
        N = s.normal_force
        f_t = -meas["fex"]                      # F_env . t
        assert f_t == pytest.approx(-mu * N * math.copysign(1, vt), rel=1e-6)   # opposes sliding
        # Moment balance about the grasp axis: tau(d) = -dx N + ye f_t.
        assert meas["tau_e"] == pytest.approx(spring(s.deflection, p), rel=1e-9)
        assert meas["tau_e"] == pytest.approx(-dx * N + s.y_e * f_t, rel=1e-9)
        assert N == pytest.approx(-spring(s.deflection, p) / (dx + mu * s.y_e * math.copysign(1, vt)), rel=1e-6)
        assert meas["fey"] == pytest.approx(-N, rel=1e-9)
        # ... so the frictionless relation the estimator assumes is off by
        # the factor (dx + mu ye s) / dx.
        ratio = meas["tau_e"] / (dx * s.f_c)
        assert ratio == pytest.approx(1 + mu * s.y_e * math.copysign(1, vt) / dx, rel=1e-6)
        assert abs(ratio - 1) > 0.05
        assert math.sin(s.theta_c) == pytest.approx(s.y_e / L, abs=1e-12)
    # Pushing down at fixed x_e: the bar flattens, the tip slides towards -t,
    # friction pushes the robot along +t.
    run(sim, planar_twist(p, vn=-0.005), 0.05)
    s = sim.true_state()
    assert s.tip_velocity < -1e-4
    assert s.friction_force == pytest.approx(mu * s.normal_force * math.tanh(-s.tip_velocity / 1e-4), rel=1e-9)
    assert s.friction_force > 0
    # At rest the smoothed friction vanishes and the frictionless balance returns.
    run(sim, planar_twist(p), 0.01)
    s = sim.true_state()
    meas = planar_measurement(sim, p)
    assert abs(s.friction_force) < 1e-9
    assert meas["tau_e"] == pytest.approx((s.x_e - s.x_c) * s.f_c, rel=1e-6)


def test_contact_lost_when_lifted_and_zero_wrench():
    p = PhysicsParams(**QUIET)
    sim = pushed(p, 0.02)
    assert sim.true_state().in_contact and sim.true_state().f_c < -0.3
    L = p.bar_length
    lost_at = None
    for _ in range(4000):
        sim.step(0.001, planar_twist(p, vn=+0.02))
        s = sim.true_state()
        if not s.in_contact:
            lost_at = s.y_e
            break
    assert lost_at is not None, "the bar never left the surface"
    # Contact ends when the tip at the rest angle clears the surface.
    assert lost_at == pytest.approx(L * math.sin(s.theta_e - p.theta_0), abs=5e-5)
    run(sim, planar_twist(p, vn=+0.02), 0.2)
    s = sim.true_state()
    assert not s.in_contact
    assert s.f_c == 0.0 and s.deflection == 0.0
    assert s.theta_c == pytest.approx(s.theta_e - p.theta_0, abs=1e-12)
    assert np.all(sim.sensor_wrench(noisy=False) == 0.0)
    F, M = sim.grasp_wrench()
    assert np.all(F == 0.0) and np.all(M == 0.0)
    # The ee is back at its integrated position (no deflection without load).
    assert np.allclose(sim.ee_pose()[0], sim.ee_pose_integrated()[0], atol=1e-15)


def test_bar_above_surface_never_touches():
    p = PhysicsParams(**QUIET)
    sim = MockPR2Physics(p)
    s = sim.true_state()
    L = p.bar_length
    assert not s.in_contact
    # Default start: tip 2 cm above the surface, bar at its rest angle.
    assert s.y_e - L * math.sin(s.theta_c) == pytest.approx(0.02, abs=1e-3)
    assert s.theta_c == pytest.approx(0.73, abs=1e-9)
    run(sim, planar_twist(p, vt=0.02), 0.2)           # sideways: still free
    assert not sim.true_state().in_contact


@pytest.mark.parametrize("reference", ["grasp", "sensor"])
def test_noise_level_matches_parameters(reference):
    sf, st = 0.13, 0.007
    p = PhysicsParams(noise_force=sf, noise_torque=st, noise_reference=reference, seed=1234,
                      sensor_rpy=[0.1, 0.4, -0.3])
    sim = MockPR2Physics(p)          # out of contact: the true wrench is zero
    n = 20000
    W = np.empty((n, 6))
    G = np.empty((n, 6))
    for i in range(n):
        sim.step(0.001, np.zeros(6))
        W[i] = sim.sensor_wrench()
        F, M = grasp_wrench_from_sensor(sim, p, W[i])
        G[i, :3], G[i, 3:] = F, M
    assert np.all(sim.sensor_wrench(noisy=False) == 0)
    torque = G[:, 3:] if reference == "grasp" else W[:, 3:]
    for std in W[:, :3].std(axis=0):
        assert std == pytest.approx(sf, rel=0.03)
    for std in torque.std(axis=0):
        assert std == pytest.approx(st, rel=0.03)
    assert np.all(np.abs(W[:, :3].mean(axis=0)) < 4 * sf / math.sqrt(n))
    # White: differences have sqrt(2) sigma, no lag-1 correlation.
    assert W[:, 0].__sub__(np.roll(W[:, 0], 1))[1:].std() == pytest.approx(math.sqrt(2) * sf, rel=0.03)
    assert abs(np.corrcoef(W[:-1, 2], W[1:, 2])[0, 1]) < 0.03
    # The other point carries d x (force noise), d = sensor -> grasp (0.18 m):
    # on axis i its variance grows by sf^2 (|d|^2 - d_i^2).
    p_ee, q_ee = sim.ee_pose()
    R_s = rot(q_ee) @ rpy(*p.sensor_rpy)
    d_s = R_s.T @ (sim.grasp_point() - (p_ee + rot(q_ee) @ np.asarray(p.sensor_translation)))
    assert np.linalg.norm(d_s) == pytest.approx(0.18)
    other = W[:, 3:] if reference == "grasp" else G[:, 3:] @ R_s   # grasp torque in sensor axes
    for i in range(3):
        expected = math.hypot(st, sf * math.sqrt(d_s @ d_s - d_s[i] ** 2))
        assert other[:, i].std() == pytest.approx(expected, rel=0.04), i
    # The same seed gives the same samples.
    sim2 = MockPR2Physics(p)
    sim2.step(0.001, np.zeros(6))
    assert np.array_equal(sim2.sensor_wrench(), W[0])


def test_sensor_frame_transform_rotated_offset_sensor():
    p = PhysicsParams(**QUIET, sensor_translation=[-0.15, 0.02, 0.03], sensor_rpy=[0.3, -0.5, 1.2],
                      grasp_offset=[0.01, 0.0, 0.005], friction_mu=0.2)
    sim = pushed(p, 0.03)
    run(sim, planar_twist(p, vt=0.01), 0.1)   # sliding: friction too
    s = sim.true_state()
    assert s.in_contact and abs(s.friction_force) > 0.01
    o, t, n, k = surface(p)
    F, M = grasp_wrench_from_sensor(sim, p, sim.sensor_wrench(noisy=False))
    F_true, M_true = sim.grasp_wrench()
    assert np.allclose(F, F_true, atol=1e-12)
    assert np.allclose(M, M_true, atol=1e-12)
    # ... and that is the contact force N n + f_t t with moment (tip - pe) x F.
    assert np.allclose(F, s.normal_force * n + s.friction_force * t, atol=1e-12)
    assert np.allclose(M, np.cross(sim.tip_position() - sim.grasp_point(), F), atol=1e-12)
    # The raw reading is not the grasp wrench (the transform matters).
    w = sim.sensor_wrench(noisy=False)
    p_ee, q_ee = sim.ee_pose()
    R_s = rot(q_ee) @ rpy(*p.sensor_rpy)
    assert not np.allclose(w[:3], F, atol=1e-3)
    assert not np.allclose(R_s @ w[3:], M, atol=1e-3)
    # Sign convention and bias.
    q = p.replace(sensor_sign=-1.0, sensor_bias_force=[0.5, -1.0, 2.0], sensor_bias_torque=[0.01, 0.02, -0.03])
    sim_q = pushed(q, 0.03)
    run(sim_q, planar_twist(q, vt=0.01), 0.1)
    assert np.allclose(sim_q.sensor_wrench(noisy=False),
                       -w + np.r_[q.sensor_bias_force, q.sensor_bias_torque], atol=1e-12)
    Fq, Mq = grasp_wrench_from_sensor(sim_q, q, sim_q.sensor_wrench(noisy=False))
    assert np.allclose(Fq, F_true, atol=1e-12) and np.allclose(Mq, M_true, atol=1e-12)


@pytest.mark.parametrize("tilt", [[0.0, 0.26, 0.0], [0.3, 0.0, 0.0], [0.17, -0.2, 0.9]])
def test_tilted_surface_same_planar_quantities(tilt):
    base = PhysicsParams(**QUIET, friction_mu=0.1)
    tilted = base.replace(surface_rpy=tilt, surface_position=[0.5, 0.1, 0.8])
    sims = [MockPR2Physics(base), MockPR2Physics(tilted)]
    for sim in sims:
        sim.set_planar_ee(0.22, 0.07, 0.6)
    # The same planar motion (push, slide, rotate, lift a little), plus an
    # out-of-plane drift that must not change any planar quantity.
    program = [dict(vn=-0.05, vk=0.01), dict(vt=0.01, wk=0.1), dict(vn=-0.005, wk=-0.2, vk=-0.02),
               dict(vt=-0.01), dict(vn=0.01)]
    contacts = 0
    for seg in program:
        for _ in range(300):
            for sim, prm in zip(sims, (base, tilted)):
                sim.step(0.001, planar_twist(prm, **seg))
        a, b = (sim.true_state() for sim in sims)
        for name in ("in_contact", "x_c", "theta_c", "f_c", "k_s", "x_e", "y_e", "theta_e",
                     "deflection", "friction_force"):
            assert getattr(a, name) == pytest.approx(getattr(b, name), abs=1e-9), name
        ma, mb = (planar_measurement(sim, prm) for sim, prm in zip(sims, (base, tilted)))
        for name in ("fey", "fex", "tau_e"):
            assert ma[name] == pytest.approx(mb[name], abs=1e-9), name
        contacts += b.in_contact and b.f_c < -0.1 and abs(b.friction_force) > 1e-3
    assert contacts >= 2, "the program must exercise contact with friction"
    assert sims[0].true_state().z_k == pytest.approx(sims[1].true_state().z_k, abs=1e-12)
    # The tilted sim really is tilted in the base frame.
    assert not np.allclose(sims[0].ee_pose()[0], sims[1].ee_pose()[0], atol=1e-3)


def test_velocity_lag_is_first_order():
    tau = 0.03
    v = np.array([0.02, -0.01, 0.005, 0.0, 0.0, 0.0])
    p = PhysicsParams(**QUIET, lag_tau=tau)
    results = {}
    for dt in (0.0005, 0.001, 0.004):
        sim = MockPR2Physics(p)
        p0 = sim.ee_pose()[0]
        T = 0.06
        run(sim, v, T, dt)
        results[dt] = (sim.ee_twist(), sim.ee_pose()[0] - p0)
    for dt, (twist, disp) in results.items():
        assert np.allclose(twist[:3], v[:3] * (1 - math.exp(-T / tau)), rtol=1e-9, atol=1e-15), dt
        assert np.allclose(disp, v[:3] * (T - tau * (1 - math.exp(-T / tau))), rtol=1e-9, atol=1e-15), dt
    # One time constant: 63.2 %.
    sim = MockPR2Physics(p)
    run(sim, v, tau, 0.001)
    assert sim.ee_twist()[0] / v[0] == pytest.approx(1 - math.exp(-1), rel=1e-9)
    # After a stop the velocity decays with the same time constant.
    run(sim, np.zeros(6), tau, 0.001)
    assert sim.ee_twist()[0] / v[0] == pytest.approx((1 - math.exp(-1)) * math.exp(-1), rel=1e-9)
    # No lag: the command is followed at once.
    sim = MockPR2Physics(p.replace(lag_tau=0.0))
    sim.step(0.001, v)
    assert np.allclose(sim.ee_twist(), v)


def test_full_3d_rotation_integration():
    p = PhysicsParams(**QUIET, lag_tau=0.0)
    sim = MockPR2Physics(p)
    p0, q0 = sim.ee_pose_integrated()
    R0 = rot(q0)
    w = np.array([0.3, -0.5, 0.8])
    T = 1.7
    run(sim, np.r_[0.0, 0.0, 0.0, w], T, 0.001)
    R = rot(sim.ee_pose_integrated()[1])
    assert np.allclose(R, axis_angle(w, np.linalg.norm(w) * T) @ R0, atol=1e-9)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.allclose(sim.ee_pose_integrated()[0], p0, atol=1e-15)
    # A twist in the ee frame: along the ee x axis, whatever the orientation.
    R1 = rot(sim.ee_pose_integrated()[1])
    q1p = sim.ee_pose_integrated()[0]
    for _ in range(500):
        sim.step(0.001, [0.01, 0.0, 0.0, 0.0, 0.0, 0.0], frame="ee")
    assert np.allclose(sim.ee_pose_integrated()[0] - q1p, 0.005 * R1[:, 0], atol=1e-12)
    # Angular velocity in the ee frame about the ee z axis keeps that axis fixed.
    for _ in range(500):
        sim.step(0.001, [0, 0, 0, 0, 0, 0.4], frame="ee")
    R2 = rot(sim.ee_pose_integrated()[1])
    assert np.allclose(R2[:, 2], R1[:, 2], atol=1e-9)
    assert np.allclose(R2, R1 @ axis_angle([0, 0, 1], 0.2), atol=1e-9)


def test_stiffening_spring_secant_grows_with_deflection():
    p = PhysicsParams(**QUIET, lag_tau=0.0)
    sim = MockPR2Physics(p)
    L = p.bar_length
    theta_e = 0.75
    sim.set_planar_ee(0.25, L * math.sin(theta_e - p.theta_0) + 0.0005, theta_e)
    ds, ks = [], []
    for _ in range(60):
        run(sim, planar_twist(p, vn=-0.01), 0.1)
        s = sim.true_state()
        if s.in_contact:
            ds.append(s.deflection)
            ks.append(s.k_s)
            meas = planar_measurement(sim, p)
            assert s.k_s == pytest.approx(meas["tau_e"] / s.deflection, rel=1e-9)
            assert s.k_s == pytest.approx(p.spring_k0 * (1 + p.spring_c3 * s.deflection ** 2), rel=1e-9)
    assert len(ds) > 20 and min(ds) < -0.4
    assert np.all(np.diff(np.abs(ds)) > 0)
    assert np.all(np.diff(ks) > 0)
    assert ks[-1] > 1.4 * p.spring_k0
    # Linear spring: constant K0.
    lin = p.replace(spring_c3=0.0)
    sim = pushed(lin, 0.04)
    assert sim.true_state().k_s == pytest.approx(lin.spring_k0, rel=1e-12)


def test_arm_deflection_under_load():
    p = PhysicsParams(**QUIET, arm_stiffness=3000.0)
    sim = pushed(p, 0.03)
    F, _ = sim.grasp_wrench()
    assert np.linalg.norm(F) > 0.5
    assert np.allclose(sim.ee_pose()[0] - sim.ee_pose_integrated()[0], F / 3000.0, atol=1e-12)
    # Consistency: the statics were solved at the deflected pose.
    s = sim.true_state()
    o, t, n, k = surface(p)
    assert s.y_e == pytest.approx((sim.grasp_point() - o) @ n, abs=1e-15)
    assert math.sin(s.theta_c) == pytest.approx(s.y_e / p.bar_length, abs=1e-12)
    rigid = pushed(p.replace(arm_stiffness=0.0), 0.03)
    # The deflection pushes the ee up: less force than a rigid arm.
    assert rigid.true_state().f_c < s.f_c < 0


def test_approach_contact_and_paper_operating_point():
    p = PhysicsParams(**QUIET)
    sim = MockPR2Physics(p)
    L = p.bar_length
    prev_fc, first = 0.0, None
    for i in range(20000):
        sim.step(0.001, planar_twist(p, vn=-0.01))
        s = sim.true_state()
        assert s.f_c <= prev_fc + 1e-12          # monotone while pushing
        assert abs(s.f_c - prev_fc) < 0.01       # continuous (quasi-static)
        prev_fc = s.f_c
        if s.in_contact and first is None:
            first = s.y_e
        if s.f_c < -1.0:
            break
    assert first == pytest.approx(L * math.sin(0.75 - p.theta_0), abs=2e-4)
    # The default start is chosen so that 1 N lands near the paper's 0.3 rad.
    assert s.theta_c == pytest.approx(0.3, abs=0.03)


def test_negative_branch_tip_ahead():
    p = PhysicsParams(**QUIET, contact_branch="negative", lag_tau=0.0)
    sim = MockPR2Physics(p)
    L = p.bar_length
    theta_e = math.pi - 0.75          # ee pointing up-back, bar tip ahead of the grasp point
    sim.set_planar_ee(0.25, L * math.sin(theta_e - p.theta_0) + 0.001, theta_e)
    run(sim, planar_twist(p, vn=-0.01), 2.0)
    s = sim.true_state()
    meas = planar_measurement(sim, p)
    dx = s.x_e - s.x_c
    assert s.in_contact and dx < 0 and s.f_c < 0 and s.deflection > 0
    assert meas["tau_e"] == pytest.approx(dx * s.f_c, rel=1e-9)


def test_tool_gravity():
    p = PhysicsParams(**QUIET, tool_mass=0.5, tool_com=[0.05, 0.0, 0.01], sensor_rpy=[0.0, 0.3, 0.2])
    sim = MockPR2Physics(p)
    assert not sim.true_state().in_contact
    p_ee, q_ee = sim.ee_pose()
    R_ee = rot(q_ee)
    R_s = R_ee @ rpy(*p.sensor_rpy)
    p_s = p_ee + R_ee @ np.asarray(p.sensor_translation)
    Fg = np.array([0, 0, -9.81 * 0.5])
    com = p_ee + R_ee @ np.asarray(p.tool_com)
    w = sim.sensor_wrench(noisy=False)
    assert np.allclose(w[:3], R_s.T @ Fg, atol=1e-12)
    assert np.allclose(w[3:], R_s.T @ np.cross(com - p_s, Fg), atol=1e-12)


def test_params_validation_and_yaml_profiles():
    with pytest.raises(ValueError, match="bar_length"):
        PhysicsParams(bar_length=-0.1).validate()
    with pytest.raises(ValueError, match="nonsense"):
        PhysicsParams.from_dict({"nonsense": 1})
    with pytest.raises(ValueError, match="sensor_sign"):
        PhysicsParams.from_dict({"sensor_sign": 0.5})
    yaml = pytest.importorskip("yaml")
    assert yaml
    from mock_pr2.config import ConfigError, load_config, physics_params
    cfg = load_config()
    p = physics_params(cfg)
    assert p == PhysicsParams()           # the file's paper profile = the dataclass defaults
    hard = physics_params(load_config(profile="hard", overrides=["physics.friction_mu=0.25",
                                                                 "bar_length=0.14"]))
    assert hard.friction_mu == 0.25 and hard.bar_length == 0.14 and hard.theta_0 == 0.05
    with pytest.raises(ConfigError, match="profile"):
        load_config(profile="nope")
    with pytest.raises(ConfigError, match="nope"):
        load_config(overrides=["physics.nope=1"])
