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

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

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


# ---------------------------------------------------------------------------
# Rotations (quaternions are [x, y, z, w], as in ROS messages)

def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (the ROS / URDF convention)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def quat_to_matrix(q: Sequence[float]) -> np.ndarray:
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0:
        raise ValueError("zero quaternion")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion [x, y, z, w] with w >= 0."""
    m00, m01, m02 = R[0]
    m10, m11, m12 = R[1]
    m20, m21, m22 = R[2]
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s]
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = [0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s]
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = [(m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = [(m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def quat_multiply(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    """Hamilton product a * b (apply b first, then a)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def rotvec_to_quat(v: Sequence[float]) -> np.ndarray:
    """Exponential map: rotation vector (axis * angle) -> quaternion."""
    x, y, z = (float(c) for c in v)
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return np.array([0.5 * x, 0.5 * y, 0.5 * z, 1.0]) / math.sqrt(1.0 + 0.25 * angle * angle)
    s = math.sin(0.5 * angle) / angle
    return np.array([x * s, y * s, z * s, math.cos(0.5 * angle)])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross is ~10x slower than this on 3-vectors; the node runs at 1 kHz.
    return np.array([a[1] * b[2] - a[2] * b[1],
                     a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def spring_torque(d: float, k0: float, c3: float) -> float:
    """Torque of the grasp spring on the gripper for deflection d [rad]."""
    return k0 * d * (1.0 + c3 * d * d)


# ---------------------------------------------------------------------------
# Parameters

def _vec(n: int):
    return lambda: [0.0] * n


@dataclass
class PhysicsParams:
    """Parameters of the mock's physics.  Defaults: the "paper" profile
    (config/mock_pr2.yaml repeats them with comments).  Lengths in m, angles
    in rad, forces in N, torques in N m, times in s."""

    # Surface (tag) pose in the base frame and which tag axes are t and n.
    surface_position: list = field(default_factory=lambda: [0.6, 0.0, 0.75])
    surface_rpy: list = field(default_factory=_vec(3))          # tilt it in tests
    surface_tangent_axis: list = field(default_factory=lambda: [1.0, 0.0, 0.0])  # t, tag frame
    surface_normal_axis: list = field(default_factory=lambda: [0.0, 0.0, 1.0])   # n, tag frame

    # Grasp and object.
    bar_length: float = 0.12          # L, grasp axis to tip (0.10-0.15 plausible)
    grasp_offset: list = field(default_factory=_vec(3))         # ee frame; 0 for l_gripper_tool_frame
    ee_angle_axis: list = field(default_factory=lambda: [-1.0, 0.0, 0.0])  # ee axis along r (-x: tool x at the tip)
    spring_k0: float = 0.17           # N m/rad, the paper's initial Ks
    spring_c3: float = 3.0            # tau = K0 d (1 + c3 d^2); 0 = linear (DESIGN section 4)
    theta_0: float = 0.02             # grasp rest offset: rest at theta_c = theta_e - theta_0
    contact_branch: str = "positive"  # "positive": cos theta_c > 0 (dx > 0); "negative"; "continuous"
    friction_mu: float = 0.0          # Coulomb coefficient at the tip (paper profile: none)
    friction_v_smooth: float = 0.002  # m/s, f_t = -mu N tanh(v / v_smooth)

    # Arm.
    lag_tau: float = 0.03             # s, first-order velocity tracking; 0 = none
    arm_stiffness: float = 3000.0     # N/m, ee deflects by F_env / K_arm; 0 = rigid

    # Wrist F/T sensor: pose in the ee frame, convention, bias, gravity, noise.
    sensor_translation: list = field(default_factory=lambda: [-0.18, 0.0, 0.0])
    sensor_rpy: list = field(default_factory=_vec(3))
    sensor_sign: float = 1.0          # +1: reports the wrench on the robot; -1: the opposite
    sensor_bias_force: list = field(default_factory=_vec(3))    # sensor frame
    sensor_bias_torque: list = field(default_factory=_vec(3))
    tool_mass: float = 0.0            # kg of a load fixed to the ee (off by default)
    tool_com: list = field(default_factory=_vec(3))             # ee frame
    gravity: list = field(default_factory=lambda: [0.0, 0.0, -9.81])  # base frame
    noise_force: float = 0.13         # N per axis per sample (real PR2, see module doc)
    noise_torque: float = 0.007       # N m per axis per sample
    noise_reference: str = "sensor"   # "sensor" (white there, a datasheet's), "grasp" or "covariance" (see module doc)
    noise_covariance: Optional[list] = None   # 6x6 (or 36) [fx fy fz tx ty tz], N^2 / N^2 m / N^2 m^2
    noise_covariance_frame: str = "sensor"    # covariance given at the "sensor" or at the "grasp" point (ee axes)
    noise_lowpass_hz: float = 0.0     # Hz, first-order firmware low-pass of the noise; 0 = off
    noise_ar1: float = 0.0            # AR(1) coefficient per sample in [0, 1); 0 = off (white)
    noise_quantum_force: float = 0.0  # N per count of the reading; 0 = not quantised
    noise_quantum_torque: float = 0.0  # N m per count; 0 = not quantised
    noise_drift_force: float = 0.0    # N per minute per axis, linear drift (random signs); 0 = none
    noise_drift_torque: float = 0.0   # N m per minute per axis
    noise_profile: Optional[str] = None  # a name of noise_profiles(): its values where a field is at its default

    # Initial grasp point (surface frame) and ee angle; the ee orientation is
    # built so that the ee y axis is -k (the grasp axis along the bar's
    # rotation axis) and the ee x axis is at theta_e in the plane.  The default
    # hangs the bar at its rest angle 0.73 rad with the tip 2 cm above the
    # surface: ye = 0.02 + L sin(0.75 - theta_0).  An approach along -n to
    # |f_c| = 1 N then ends near theta_c = 0.3 (the paper's targets).
    initial_planar: list = field(default_factory=lambda: [0.25, 0.1000, 0.75])  # x_e, y_e, theta_e
    initial_ee_position: Optional[list] = None     # base frame; overrides initial_planar
    initial_ee_quaternion: Optional[list] = None   # [x, y, z, w]; with initial_ee_position

    seed: Optional[int] = None        # noise RNG seed (None: random)

    def __post_init__(self) -> None:
        # A noise profile fills in the fields still at their defaults (an
        # explicit, non-default value wins).  Unknown names: validate().
        if self.noise_profile is not None and self.noise_profile in _PROFILE_NAMES:
            defaults = _field_defaults()
            for key, value in noise_profiles(self.noise_profile).items():
                if getattr(self, key) == defaults[key]:
                    setattr(self, key, value)

    @classmethod
    def from_dict(cls, d: Optional[Mapping[str, Any]] = None, **overrides) -> "PhysicsParams":
        """Build from a mapping (e.g. the ``physics`` section of the YAML);
        unknown keys raise ValueError naming the key."""
        merged = dict(d or {})
        merged.update(overrides)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(merged) - names)
        if unknown:
            raise ValueError(f"unknown physics parameter(s): {', '.join(unknown)}")
        p = cls(**merged)
        p.validate()
        return p

    def replace(self, **changes) -> "PhysicsParams":
        p = dataclasses.replace(self, **changes)
        p.validate()
        return p

    def validate(self) -> None:
        def need(cond: bool, key: str, why: str):
            if not cond:
                raise ValueError(f"physics.{key}: {why} (got {getattr(self, key)!r})")

        def vec3(key: str, allow_none=False):
            v = getattr(self, key)
            if v is None and allow_none:
                return
            try:
                a = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                a = None
            need(a is not None and a.shape == (3,) and np.all(np.isfinite(a)), key,
                 "must be a list of 3 finite numbers")
            setattr(self, key, [float(c) for c in a])

        for key in ("surface_position", "surface_rpy", "surface_tangent_axis", "surface_normal_axis",
                    "grasp_offset", "ee_angle_axis", "sensor_translation", "sensor_rpy",
                    "sensor_bias_force", "sensor_bias_torque", "tool_com", "gravity"):
            vec3(key)
        vec3("initial_ee_position", allow_none=True)
        for key in ("bar_length", "spring_k0", "spring_c3", "theta_0", "friction_mu", "friction_v_smooth",
                    "lag_tau", "arm_stiffness", "sensor_sign", "tool_mass", "noise_force", "noise_torque"):
            v = getattr(self, key)
            need(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), key,
                 "must be a finite number")
            setattr(self, key, float(v))
        need(self.bar_length > 0.0, "bar_length", "must be > 0")
        need(self.spring_k0 > 0.0, "spring_k0", "must be > 0")
        need(self.spring_c3 >= 0.0, "spring_c3", "must be >= 0 (a softening spring can reverse the torque)")
        need(self.friction_mu >= 0.0, "friction_mu", "must be >= 0")
        need(self.friction_v_smooth >= 0.0, "friction_v_smooth", "must be >= 0")
        need(self.lag_tau >= 0.0, "lag_tau", "must be >= 0")
        need(self.arm_stiffness >= 0.0, "arm_stiffness", "must be >= 0 (0 disables)")
        need(self.sensor_sign in (1.0, -1.0), "sensor_sign", "must be +1 or -1")
        need(self.tool_mass >= 0.0, "tool_mass", "must be >= 0")
        need(self.noise_force >= 0.0, "noise_force", "must be >= 0")
        need(self.noise_torque >= 0.0, "noise_torque", "must be >= 0")
        need(self.noise_reference in ("grasp", "sensor", "covariance"), "noise_reference",
             'must be "grasp", "sensor" or "covariance"')
        need(self.noise_profile is None or self.noise_profile in _PROFILE_NAMES, "noise_profile",
             "must be null or one of " + ", ".join(_PROFILE_NAMES))
        for key in ("noise_lowpass_hz", "noise_ar1", "noise_quantum_force", "noise_quantum_torque",
                    "noise_drift_force", "noise_drift_torque"):
            v = getattr(self, key)
            need(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), key,
                 "must be a finite number")
            setattr(self, key, float(v))
        need(self.noise_lowpass_hz >= 0.0, "noise_lowpass_hz", "must be >= 0 Hz (0 = off)")
        need(0.0 <= self.noise_ar1 < 1.0, "noise_ar1", "must be in [0, 1) (0 = white)")
        need(not (self.noise_lowpass_hz > 0.0 and self.noise_ar1 > 0.0), "noise_ar1",
             "cannot be combined with noise_lowpass_hz (both colour the noise; set at most one)")
        need(self.noise_quantum_force >= 0.0, "noise_quantum_force", "must be >= 0 N (0 = off)")
        need(self.noise_quantum_torque >= 0.0, "noise_quantum_torque", "must be >= 0 N m (0 = off)")
        need(self.noise_drift_force >= 0.0, "noise_drift_force", "must be >= 0 N/min (the sign is drawn)")
        need(self.noise_drift_torque >= 0.0, "noise_drift_torque", "must be >= 0 N m/min (the sign is drawn)")
        need(self.noise_covariance_frame in ("sensor", "grasp"), "noise_covariance_frame",
             'must be "sensor" or "grasp"')
        if self.noise_reference == "covariance":
            need(self.noise_covariance is not None, "noise_covariance",
                 'is needed with noise_reference "covariance"')
        else:
            need(self.noise_covariance is None, "noise_covariance",
                 'is used only with noise_reference "covariance"; set that or leave it null')
        if self.noise_covariance is not None:
            try:
                c = np.asarray(self.noise_covariance, dtype=float)
            except (TypeError, ValueError):
                c = None
            need(c is not None and c.shape in ((6, 6), (36,)) and bool(np.all(np.isfinite(c))),
                 "noise_covariance", "must be 6x6 or 36 finite numbers (row-major, [fx fy fz tx ty tz])")
            c = c.reshape(6, 6)
            scale = float(np.max(np.abs(c))) or 1.0
            need(bool(np.allclose(c, c.T, rtol=0.0, atol=1e-9 * scale)), "noise_covariance", "must be symmetric")
            need(float(np.min(np.linalg.eigvalsh(0.5 * (c + c.T)))) >= -1e-10 * scale, "noise_covariance",
                 "must be positive semi-definite")
            self.noise_covariance = [[float(v) for v in row] for row in 0.5 * (c + c.T)]
        need(self.contact_branch in ("positive", "negative", "continuous"), "contact_branch",
             'must be "positive", "negative" or "continuous"')
        t = np.asarray(self.surface_tangent_axis)
        n = np.asarray(self.surface_normal_axis)
        need(np.linalg.norm(t) > 1e-9 and np.linalg.norm(n) > 1e-9
             and abs(np.dot(t, n)) < 1e-6 * np.linalg.norm(t) * np.linalg.norm(n),
             "surface_normal_axis", "t and n must be non-zero and orthogonal")
        need(np.linalg.norm(self.ee_angle_axis) > 1e-9, "ee_angle_axis", "must be non-zero")
        ip = self.initial_planar
        need(isinstance(ip, (list, tuple)) and len(ip) == 3
             and all(isinstance(v, (int, float)) and math.isfinite(v) for v in ip),
             "initial_planar", "must be [x_e, y_e, theta_e]")
        self.initial_planar = [float(v) for v in ip]
        if self.initial_ee_quaternion is not None:
            q = np.asarray(self.initial_ee_quaternion, dtype=float)
            need(q.shape == (4,) and np.all(np.isfinite(q)) and np.linalg.norm(q) > 1e-9,
                 "initial_ee_quaternion", "must be [x, y, z, w], non-zero")
            need(self.initial_ee_position is not None, "initial_ee_quaternion",
                 "needs initial_ee_position")
        if self.seed is not None:
            need(isinstance(self.seed, int) and not isinstance(self.seed, bool), "seed", "must be an integer")


