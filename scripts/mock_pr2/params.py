"""Parameters of the mock PR2's physics (``PhysicsParams``, validated) and
the standard F/T noise profiles (``noise_profiles``), with the noise fitted
to the PR2 recording (``load_noise_file``).  The physics they parameterise
is ``physics.py``."""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

__all__ = ["PhysicsParams", "noise_profiles", "load_noise_file", "NOISE_FILE"]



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
