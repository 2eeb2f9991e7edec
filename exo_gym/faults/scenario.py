"""Scenario: the typed, validated form of a scenario card (YAML).

A card names the faults, noise, plant uncertainty, human variability and disturbance
of one benchmark condition::

    name: knee_loe50
    description: abrupt 50 % loss of effectiveness of the right knee at 3 s
    duration: 10.0
    faults:
      - {channel: actuator, type: loss_of_effectiveness, joint: knee_r,
         onset: 3.0, profile: abrupt, end: null, params: {rho: 0.5}}
    noise: {torque: 0.0, encoder_std: 0.0}
    uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}

:meth:`Scenario.from_dict` rejects unknown keys, wrong types and out-of-range values
with a :class:`ScenarioError` naming the full field path (``faults[0].params.rho``).
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from typing import Any, Final

from exo_gym.faults import _validate as v
from exo_gym.faults.params import CHANNELS, PARAMS, fault_types
from exo_gym.faults.ranges import CARD_RANGES
from exo_gym.faults.schedule import PROFILES, Schedule

ScenarioError = v.ScenarioError
DEFAULT_DURATION_S: Final[float] = 10.0
_NAME_RE: Final = re.compile(r"^[a-z0-9][a-z0-9_\-]*$")
_FAULT_KEYS: Final = ("channel", "type", "joint", "joints", "onset", "profile", "kappa", "end",
                      "params")


@dataclass(frozen=True)
class FaultSpec:
    """One fault: channel, type, target joints, schedule and typed parameters.

    Attributes
    ----------
    channel : {"actuator", "sensor"}
        Where it acts: the delivered torque or the encoder measurement.
    type : str
        Fault type, see :data:`exo_gym.faults.params.PARAMS`.
    joints : tuple of str
        Target joints (names from :data:`exo_gym.joints.JOINT_NAMES`).
    schedule : Schedule
        Onset, profile and end.
    params : dataclass
        Instance of ``PARAMS[(channel, type)]``.
    """

    channel: str
    type: str
    joints: tuple[str, ...]
    schedule: Schedule
    params: Any

    @property
    def onset(self) -> float:
        """Onset time T_f (s)."""
        return self.schedule.onset

    def to_dict(self) -> dict[str, Any]:
        """Plain-data card form (``joint`` for one target, ``joints`` for several)."""
        out: dict[str, Any] = {"channel": self.channel, "type": self.type}
        if len(self.joints) == 1:
            out["joint"] = self.joints[0]
        else:
            out["joints"] = list(self.joints)
        s = self.schedule
        out.update(onset=s.onset, profile=s.profile, kappa=s.kappa, end=s.end,
                   params=v.params_to_dict(self.params))
        return out


@dataclass(frozen=True)
class NoiseSpec:
    """Process and measurement noise.

    Attributes
    ----------
    torque : float
        Torque-noise amplitude as a fraction of the command, in [0, 1]:
        ``n_i = torque * |tau_cmd_i| * u_i``, ``u_i ~ U(-1, 1)`` i.i.d.
    encoder_std : float
        Standard deviation (rad) of white Gaussian encoder noise, in [0, 0.1].
    """

    torque: float = 0.0
    encoder_std: float = 0.0


@dataclass(frozen=True)
class UncertaintySpec:
    """Plant parameter uncertainty: each multiplier is drawn from ``U(1 - f, 1 + f)``.

    Attributes
    ----------
    mass, inertia, com, friction : float
        Fractions f in [0, 0.5] for segment masses, inertias, CoM distances and
        joint friction.
    """

    mass: float = 0.0
    inertia: float = 0.0
    com: float = 0.0
    friction: float = 0.0


@dataclass(frozen=True)
class HumanSpec:
    """Variability of the wearer and optional cuff overrides.

    Attributes
    ----------
    stride_time_cv, amplitude_cv : float
        Coefficients of variation (fractions, in [0, 0.1] and [0, 0.2]) of stride time
        and joint trajectory amplitude.
    cuff_stiffness : float or None
        Cuff stiffness override (N/m, in (0, 2e5]), None for the environment's default.
    cuff_damping : float or None
        Cuff damping override (N s/m, in [0, 150]), None for the environment's default.
        Ranges: :data:`exo_gym.faults.ranges.CARD_RANGES` (the cuff's from the
        stability bound stated there).
    """

    stride_time_cv: float = 0.0
    amplitude_cv: float = 0.0
    cuff_stiffness: float | None = None
    cuff_damping: float | None = None


@dataclass(frozen=True)
class DisturbanceSpec:
    """Additive disturbance torque on some joints, present on ``[onset, end)``.

    Attributes
    ----------
    type : {"sinusoidal", "band_limited"}
        ``amplitude sin(2 pi frequency_hz (t - onset) + phase)``, or a sum of
        ``components`` sinusoids with frequencies ~ U(band_hz) and phases ~ U(0, 2 pi)
        drawn at reset, scaled so that its RMS equals ``amplitude``.
    joints : tuple of str
        Target joints.
    amplitude : float
        Peak (sinusoidal) or RMS (band-limited) torque (N m).
    frequency_hz, phase : float
        Sinusoid frequency (Hz) and phase (rad); sinusoidal only.
    band_hz : tuple of float or None
        (low, high) frequency band (Hz); band-limited only.
    components : int
        Number of sinusoids of the band-limited signal.
    onset : float
        Start time (s).
    end : float or None
        End time (s) or None.
    """

    type: str
    joints: tuple[str, ...]
    amplitude: float
    frequency_hz: float = 0.0
    phase: float = 0.0
    band_hz: tuple[float, float] | None = None
    components: int = 16
    onset: float = 0.0
    end: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain-data card form."""
        out: dict[str, Any] = {"type": self.type, "joints": list(self.joints),
                               "amplitude": self.amplitude, "onset": self.onset, "end": self.end}
        if self.type == "sinusoidal":
            out.update(frequency_hz=self.frequency_hz, phase=self.phase)
        else:
            assert self.band_hz is not None
            out.update(band_hz=list(self.band_hz), components=self.components)
        return out


