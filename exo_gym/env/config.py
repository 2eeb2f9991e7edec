"""Typed, validated constructor arguments of ``ExoFault-v0``.

Every tunable of the environment is a field here with its default, unit and allowed
range; :func:`make_config` rejects unknown keyword arguments and out-of-range values
with an error that names the argument and what is allowed.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from exo_gym.faults._validate import NumberSchema
from exo_gym.faults.ranges import ENV_RANGES
from exo_gym.gait.waist import WaistProfile
from exo_gym.joints import JOINT_NAMES
from exo_gym.model.anthropometry import Subject

GROUNDS = ("pinned", "contact")
BALANCE = ("none", "simbicon")
DOUBLE_SUPPORT = ("shared", "pinned")
HEEL_STRIKE = ("event", "clock", "contact")
RENDER_MODES = (None, "rgb_array")


@dataclass(frozen=True)
class EnvConfig:
    """Constructor arguments of :class:`exo_gym.env.exo_env.ExoFaultEnv`.

    Attributes
    ----------
    scenario : str or path or Scenario
        Scenario card name (``envs/scenarios``), path to a YAML card, or object.
    ground : str
        ``"pinned"``: the stance foot is the fixed root of the chain (``ExoFault-v0``);
        ``"contact"``: floating base, box feet in frictional contact with a floor
        (``ExoFaultContact-v0``).
    subject : Subject
        Wearer's mass (kg) and height (m); a mapping ``{mass_kg, height_m}`` is accepted.
    stride_time : float
        Gait cycle duration (s), in [1.0, 1.6]: faster strides of the pinned-foot
        reference need more hip torque than the actuators have.
    duration : float or None
        Episode length (s), in (0, 600]; None takes the scenario's.
    control_hz : float
        Control (``env.step``) rate (Hz), in [50, 5000].
    physics_hz : float
        Physics rate (Hz), a whole multiple of ``control_hz``, at most 20000.
    friction : bool
        Joint viscous and Coulomb friction in the plant.
    interaction : bool
        Wearer's cuff forces act on the exoskeleton.
    waist_profile : sequence of float or WaistProfile or None
        Waist reference Fourier coefficients (rad); None for the normative default.
    terminate_on_fall : bool
        End the episode when the ZMP stays outside the support for ``fall_tolerance_s``.
    fall_tolerance_s : float
        Time (s) the ZMP margin may stay negative before a fall, in [0, 1].
    render_mode : str or None
        ``None`` or ``"rgb_array"``.
    cuff_stiffness_n_m : float
        Cuff translational stiffness (N/m), in [0, 2e5] (method notes 5: 1-10 kN/m).
    cuff_damping_n_s_m : float
        Cuff damping (N s/m), in [0, 150]. With the control period ``T`` the pair must
        also satisfy the cuff stability bound ``T * 4 / kg * (B + K T / 2) <= 1``
        (:mod:`exo_gym.faults.ranges`; every pair in range does at 1 kHz).
    reset_noise_scale : float
        Uniform joint-angle perturbation (rad) of the initial state, in [0, 0.2].
    w_tracking, w_zmp, w_effort, w_interaction : float
        Reward weights (>= 0).
    torque_limits : sequence of 7 float, float or None
        Actuator limits (N m), one per joint in the order of
        :data:`exo_gym.joints.JOINT_NAMES` (left and right may differ), or one number
        for every joint, overriding the defaults of :mod:`exo_gym.joints`.
    render_width, render_height : int
        Image size (px) for ``rgb_array``.
    foot_friction : float
        Contact ground only: sole-floor Coulomb friction coefficient, in (0, 3].
    fall_height_fraction : float
        Contact ground only: a fall when the hip height drops below this fraction of the
        standing hip height, in [0.3, 0.95].
    fall_trunk_pitch_deg : float
        Contact ground only: a fall when the trunk pitches past this angle (deg) from
        upright, in [10, 90].
    balance : str
        Contact ground only: ``"none"`` (the reference as designed) or ``"simbicon"``
        (the reference adapts online, :mod:`exo_gym.gait.balance`).
    double_support : str
        Contact ground only: the model of double support. ``"shared"`` (default): the
        reference follows the closed chain of the actual feet and the nominal model
        shares the support between the feet (:mod:`exo_gym.env.support`);
        ``"pinned"``: the designed reference and the pinned model of one foot, handed
        over in the middle of double support.
    heel_strike : str
        What passes the stance. Pinned ground: ``"event"`` (default) the swing foot's
        touchdown, where it is, then double support as a closed chain with the load
        handed over as designed, until the trailing foot's load reaches zero
        (:mod:`exo_gym.env.stance_events`); ``"clock"`` the reference's heel strikes
        (0 % and 50 % of the stride), the landing foot placed flat and loaded at once
        (the plant of earlier releases, kept for comparison). Contact ground:
        ``"contact"``, its only value and its default (the feet touch down by contact).
    simbicon_cd : float
        Swing-hip placement gain (rad/m) on the CoM position error, in [0, 5].
    simbicon_cv : float
        Swing-hip placement gain (rad s/m) on the CoM velocity error, in [0, 5].
    simbicon_torso_gain : float
        Stance-hip correction (rad/rad) per trunk pitch error, in [0, 2].
    harness_stiffness_n_m : float
        Contact ground only: body-weight-support harness stiffness (N/m), in [0, 1e5];
        0 is off.
    harness_damping_n_s_m : float
        Harness damping (N s/m), in [0, 1e4].
    """

    scenario: Any = "nominal"
    ground: str = "pinned"
    subject: Subject = field(default_factory=Subject)
    stride_time: float = 1.1
    duration: float | None = None
    control_hz: float = 1000.0
    physics_hz: float = 2000.0
    friction: bool = True
    interaction: bool = True
    waist_profile: Any = None
    terminate_on_fall: bool = True
    fall_tolerance_s: float = 0.05
    render_mode: str | None = None
    cuff_stiffness_n_m: float = 5000.0
    cuff_damping_n_s_m: float = 50.0
    reset_noise_scale: float = 0.0
    w_tracking: float = 1.0
    w_zmp: float = 0.5
    w_effort: float = 0.1
    w_interaction: float = 0.1
    torque_limits: tuple[float, ...] | None = None
    render_width: int = 480
    render_height: int = 360
    foot_friction: float = 0.9
    fall_height_fraction: float = 0.75
    fall_trunk_pitch_deg: float = 45.0
    balance: str = "none"
    double_support: str = "shared"
    heel_strike: str = "event"
    simbicon_cd: float = 0.5
    simbicon_cv: float = 0.3
    simbicon_torso_gain: float = 1.0
    harness_stiffness_n_m: float = 0.0
    harness_damping_n_s_m: float = 0.0

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return 1.0 / self.control_hz

    @property
    def n_substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.physics_hz / self.control_hz)


# The numeric arguments' ranges: exo_gym.faults.ranges.ENV_RANGES, the one table the
# card loader, this module and the docs read.
_RANGES = {k: r for k, r in ENV_RANGES.items() if not k.startswith("subject.")
           and not k.endswith("[]") and not k.startswith("render_")}


def _what(value: Any) -> str:
    """``value`` for an error message: its repr (shortened) and its type."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def is_real_number(value: Any) -> bool:
    """A real number: Python or numpy int or float, not a bool.

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    bool
        True for ``int``, ``float``, ``np.float32``, ``np.int64``, ...; False for
        ``bool``, ``np.bool_``, complex, strings and containers.
    """
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def _number(name: str, value: Any, schema: NumberSchema | None = None) -> float:
    """``value`` as a float in the range of ``name`` (``ENV_RANGES``), else a ValueError."""
    r = ENV_RANGES[name] if schema is None else schema
    if not is_real_number(value):
        raise ValueError(f"{name} must be {r.describe()}, got {_what(value)}")
    v = float(value)
    lo, hi = r.lo, r.hi
    assert lo is not None and hi is not None
    ok = (lo < v if r.lo_open else lo <= v) and v <= hi and math.isfinite(v)
    if r.integer and ok:
        ok = float(v).is_integer()
    if not ok:
        raise ValueError(f"{name} must be {r.describe()}, got {value!r}")
    return v