# ---------------------------------------------------------------------------
# Noise profiles

NOISE_FILE = Path(__file__).resolve().parents[2] / "tests" / "data" / "pr2_recording_noise.yaml"
_PROFILE_NAMES = ("grasp", "sensor_white", "lowpass_10hz", "lowpass_100hz", "lowpass_500hz", "ar1_0.9",
                  "quantised", "drift", "pr2_recording")
_noise_file_cache: dict = {}


def _field_defaults() -> dict:
    out = {}
    for f in dataclasses.fields(PhysicsParams):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:   # type: ignore[misc]
            out[f.name] = f.default_factory()                 # type: ignore[misc]
    return out


def load_noise_file(path: Optional[Path | str] = None) -> dict:
    """The fitted noise of the PR2 recording (scripts/fit_pr2_noise.py):
    the YAML mapping, ``covariance`` a 6x6 list (grasp point, ee axes)."""
    path = Path(path) if path is not None else NOISE_FILE
    key = str(path)
    if key not in _noise_file_cache:
        try:
            import yaml
        except ImportError as e:  # pragma: no cover - PyYAML is in requirements-ros.txt
            raise ValueError("physics.noise_profile: PyYAML is needed to read " + key) from e
        try:
            data = yaml.safe_load(path.read_text())
        except OSError as e:
            raise ValueError(f"physics.noise_profile: cannot read {path}: {e}") from e
        cov = np.asarray(data.get("covariance"), dtype=float) if isinstance(data, dict) else None
        if cov is None or cov.shape != (6, 6):
            raise ValueError(f"physics.noise_profile: {path} has no 6x6 covariance")
        _noise_file_cache[key] = data
    return copy.deepcopy(_noise_file_cache[key])


