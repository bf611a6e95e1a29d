"""Quasi-static physics of the mock PR2: a gripper holding a bar in a compliant
(sprung) grasp, the bar's tip on a flat surface.  Pure numpy, no rclpy.

Written from geometry and statics, independently of the estimator: it never
integrates the EKF's process model ``G(x) u`` nor evaluates its measurement
model ``h(x)``.  Every step the state is recomputed from the end-effector pose
(quasi-static: no inertia, the bar is massless, the spring settles at once).

Conventions (docs/design.md section 2)
---------------------------------
Surface frame: origin ``o``, tangent ``t``, normal ``n`` (out of the surface,
towards the robot), ``k = t x n``; by default the tag frame's x and z axes,
so ``k = -y_tag``.  Planar coordinates of a point ``p``: ``x = (p-o).t``,
``y = (p-o).n``; the out-of-plane coordinate ``z_k = (p-o).k`` is carried
along but does not enter the planar physics (the bar stays in the plane
through the grasp point perpendicular to ``k``).

Grasp point ``pe = p_ee + R_ee grasp_offset`` (zero offset for the PR2
``l_gripper_tool_frame``).  ``theta_e = atan2(a.n, a.t)`` with ``a = R_ee
ee_angle_axis``: the signed angle about ``k`` from ``t`` to the projected
axis.  As on a real parallel gripper, the ee (tool) frame's x axis points
from the wrist through the fingertips towards the bar's tip, so the axis
along ``r = pe - tip`` is the ee's -x (the default ``ee_angle_axis``), and
the wrist F/T sensor sits behind the grasp point on the wrist side
(``sensor_translation`` [-0.18, 0, 0]).

Bar: rigid, length ``L`` from the grasp axis to the tip, angle ``theta_c``:
``r = pe - tip = L [cos theta_c, sin theta_c]`` (so the tip is at ``pe - r``).

Spring: deflection ``d = theta_c - theta_e + theta_0``; torque that the bar
exerts on the gripper about ``k`` (= ``tau_e``, the measured torque at the
grasp point) ``tau(d) = K0 d (1 + c3 d^2)`` (``c3 > 0`` stiffens; ``c3 = 0``
linear).  Rest (free) angle ``theta_free = theta_e - theta_0``.

Contact (rigid surface, rigid bar): if the tip at the free angle would be
below the surface (``ye - L sin theta_free < 0``) and ``ye < L``, the tip is
on the surface, ``sin theta_c = ye / L``; the branch with ``cos theta_c > 0``
(``dx = xe - xc > 0``, the paper's case) by default (param
``contact_branch``).  Then ``d`` follows from the geometry, and the contact
force from the moment balance of the massless bar about the grasp axis:

    F_env = N n + f_t t                 (what the surface pushes on the tip,
                                         transmitted unchanged to the robot)
    M_env = (tip - pe) x F_env          (referred to the grasp point)
    M_env . k = -dx N + ye f_t          (tip - pe = -dx t - ye n)
    spring balance: tau(d) = M_env . k = -dx N + ye f_t

with Coulomb friction at the tip opposing its sliding velocity ``v`` (along
``t``), smoothed near zero: ``f_t = -mu N s``, ``s = tanh(v / v_smooth)``.
Substituting: ``tau(d) = -N (dx + mu ye s)``, so

    N = -tau(d) / (dx + mu ye s),   f_t = -mu N s,   f_c (= f_cy) = -N.

Without friction this is the paper's ``tau_e = dx * fcy`` with ``fcy = -N``.
Pushing down with ``dx > 0``: ``theta_c < theta_free``, ``d < 0``,
``tau_e < 0``, ``N > 0``, ``fey = -F_env.n = -N < 0``.  The tip velocity
``v`` is the change of the geometric contact point ``xc = xe - L cos
theta_c`` over the step (the bar has one degree of freedom and the contact
fixes it, so the tip slides as the kinematics dictate; friction changes only
the forces).  If ``dx + mu ye s`` does not have the sign of ``dx`` (the bar
would wedge, ``mu tan theta_c > 1``) its magnitude is clamped to
``0.1 |dx|``.  Out of contact: ``theta_c = theta_free``, zero contact wrench.

Robot: the commanded twist (linear velocity of the ee origin and angular
velocity, base frame, or ee frame with ``frame="ee"``) passes through a
first-order lag (time constant ``lag_tau``; exact discretisation for a
command held over the step) and is integrated into the full 3D pose (the
rotation by the exact exponential of the step's mean angular velocity).  The
arm deflects under the contact force: actual ee position = integrated
position + ``F_env / arm_stiffness`` (solved by fixed-point iteration; the
contact stiffness is ~ K0/dx^2 ~ 20 N/m << 3000 N/m, so it converges in 2-3
iterations).  The reported ee pose is the actual one (encoder-accurate).

Sensor: frame ``l_force_torque_link`` at ``sensor_translation`` /
``sensor_rpy`` in the ee frame.  It reads the wrench the environment applies
to the robot at the sensor origin: ``F_s = F_env``, ``M_s = M_env + d x F``
with ``d = pe - p_sensor`` (so ``M_env = M_s - d x F``, docs/design.md), plus
optional tool gravity (``tool_mass`` at ``tool_com`` in the ee frame), both
rotated into the sensor frame, times ``sensor_sign`` (-1: a sensor that
reports the opposite convention), plus a constant bias and gaussian noise.

Noise, from the real PR2 recording
----------------------------------
the authors' recording ``Manipulation_Experiment_1.bag`` (969 feedback
messages, 48.7 Hz, 19.9 s of one regulation run, read with ``rosbags``)
holds ``f_e`` and ``tau_e`` (3-vectors) and the planar ``f_c`` ("computed from
f_e") and ``torque_c`` (= ``tau_e.y``, the grasp-point torque about the grasp
axis).  The residuals about a 25-sample moving average are white at that rate
(lag-1 autocorrelation |rho| < 0.13 on every channel), so the per-sample
standard deviation is the std of the first differences / sqrt(2):

    channel    std(diff)   sigma = std(diff)/sqrt2   (2nd-diff / sqrt6)
    f_c        0.179 N     0.126 N                   0.126 N
    torque_c   0.0102 N m  0.0072 N m                0.0071 N m
    f_e x,y,z  0.19, 0.10, 0.13 N  -> 0.133, 0.070, 0.089 N
    tau_e x,y,z 0.0096, 0.0102, 0.0154 -> 0.0068, 0.0072, 0.0109 N m

So docs/design.md section 6's "sample-to-sample noise about 0.13 N / 0.007 N m"
matches the per-sample sigma (std of the differences is sqrt(2) larger:
0.18 N / 0.010 N m).  Defaults: ``noise_force = 0.13`` N and
``noise_torque = 0.007`` N m per axis per sample, white, applied at 1 kHz
(the recording cannot show correlation below 20 ms; assuming the 50 Hz
samples are single 1 kHz samples, the per-sample sigma is the same).
The recording's grasp-point torque noise is correlated with one force axis
(rho 0.77 between f_z and tau_y): what white noise at a sensor origin some
centimetres from the grasp gives.  The default is therefore
``noise_reference = "sensor"``: white and independent per axis at the sensor
origin, as a datasheet states it (the node measures the resulting cross
terms at its tare); ``"grasp"`` (independent at the grasp point, mapped to
the sensor through ``M_s = M_g + d x F``) and the fitted ``pr2_recording``
profile are kept as profiles.

Noise models (all in the sensor frame, the reading the node receives)
---------------------------------------------------------------------
The reading is ``true + bias + n_k + drift(t)``, then quantised:

* ``n_k`` source (``noise_reference``): ``"grasp"`` (above), ``"sensor"`` (the default) (white, independent per axis at the sensor origin with
  ``noise_force`` / ``noise_torque``, as a datasheet states it) or
  ``"covariance"``: ``x_k = C w_k``, ``w_k`` standard normal, ``C C^T =
  noise_covariance`` (6x6 or 36 numbers, [fx fy fz tx ty tz]; Cholesky
  factor, an eigen-factor if only semi-definite).  With
  ``noise_covariance_frame = "sensor"`` the covariance is the sensor
  reading's (sensor axes, sensor origin); with ``"grasp"`` it is the
  wrench's at the grasp point in ee axes (as the PR2 recording gives it) and
  is mapped to the sensor by ``f_s = R^T f``, ``m_s = R^T m + (R^T d) x f_s``.
* colouring, at most one of: ``noise_lowpass_hz`` ``fc`` > 0: a first-order
  low-pass as sensor firmware applies, discretised exactly over each step,
  ``n_k = a n_{k-1} + sqrt(1 - a^2) x_k``, ``a = exp(-2 pi fc dt)``: the
  input is scaled by ``sqrt(1 - a^2)`` so that the per-sample (marginal)
  covariance after the filter equals the configured one (the filter narrows
  the band, it does not lower the variance); lag-1 autocorrelation ``a``.
  ``noise_ar1`` ``rho`` in (0, 1): the same recursion per sample with ``a =
  rho`` (innovation scaled by ``sqrt(1 - rho^2)``, marginal variance
  unchanged).  The state starts from a stationary sample; a step of dt = 0
  holds it.  0 = off (white).
* drift (``noise_drift_force`` N/min, ``noise_drift_torque`` N m/min):
  deterministic, linear in the sim time since construction: axis ``i`` of
  the force (torque) reads ``s_i * rate * t / 60`` more, the signs ``s_i =
  +-1`` drawn once from the seed (so each axis drifts at the configured rate,
  the norm at sqrt(3) times it).  Not a random walk: the mean moves at a
  known rate, which a test (and a bias estimator) can check.
* quantisation (``noise_quantum_force`` N, ``noise_quantum_torque`` N m):
  the noisy reading is rounded to the nearest multiple of the count
  (adds q^2/12 of variance); ``sensor_wrench(noisy=False)`` is not.

``noise_profile`` names a set of these (``noise_profiles()``); the PR2
recording's covariance is tests/data/pr2_recording_noise.yaml (written by
scripts/fit_pr2_noise.py).  The noise is drawn once per ``step`` (per
physics step: the node's ``loop_rate``, 1 kHz by default, which is also the
wrench rate); the low-pass uses each step's dt, AR(1) is per step.

Not modelled by the estimator (each a parameter here): the stiffening spring
(``spring_c3``), the rest offset ``theta_0``, tangential friction, the
velocity lag, the arm deflection, sensor bias/sign/gravity, tag jitter (in the
node), and the wrong-branch or wedging cases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from .params import NOISE_FILE, PhysicsParams, load_noise_file, noise_profiles  # noqa: F401 (re-exported)
from .rotations import matrix_to_quat, quat_multiply, quat_to_matrix, rotvec_to_quat, rpy_to_matrix  # noqa: F401

__all__ = [
    "PhysicsParams",
    "TrueState",
    "noise_profiles",
    "load_noise_file",
    "MockPR2Physics",
    "spring_torque",
    "rpy_to_matrix",
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_multiply",
    "rotvec_to_quat",
]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross is ~10x slower than this on 3-vectors; the node runs at 1 kHz.
    return np.array([a[1] * b[2] - a[2] * b[1],
                     a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def spring_torque(d: float, k0: float, c3: float) -> float:
    """Torque of the grasp spring on the gripper for deflection d [rad]."""
    return k0 * d * (1.0 + c3 * d * d)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _psd_factor(c: np.ndarray) -> np.ndarray:
    """C with C C^T = c: Cholesky, or V sqrt(lambda) if c is only semi-definite."""
    try:
        return np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        lam, V = np.linalg.eigh(c)
        return V * np.sqrt(np.clip(lam, 0.0, None))


# ---------------------------------------------------------------------------

@dataclass
class TrueState:
    """Ground truth of one step.  Planar quantities in the surface frame."""
    in_contact: bool
    x_c: float          # tip position along t (also out of contact)
    theta_c: float      # bar angle
    f_c: float          # f_cy = -N (negative pushing down), 0 out of contact
    k_s: float          # effective secant stiffness tau(d) / d (K0 at d = 0)
    x_e: float          # actual grasp point
    y_e: float
    theta_e: float
    deflection: float   # d = theta_c - theta_e + theta_0 (0 out of contact)
    normal_force: float = 0.0    # N >= 0
    friction_force: float = 0.0  # f_t (along t, on the robot)
    tip_velocity: float = 0.0    # sliding velocity of the tip along t
    spring_torque: float = 0.0   # tau(d)
    z_k: float = 0.0             # out-of-plane coordinate of the grasp point
    penetration: bool = False    # grasp point at or below the surface (clamped)
    wedged: bool = False         # friction denominator clamped


class MockPR2Physics:
    """The mock robot: ee pose, bar, spring, contact, arm, F/T sensor.

    >>> sim = MockPR2Physics(PhysicsParams(noise_force=0, noise_torque=0))
    >>> sim.step(0.001, [0, 0, -0.02, 0, 0, 0])   # move down along base z
    """

    def __init__(self, params: Optional[PhysicsParams] = None, rng: Optional[np.random.Generator] = None):
        self.p = params if params is not None else PhysicsParams()
        self.p.validate()
        self.rng = rng if rng is not None else np.random.default_rng(self.p.seed)
        self.time = 0.0
        self._v = np.zeros(6)            # lagged (actual) twist, base frame
        self._F = np.zeros(3)            # contact force on the robot, base frame
        self._xc_prev: Optional[float] = None
        self._theta_prev: Optional[float] = None
        self._friction_s = 0.0
        self._init_noise()
        self.set_surface_pose(self.p.surface_position, matrix_to_quat(rpy_to_matrix(*self.p.surface_rpy)))
        R_es = rpy_to_matrix(*self.p.sensor_rpy)
        self._sensor_R_ee = R_es
        self._sensor_t_ee = np.asarray(self.p.sensor_translation, dtype=float)
        self._grasp_offset = np.asarray(self.p.grasp_offset, dtype=float)
        a = np.asarray(self.p.ee_angle_axis, dtype=float)
        self._ee_axis = a / np.linalg.norm(a)
        if self.p.initial_ee_position is not None:
            q = self.p.initial_ee_quaternion if self.p.initial_ee_quaternion is not None else [0, 0, 0, 1]
            self.set_ee_pose(self.p.initial_ee_position, q)
        else:
            self.set_planar_ee(*self.p.initial_planar)

    def _init_noise(self) -> None:
        """The fixed parts of the noise model (module doc, "Noise models")."""
        p = self.p
        self._noise_C: Optional[np.ndarray] = None     # covariance reference: x = C w, sensor frame
        if p.noise_reference == "covariance":
            C = _psd_factor(np.asarray(p.noise_covariance, dtype=float))
            if p.noise_covariance_frame == "grasp":
                # grasp wrench (ee axes) -> sensor reading (sensor axes):
                # f_s = R^T f, m_s = R^T m + (R^T d) x (R^T f), d = sensor -> grasp.
                Rt = rpy_to_matrix(*p.sensor_rpy).T
                d_s = Rt @ (np.asarray(p.grasp_offset, dtype=float) - np.asarray(p.sensor_translation, dtype=float))
                T = np.zeros((6, 6))
                T[:3, :3] = Rt
                T[3:, 3:] = Rt
                T[3:, :3] = _skew(d_s) @ Rt
                C = T @ C
            self._noise_C = C if np.any(C != 0.0) else None
        self._noise_state: Optional[np.ndarray] = None  # coloured noise n_{k-1}
        self._drift_rate = np.zeros(6)                  # per second, sensor frame
        if p.noise_drift_force > 0.0 or p.noise_drift_torque > 0.0:
            signs = np.where(self.rng.random(6) < 0.5, -1.0, 1.0)
            self._drift_rate = signs * np.repeat([p.noise_drift_force, p.noise_drift_torque], 3) / 60.0

    def _noise(self, dt: float, R_s: np.ndarray, d: np.ndarray) -> np.ndarray:
        """This step's additive noise in the sensor frame (without drift)."""
        p = self.p
        x = np.zeros(6)
        if self._noise_C is not None:
            x = self._noise_C @ self.rng.standard_normal(6)
        elif p.noise_reference != "covariance" and (p.noise_force > 0.0 or p.noise_torque > 0.0):
            w = self.rng.standard_normal(6)
            nf = p.noise_force * w[:3]
            nm = p.noise_torque * w[3:]
            if p.noise_reference == "grasp":
                nm = nm + _cross(R_s.T @ d, nf)   # independent at the grasp point
            x = np.concatenate([nf, nm])
        if p.noise_lowpass_hz > 0.0 or p.noise_ar1 > 0.0:
            if self._noise_state is None:
                self._noise_state = x                   # a stationary start
            elif dt > 0.0:
                if p.noise_lowpass_hz > 0.0:
                    e = -2.0 * math.pi * p.noise_lowpass_hz * dt
                    a, b = math.exp(e), math.sqrt(-math.expm1(2.0 * e))   # b = sqrt(1 - a^2)
                else:
                    a = p.noise_ar1
                    b = math.sqrt(1.0 - a * a)
                self._noise_state = a * self._noise_state + b * x
            return self._noise_state.copy()
        return x

    # ---- configuration ---------------------------------------------------
    def set_surface_pose(self, position: Sequence[float], quaternion: Sequence[float]) -> None:
        """Surface (tag) pose in the base frame."""
        self._o = np.asarray(position, dtype=float).copy()
        q = np.asarray(quaternion, dtype=float)
        self._q_tag = q / np.linalg.norm(q)
        R = quat_to_matrix(self._q_tag)
        t = R @ np.asarray(self.p.surface_tangent_axis, dtype=float)
        n = R @ np.asarray(self.p.surface_normal_axis, dtype=float)
        self._t = t / np.linalg.norm(t)
        self._n = n / np.linalg.norm(n)
        self._k = _cross(self._t, self._n)
        if hasattr(self, "_p_int"):
            self._update(0.0)

    def planar_orientation(self, theta_e: float) -> np.ndarray:
        """Ee rotation matrix with ``ee_angle_axis`` at angle theta_e in the
        plane and the ee y axis along -k (the grasp axis, the bar's rotation
        axis).  For a level table, theta_e = 0 and ``ee_angle_axis`` x: the
        identity; with the default -x: a half turn about y."""
        c, s = math.cos(theta_e), math.sin(theta_e)
        x = c * self._t + s * self._n
        y = -self._k
        z = _cross(x, y)
        R = np.column_stack([x, y, z])
        if not np.allclose(self._ee_axis, [1.0, 0.0, 0.0]):
            # Rotate so that ee_angle_axis (not x) lies at theta_e: find the
            # rotation about the ee y axis that maps ee_angle_axis's in-plane
            # part onto x (ee_angle_axis must be perpendicular to y for this
            # to be exact).
            a = self._ee_axis
            phi = math.atan2(-a[2], a[0])      # angle of a about ee y, from ee x
            cy, sy = math.cos(phi), math.sin(phi)
            Ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
            R = R @ Ry.T
        return R

    def set_planar_ee(self, x_e: float, y_e: float, theta_e: float, z_k: float = 0.0) -> None:
        """Place the (integrated, unloaded) grasp point at planar (x_e, y_e),
        out-of-plane z_k, with ee angle theta_e; velocities reset to zero."""
        R = self.planar_orientation(theta_e)
        pe = self._o + x_e * self._t + y_e * self._n + z_k * self._k
        self.set_ee_pose(pe - R @ self._grasp_offset, matrix_to_quat(R))

    def set_ee_pose(self, position: Sequence[float], quaternion: Sequence[float]) -> None:
        """Set the integrated (commanded) ee pose in the base frame; the
        actual pose adds the arm deflection.  Resets velocities and the
        friction history."""
        self._p_int = np.asarray(position, dtype=float).copy()
        q = np.asarray(quaternion, dtype=float)
        self._q = q / np.linalg.norm(q)
        self._v = np.zeros(6)
        self._F = np.zeros(3)
        self._xc_prev = None
        self._theta_prev = None
        self._update(0.0)

    # ---- dynamics ----------------------------------------------------------
    def step(self, dt: float, twist_cmd: Sequence[float], frame: str = "base") -> None:
        """Advance by dt seconds with a commanded ee twist [vx, vy, vz, wx,
        wy, wz] (velocity of the ee origin and angular velocity), held over
        the step, in the base frame or (frame="ee") the ee frame."""
        dt = float(dt)
        if not (dt >= 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be finite and >= 0, got {dt}")
        cmd = np.asarray(twist_cmd, dtype=float)
        if cmd.shape != (6,):
            raise ValueError("twist_cmd must have 6 components")
        if not np.all(np.isfinite(cmd)):
            cmd = np.zeros(6)            # a real controller would reject it
        if frame == "ee":
            R = quat_to_matrix(self._q)
            cmd = np.concatenate([R @ cmd[:3], R @ cmd[3:]])
        elif frame != "base":
            raise ValueError(f"unknown twist frame {frame!r}")
        tau = self.p.lag_tau
        if dt > 0.0:
            if tau > 0.0:
                alpha = -math.expm1(-dt / tau)          # 1 - exp(-dt/tau)
                # Exact integral of the first-order response over the step.
                disp = cmd * dt + (self._v - cmd) * (tau * alpha)
                self._v = self._v + alpha * (cmd - self._v)
            else:
                disp = cmd * dt
                self._v = cmd.copy()
            self._p_int = self._p_int + disp[:3]
            self._q = quat_multiply(rotvec_to_quat(disp[3:]), self._q)   # base-frame rotation
            self._q /= np.linalg.norm(self._q)
        self.time += dt
        self._update(dt)

    # ---- statics -----------------------------------------------------------
    def _contact(self, pe: np.ndarray, R: np.ndarray, dt: float) -> dict:
        p = self.p
        L = p.bar_length
        rel = pe - self._o
        xe = float(rel @ self._t)
        ye = float(rel @ self._n)
        zk = float(rel @ self._k)
        a = R @ self._ee_axis
        theta_e = math.atan2(float(a @ self._n), float(a @ self._t))
        theta_free = theta_e - p.theta_0
        ye_c = max(ye, 0.0)
        out = dict(xe=xe, ye=ye, zk=zk, theta_e=theta_e, in_contact=False, theta_c=theta_free,
                   d=0.0, tau=0.0, N=0.0, ft=0.0, v=0.0, s=0.0, penetration=ye <= 0.0, wedged=False)
        if ye_c < L and L * math.sin(theta_free) > ye_c:
            th1 = math.asin(ye_c / L)
            th2 = math.pi - th1
            if p.contact_branch == "positive":
                theta_c = th1
            elif p.contact_branch == "negative":
                theta_c = th2
            else:  # continuous: the intersection nearest the previous angle
                ref = self._theta_prev if self._theta_prev is not None else theta_free

                def dist(a_, b_):
                    return abs(math.remainder(a_ - b_, 2.0 * math.pi))
                theta_c = th1 if dist(th1, ref) <= dist(th2, ref) else th2
            # keep theta_c continuous with theta_free (angles are mod 2 pi)
            theta_c = theta_free + math.remainder(theta_c - theta_free, 2.0 * math.pi)
            d = theta_c - theta_e + p.theta_0
            tau = spring_torque(d, p.spring_k0, p.spring_c3)
            dx = L * math.cos(theta_c)
            xc = xe - dx
            v = 0.0
            if dt > 0.0 and self._xc_prev is not None:
                v = (xc - self._xc_prev) / dt
            if p.friction_v_smooth > 0.0:
                s = math.tanh(v / p.friction_v_smooth)
            else:
                s = float(np.sign(v))
            denom = dx + p.friction_mu * ye_c * s
            wedged = False
            if denom * dx <= 0.0 or abs(denom) < 0.1 * abs(dx):
                denom = math.copysign(0.1 * abs(dx), dx) if dx != 0.0 else 1e-6
                wedged = p.friction_mu > 0.0
            N = -tau / denom
            if N > 0.0:
                out.update(in_contact=True, theta_c=theta_c, d=d, tau=tau, N=N,
                           ft=-p.friction_mu * N * s, v=v, s=s, wedged=wedged)
        return out

    def _update(self, dt: float) -> None:
        p = self.p
        R = quat_to_matrix(self._q)
        off = R @ self._grasp_offset
        K = p.arm_stiffness
        F = self._F.copy()
        for _ in range(8):
            p_act = self._p_int + (F / K if K > 0.0 else 0.0)
            c = self._contact(p_act + off, R, dt)
            F_new = c["N"] * self._n + c["ft"] * self._t
            done = K <= 0.0 or float(np.max(np.abs(F_new - F))) < 1e-10
            F = F_new
            if done:
                break
        p_act = self._p_int + (F / K if K > 0.0 else 0.0)
        pe = p_act + off
        rel = pe - self._o
        xe, ye = float(rel @ self._t), float(rel @ self._n)
        L = p.bar_length
        xc = xe - L * math.cos(c["theta_c"])
        self._F = F
        self._R = R
        self._p_act = p_act
        self._pe = pe
        # Tip on (or, out of contact, above) the surface, in the bar's plane.
        self._tip = pe - L * (math.cos(c["theta_c"]) * self._t + math.sin(c["theta_c"]) * self._n)
        M = _cross(self._tip - pe, F)
        self._M = M
        d = c["d"]
        ks = c["tau"] / d if d != 0.0 else p.spring_k0
        self._state = TrueState(
            in_contact=c["in_contact"], x_c=xc, theta_c=c["theta_c"], f_c=-c["N"], k_s=ks,
            x_e=xe, y_e=ye, theta_e=c["theta_e"], deflection=d, normal_force=c["N"],
            friction_force=c["ft"], tip_velocity=c["v"], spring_torque=c["tau"], z_k=float(rel @ self._k),
            penetration=c["penetration"], wedged=c["wedged"])
        if c["in_contact"]:
            self._xc_prev = xc
        else:
            self._xc_prev = None
        self._theta_prev = c["theta_c"]
        self._measure(dt)

    def _measure(self, dt: float = 0.0) -> None:
        p = self.p
        R_s = self._R @ self._sensor_R_ee
        p_s = self._p_act + self._R @ self._sensor_t_ee
        d = self._pe - p_s                      # sensor origin -> grasp point
        F = self._F.copy()
        M = self._M + _cross(d, self._F)
        if p.tool_mass > 0.0:
            Fg = p.tool_mass * np.asarray(p.gravity)
            com = self._p_act + self._R @ np.asarray(p.tool_com)
            F = F + Fg
            M = M + _cross(com - p_s, Fg)
        f = p.sensor_sign * (R_s.T @ F) + np.asarray(p.sensor_bias_force)
        m = p.sensor_sign * (R_s.T @ M) + np.asarray(p.sensor_bias_torque)
        self._wrench_true = np.concatenate([f, m])
        w = self._wrench_true + self._noise(dt, R_s, d)
        if p.noise_drift_force > 0.0 or p.noise_drift_torque > 0.0:
            w = w + self._drift_rate * self.time
        if p.noise_quantum_force > 0.0:
            w[:3] = p.noise_quantum_force * np.round(w[:3] / p.noise_quantum_force)
        if p.noise_quantum_torque > 0.0:
            w[3:] = p.noise_quantum_torque * np.round(w[3:] / p.noise_quantum_torque)
        self._wrench = w

    # ---- accessors ----------------------------------------------------------
    def true_state(self) -> TrueState:
        return self._state

    @property
    def state(self) -> TrueState:
        return self._state

    def ee_pose(self):
        """Actual ee pose in the base frame: (position, quaternion xyzw)."""
        return self._p_act.copy(), self._q.copy()

    def ee_pose_integrated(self):
        """Integrated (commanded, unloaded) ee pose: (position, quaternion)."""
        return self._p_int.copy(), self._q.copy()

    def ee_rotation(self) -> np.ndarray:
        return self._R.copy()

    def ee_twist(self) -> np.ndarray:
        """Actual (lagged) twist of the ee origin, base frame [v, w]."""
        return self._v.copy()

    def grasp_point(self) -> np.ndarray:
        return self._pe.copy()

    def tip_position(self) -> np.ndarray:
        return self._tip.copy()

    def surface_pose(self):
        """True surface (tag) pose in the base frame: (position, quaternion)."""
        return self._o.copy(), self._q_tag.copy()

    def surface_axes(self):
        """(o, t, n, k) in the base frame."""
        return self._o.copy(), self._t.copy(), self._n.copy(), self._k.copy()

    def sensor_pose_in_ee(self):
        """Sensor frame in the ee frame: (translation, quaternion)."""
        return self._sensor_t_ee.copy(), matrix_to_quat(self._sensor_R_ee)

    def sensor_pose(self):
        """Sensor frame in the base frame: (position, rotation matrix)."""
        return self._p_act + self._R @ self._sensor_t_ee, self._R @ self._sensor_R_ee

    def grasp_wrench(self):
        """Noise-free contact wrench on the robot at the grasp point, base
        frame (F_env, M_env); no gravity, bias or sign."""
        return self._F.copy(), self._M.copy()

    def sensor_wrench(self, noisy: bool = True) -> np.ndarray:
        """This step's sensor reading [fx, fy, fz, tx, ty, tz] in the sensor
        frame (noise drawn once per step)."""
        return (self._wrench if noisy else self._wrench_true).copy()