def _subject(value: Any) -> Subject:
    if isinstance(value, Subject):
        return value
    if isinstance(value, Mapping):
        unknown = set(value) - {"mass_kg", "height_m"}
        if unknown:
            raise ValueError(f"subject: unknown keys {sorted(unknown)}; allowed: mass_kg, height_m")
        return Subject(**{k: _number(f"subject.{k}", v) for k, v in value.items()})
    if isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2:
        return Subject(_number("subject.mass_kg", value[0]),
                       _number("subject.height_m", value[1]))
    raise ValueError("subject must be a Subject, a mapping {mass_kg, height_m} or a pair "
                     f"(mass_kg, height_m), got {_what(value)}")


def _torque_limits(value: Any) -> tuple[float, ...] | None:
    """Seven limits (N m); one number is broadcast to every joint."""
    if value is None:
        return None
    r = ENV_RANGES["torque_limits[]"]
    if is_real_number(value):
        return (_number("torque_limits", value, r),) * len(JOINT_NAMES)
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if (not isinstance(value, Sequence) or isinstance(value, str)
            or len(value) != len(JOINT_NAMES)):
        raise ValueError(f"torque_limits must be one number or 7 numbers (N m, joint order "
                         f"{', '.join(JOINT_NAMES)}), each {r.describe()}, got {_what(value)}")
    return tuple(_number(f"torque_limits[{j}] ({name})", x, r)
                 for j, (name, x) in enumerate(zip(JOINT_NAMES, value, strict=True)))


