"""Helpers of the mock's physics tests, written independently of the mock:
the rotations, the surface frame, the inverse of the sensor model and the
paper's planar measurements (docs/design.md section 2), and small drivers.
A sign or frame error in the mock then fails the tests, not both sides."""

import math

import numpy as np

from mock_pr2.physics import MockPR2Physics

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