def noise_profiles(name: Optional[str] = None):
    """The standard F/T noise profiles, each a dict of PhysicsParams
    overrides (``PhysicsParams(**noise_profiles()["drift"])``, or
    ``noise_profile: drift``); with ``name``, that one dict.

    grasp          today's default: white 0.13 N / 0.007 N m per axis,
                   independent at the grasp point
    sensor_white   the same sigmas, white and independent at the sensor
                   origin (a datasheet's statement)
    lowpass_10hz, lowpass_100hz, lowpass_500hz
                   sensor_white through a first-order firmware low-pass at
                   that cut-off (per-sample variance kept)
    ar1_0.9        sensor_white coloured by AR(1), rho = 0.9 per sample
    quantised      sensor_white read in counts of 1/32 N and 1/1000 N m (of
                   the order of an ATI Mini40/Mini45's resolution with its
                   DAQ/Net F/T electronics; an illustrative value, not one
                   sensor's datasheet figure)
    drift          sensor_white plus a linear drift of 0.03 N per minute per
                   axis (torque: none)
    pr2_recording  the covariance fitted to the authors' PR2 recording
                   (tests/data/pr2_recording_noise.yaml; grasp point, ee
                   axes), mapped to the sensor
    """
    white = dict(noise_force=0.13, noise_torque=0.007)
    sensor = dict(white, noise_reference="sensor")
    table = {
        "grasp": dict(white, noise_reference="grasp"),
        "sensor_white": sensor,
        "lowpass_10hz": dict(sensor, noise_lowpass_hz=10.0),
        "lowpass_100hz": dict(sensor, noise_lowpass_hz=100.0),
        "lowpass_500hz": dict(sensor, noise_lowpass_hz=500.0),
        "ar1_0.9": dict(sensor, noise_ar1=0.9),
        "quantised": dict(sensor, noise_quantum_force=1.0 / 32.0, noise_quantum_torque=1.0 / 1000.0),
        "drift": dict(sensor, noise_drift_force=0.03),
    }
    assert tuple(table) + ("pr2_recording",) == _PROFILE_NAMES
    if name is None or name == "pr2_recording":
        table["pr2_recording"] = dict(noise_reference="covariance",
                                      noise_covariance=load_noise_file()["covariance"],
                                      noise_covariance_frame="grasp")
    if name is not None:
        if name not in table:
            raise ValueError(f"physics.noise_profile: unknown profile {name!r} (have: {', '.join(_PROFILE_NAMES)})")
        return copy.deepcopy(table[name])
    return copy.deepcopy(table)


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