def _waist_profile(value: Any) -> Any:
    """None, a WaistProfile, or a sequence of numbers that makes a valid one."""
    if value is None or isinstance(value, WaistProfile):
        return value
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if (not isinstance(value, Sequence) or isinstance(value, str)
            or not all(is_real_number(c) for c in value)):
        raise ValueError("waist_profile must be None, a WaistProfile or a sequence of "
                         f"numbers (rad, Fourier coefficients), got {_what(value)}")
    try:
        return WaistProfile(tuple(float(c) for c in value))
    except ValueError as exc:
        raise ValueError(f"waist_profile: {exc}") from None


def _choice(name: str, value: Any, choices: tuple[Any, ...]) -> Any:
    if not any(value is c or (isinstance(value, str) and value == c) for c in choices):
        raise ValueError(f"{name} must be one of {choices}, got {_what(value)}")
    return value


def _bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be a bool (True or False), got {_what(value)}")
    return bool(value)


def _pixels(name: str, value: Any) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be {ENV_RANGES[name].describe()}, got {_what(value)}")
    return int(_number(name, value))


_CHOICES: dict[str, tuple[Any, ...]] = {"ground": GROUNDS, "balance": BALANCE,
                                        "double_support": DOUBLE_SUPPORT,
                                        "heel_strike": HEEL_STRIKE,
                                        "render_mode": RENDER_MODES}
_BOOLS = ("friction", "interaction", "terminate_on_fall")


def _value(k: str, v: Any) -> Any:
    """One validated keyword argument."""
    if k in _RANGES:
        return None if k == "duration" and v is None else _number(k, v)
    if k in _CHOICES:
        return _choice(k, v, _CHOICES[k])
    if k in _BOOLS:
        return _bool(k, v)
    if k in ("render_width", "render_height"):
        return _pixels(k, v)
    if k == "subject":
        return _subject(v)
    if k == "torque_limits":
        return _torque_limits(v)
    if k == "waist_profile":
        return _waist_profile(v)
    return v  # scenario: checked by the scenario loader


def make_config(**kwargs: Any) -> EnvConfig:
    """Validate keyword arguments into an :class:`EnvConfig`.

    Numbers may be Python or numpy scalars (``np.float32``, ``np.int64``); bools
    Python or numpy bools. ``torque_limits`` takes 7 numbers or one for every joint.

    Raises
    ------
    ValueError
        For an unknown argument, a wrong type or an out-of-range value; the one-line
        message names the argument and what is allowed.
    """
    names = {f.name for f in fields(EnvConfig)}
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise ValueError(f"ExoFault-v0 got unknown keyword argument(s) {unknown}; "
                         f"allowed: {', '.join(sorted(names))}")
    values = {k: _value(k, v) for k, v in kwargs.items()}
    contact = values.get("ground", EnvConfig.ground) != "pinned"
    if contact:
        values.setdefault("heel_strike", "contact")
    cfg = EnvConfig(**values)
    ratio = cfg.physics_hz / cfg.control_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(
            f"physics_hz / control_hz must be a whole number >= 1 (the control period must be "
            f"a whole number of physics steps), got {cfg.physics_hz:g} / {cfg.control_hz:g} "
            f"= {ratio:g}")
    if (cfg.heel_strike == "contact") != contact:
        allowed = "'contact'" if contact else "'event' or 'clock'"
        raise ValueError(f"heel_strike on ground={cfg.ground!r} must be {allowed}, got "
                         f"{cfg.heel_strike!r}")
    return cfg
