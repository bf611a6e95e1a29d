"""Tests of the mock PR2's physics (scripts/mock_pr2/physics.py), numpy only.

The expected values are computed here from the geometry and statics of
docs/design.md section 2, with an independent rotation helper and an independent
inverse of the sensor transform, so a sign or frame error in the mock fails.
"""

import math

import numpy as np
import pytest

from mock_pr2.physics import MockPR2Physics, PhysicsParams

QUIET = dict(noise_force=0.0, noise_torque=0.0)


# ---------------------------------------------------------------------------
# Independent helpers

def rot(q):
    """Quaternion [x, y, z, w] -> rotation matrix (written from scratch)."""
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[w*w + x*x - y*y - z*z, 2*(x*y - w*z), 2*(x*z + w*y)],
                     [2*(x*y + w*z), w*w - x*x + y*y - z*z, 2*(y*z - w*x)],
                     [2*(x*z - w*y), 2*(y*z + w*x), w*w - x*x - y*y + z*z]])


def axis_angle(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def rpy(r, p, y):
    return axis_angle([0, 0, 1], y) @ axis_angle([0, 1, 0], p) @ axis_angle([1, 0, 0], r)


def surface(params):
    """(o, t, n, k) from the parameters, computed here."""
    R = rpy(*params.surface_rpy)
    o = np.asarray(params.surface_position, float)
    t = R @ np.asarray(params.surface_tangent_axis, float)
    n = R @ np.asarray(params.surface_normal_axis, float)
    return o, t, n, np.cross(t, n)


def grasp_wrench_from_sensor(sim, params, wrench):
    """Invert the sensor model: sensor reading -> (F_env, M_env) at the grasp
    point, base frame, from the ee pose and the sensor/grasp parameters."""
    p_ee, q_ee = sim.ee_pose()
    R_ee = rot(q_ee)
    R_s = R_ee @ rpy(*params.sensor_rpy)
    p_s = p_ee + R_ee @ np.asarray(params.sensor_translation, float)
    pe = p_ee + R_ee @ np.asarray(params.grasp_offset, float)
    f = (np.asarray(wrench[:3]) - params.sensor_bias_force) / params.sensor_sign
    m = (np.asarray(wrench[3:]) - params.sensor_bias_torque) / params.sensor_sign
    F = R_s @ f
    M_s = R_s @ m
    M_g = M_s - np.cross(pe - p_s, F)        # DESIGN: M_g = M_s - d x F
    return F, M_g


def planar_measurement(sim, params, wrench=None):
    """The paper's measured quantities from the sensor reading."""
    o, t, n, k = surface(params)
    if wrench is None:
        wrench = sim.sensor_wrench(noisy=False)
    F, M = grasp_wrench_from_sensor(sim, params, wrench)
    return dict(fey=-F @ n, fex=-F @ t, tau_e=M @ k, F=F, M=M)


def spring(d, p):
    return p.spring_k0 * d * (1 + p.spring_c3 * d * d)


def planar_twist(params, vt=0.0, vn=0.0, wk=0.0, vk=0.0):
    """Base-frame twist of the ee origin moving the grasp point (zero offset)
    by vt along t, vn along n, vk along k, rotating at wk about k."""
    o, t, n, k = surface(params)
    v = vt * t + vn * n + vk * k
    return np.concatenate([v, wk * k])


def run(sim, twist, seconds, dt=0.001):
    for _ in range(int(round(seconds / dt))):
        sim.step(dt, twist)


def pushed(params, depth=0.02, x_e=0.25, theta_e=0.75):
    """A sim whose grasp point starts just above contact and is pushed `depth`
    further down along -n (quasi-static, no lag settling issues)."""
    sim = MockPR2Physics(params)
    L = params.bar_length
    y_touch = L * math.sin(theta_e - params.theta_0)
    sim.set_planar_ee(x_e, y_touch + 0.001, theta_e)
    run(sim, planar_twist(params, vn=-0.01), (depth + 0.001) / 0.01)
    run(sim, planar_twist(params), 0.3)       # let the lag settle, zero command
    return sim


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