@dataclass(frozen=True)
class Scenario:
    """One benchmark condition, loaded from a card and validated.

    Attributes
    ----------
    name, description : str
        Identifier (lower case, digits, ``_`` or ``-``) and one-line description.
    duration : float
        Episode length (s), in (0, 3600].
    faults : tuple of FaultSpec
        Faults, applied per channel in this order.
    noise, uncertainty, human : NoiseSpec, UncertaintySpec, HumanSpec
    disturbance : DisturbanceSpec or None
    """

    name: str
    description: str = ""
    duration: float = DEFAULT_DURATION_S
    faults: tuple[FaultSpec, ...] = ()
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    uncertainty: UncertaintySpec = field(default_factory=UncertaintySpec)
    human: HumanSpec = field(default_factory=HumanSpec)
    disturbance: DisturbanceSpec | None = None

    @classmethod
    def from_dict(cls, data: Any) -> Scenario:
        """Validate a card (plain data) and build the scenario.

        Raises
        ------
        ScenarioError
            On an unknown key, a wrong type or a value out of range; the message
            starts with the field's path.
        """
        d = v.check_keys(data, "", ("name", "description", "duration", "faults", "noise",
                                    "uncertainty", "human", "disturbance"), ("name",))
        name = v.read_str(d["name"], "name")
        if not _NAME_RE.match(name):
            raise v.fail("name", f"must match {_NAME_RE.pattern} (lower case, digits, _ or -), "
                         f"got {name!r}")
        desc = v.read_str(d.get("description", ""), "description")
        duration = _read(d.get("duration", DEFAULT_DURATION_S), "duration")
        raw_faults = d.get("faults", [])
        if raw_faults is None:
            raw_faults = []
        if not isinstance(raw_faults, list | tuple):
            raise v.fail("faults", f"must be a list of faults, got {type(raw_faults).__name__}")
        faults = tuple(_read_fault(f, v.join("faults", k), duration)
                       for k, f in enumerate(raw_faults))
        n = v.check_keys(d.get("noise"), "noise", ("torque", "encoder_std"))
        noise = NoiseSpec(_read(n.get("torque", 0.0), "noise.torque"),
                          _read(n.get("encoder_std", 0.0), "noise.encoder_std"))
        u = v.check_keys(d.get("uncertainty"), "uncertainty", ("mass", "inertia", "com",
                                                               "friction"))
        unc = UncertaintySpec(**{k: _read(u.get(k, 0.0), f"uncertainty.{k}")
                                 for k in ("mass", "inertia", "com", "friction")})
        h = v.check_keys(d.get("human"), "human", ("stride_time_cv", "amplitude_cv",
                                                   "cuff_stiffness", "cuff_damping"))
        human = HumanSpec(
            _read(h.get("stride_time_cv", 0.0), "human.stride_time_cv"),
            _read(h.get("amplitude_cv", 0.0), "human.amplitude_cv"),
            _read_optional(h.get("cuff_stiffness"), "human.cuff_stiffness"),
            _read_optional(h.get("cuff_damping"), "human.cuff_damping"))
        dist = d.get("disturbance")
        disturbance = None if dist is None else _read_disturbance(dist, "disturbance")
        return cls(name, desc, duration, faults, noise, unc, human, disturbance)

    def to_dict(self) -> dict[str, Any]:
        """Canonical plain-data card: ``Scenario.from_dict(s.to_dict()) == s``."""
        return {
            "name": self.name,
            "description": self.description,
            "duration": self.duration,
            "faults": [f.to_dict() for f in self.faults],
            "noise": {"torque": self.noise.torque, "encoder_std": self.noise.encoder_std},
            "uncertainty": {k: getattr(self.uncertainty, k)
                            for k in ("mass", "inertia", "com", "friction")},
            "human": {k: getattr(self.human, k) for k in ("stride_time_cv", "amplitude_cv",
                                                          "cuff_stiffness", "cuff_damping")},
            "disturbance": None if self.disturbance is None else self.disturbance.to_dict(),
        }

    def hash(self) -> str:
        """Stable content hash: first 12 hex digits of sha256 of the canonical JSON."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:12]


def _read(value: Any, path: str, key: str | None = None) -> float:
    """A number of the card at ``path``, in its range ``CARD_RANGES[key or path]``."""
    return float(v.read_number(value, path, CARD_RANGES[key or path]))


def _read_optional(value: Any, path: str, key: str | None = None) -> float | None:
    """:func:`_read`, with ``None`` (YAML ``null``) passed through."""
    return None if value is None else _read(value, path, key)


def _read_fault(data: Any, path: str, duration: float) -> FaultSpec:
    d = v.check_keys(data, path, _FAULT_KEYS, ("channel", "type", "onset"))
    channel = v.read_str(d["channel"], v.join(path, "channel"), CHANNELS)
    ftype = v.read_str(d["type"], v.join(path, "type"), fault_types(channel))
    joints = v.read_joints(d, path)
    schedule = _read_schedule(d, path, duration)
    params = v.build_params(PARAMS[(channel, ftype)], d.get("params"), v.join(path, "params"))
    return FaultSpec(channel, ftype, joints, schedule, params)


def _read_schedule(d: Any, path: str, duration: float) -> Schedule:
    onset = v.read_float(d["onset"], v.join(path, "onset"), 0.0, duration, "s")
    profile = v.read_str(d.get("profile", "abrupt"), v.join(path, "profile"), PROFILES)
    kappa_raw = d.get("kappa")
    if profile == "incipient":
        if kappa_raw is None:
            raise v.fail(v.join(path, "kappa"), "required for profile 'incipient': "
                         "a number in (0, 1000] (1/s)")
        kappa: float | None = _read(kappa_raw, v.join(path, "kappa"), "faults[].kappa")
    else:
        if kappa_raw is not None:
            raise v.fail(v.join(path, "kappa"), "applies only to profile 'incipient'; "
                         "omit it or use null for 'abrupt'")
        kappa = None
    end = v.read_optional_float(d.get("end"), v.join(path, "end"), onset, None, "s",
                                lo_open=True)
    return Schedule(onset, profile, kappa, end)  # type: ignore[arg-type]


def _read_disturbance(data: Any, path: str) -> DisturbanceSpec:
    d = v.check_keys(data, path, ("type", "joint", "joints", "amplitude", "frequency_hz",
                                  "phase", "band_hz", "components", "onset", "end"),
                     ("type", "amplitude"))
    dtype = v.read_str(d["type"], v.join(path, "type"), ("sinusoidal", "band_limited"))
    joints = v.read_joints(d, path)
    amp = _read(d["amplitude"], v.join(path, "amplitude"), "disturbance.amplitude")
    onset = v.read_float(d.get("onset", 0.0), v.join(path, "onset"), 0.0, None, "s")
    end = v.read_optional_float(d.get("end"), v.join(path, "end"), onset, None, "s",
                                lo_open=True)
    only = {"sinusoidal": ("frequency_hz", "phase"), "band_limited": ("band_hz", "components")}
    for other, keys in only.items():
        for key in keys:
            if other != dtype and key in d:
                raise v.fail(v.join(path, key), f"applies only to type '{other}'")
    if dtype == "sinusoidal":
        if "frequency_hz" not in d:
            raise v.fail(v.join(path, "frequency_hz"), "required for type 'sinusoidal'")
        f = _read(d["frequency_hz"], v.join(path, "frequency_hz"), "disturbance.frequency_hz")
        ph = _read(d.get("phase", 0.0), v.join(path, "phase"), "disturbance.phase")
        return DisturbanceSpec(dtype, joints, amp, f, ph, None, 16, onset, end)
    bp = v.join(path, "band_hz")
    band = d.get("band_hz")
    if not isinstance(band, list | tuple) or len(band) != 2:
        raise v.fail(bp, "required for type 'band_limited': a list [low, high] in Hz")
    lo = _read(band[0], v.join(bp, 0), "disturbance.band_hz[]")
    hi = _read(band[1], v.join(bp, 1), "disturbance.band_hz[]")
    if hi <= lo:
        raise v.fail(v.join(bp, 1), f"must be > the band's low end {lo:g} Hz, got {band[1]!r}")
    comps = int(v.read_number(d.get("components", 16), v.join(path, "components"),
                              CARD_RANGES["disturbance.components"]))
    return DisturbanceSpec(dtype, joints, amp, 0.0, 0.0, (lo, hi), comps, onset, end)
