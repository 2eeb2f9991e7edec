"""FaultEngine: a scenario's faults, noise and disturbance, stepped with the control loop.

Per control step the environment calls, in order::

    tau = engine.actuator(t, tau_cmd, q, dq)   # actuator faults -> torque noise -> saturation
    d   = engine.disturbance(t)                # additive disturbance torque on the plant
    y   = engine.sensor(t, q_true)             # encoder noise -> sensor faults
    engine.info()                              # ground truth, never part of the observation

Randomness: :meth:`FaultEngine.reset` draws 128 bits of entropy from the episode's
generator (always the same amount) and derives one independent stream per channel
and per fault from it (``SeedSequence(entropy, spawn_key=(key,))``): torque noise
key 0, encoder noise key 1, disturbance key 2, fault ``k`` of the card key ``16 + k``.
Adding a fault therefore never changes the torque-noise or encoder-noise streams.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from exo_gym.faults import actuator as act
from exo_gym.faults import sensor as sen
from exo_gym.faults.process import Disturbance, VariateBlock, torque_noise
from exo_gym.faults.scenario import Scenario
from exo_gym.joints import JOINT_NAMES, N_JOINTS, joint_index

_KEY_TORQUE, _KEY_ENCODER, _KEY_DISTURBANCE, _KEY_FAULT0 = 0, 1, 2, 16

NO_FAULT_TYPES: tuple[str, ...] = ("",) * N_JOINTS
"""``info["fault"]["type"]`` of a step with no fault present (immutable, shared)."""


def _child(entropy: list[int], key: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy, spawn_key=(key,))))


class FaultEngine:
    """Applies one scenario's actuator, process and sensor effects.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    dt : float
        Control period (s), > 0. Informational for the faults themselves (they read
        the time passed to each call); kept for consumers such as metrics.
    torque_limits : ndarray, shape (7,)
        Actuator saturation (N m), > 0; delivered torque is clipped to
        ``[-limit, limit]`` (reduced by an active ``torque_limit`` fault).
    """

    def __init__(self, scenario: Scenario, dt: float, torque_limits: np.ndarray) -> None:
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite control period > 0 s, got {dt}")
        lim = np.asarray(torque_limits, dtype=float)
        if lim.shape != (N_JOINTS,) or not np.all(np.isfinite(lim)) or np.any(lim <= 0.0):
            raise ValueError(f"torque_limits must be 7 finite values > 0 N m, got {torque_limits}")
        self.scenario = scenario
        self.dt = float(dt)
        self.torque_limits = lim.copy()
        self._hi = lim.copy()
        self._lo = -lim
        self._act = [act.make_stage(f) for f in scenario.faults if f.channel == "actuator"]
        self._act_keys = [k for k, f in enumerate(scenario.faults) if f.channel == "actuator"]
        self._sen_keys = [k for k, f in enumerate(scenario.faults) if f.channel == "sensor"]
        rng0 = np.random.default_rng(0)
        self._sen = [sen.make_stage(scenario.faults[k], rng0) for k in self._sen_keys]
        self._limiters = [s for s in self._act if isinstance(s, act.TorqueLimit)]
        self._a_noise = scenario.noise.torque
        self._enc_std = scenario.noise.encoder_std
        self._dist = Disturbance(scenario.disturbance)
        self._fast_act = not self._act and self._a_noise == 0.0
        self._fast_sen = not self._sen and self._enc_std == 0.0
        self._none = np.zeros(N_JOINTS, dtype=bool)
        self._rng_torque: VariateBlock | None = None
        self._rng_encoder: VariateBlock | None = None
        self._clear()

    # ------------------------------------------------------------------ lifecycle
    def _clear(self) -> None:
        self._u = np.zeros(N_JOINTS)
        self._cmd = np.zeros(N_JOINTS)
        self._delivered = np.zeros(N_JOINTS)
        self._noise = np.zeros(N_JOINTS)
        self._limit = self.torque_limits.copy()
        self._q_true = np.zeros(N_JOINTS)
        self._q_meas = np.zeros(N_JOINTS)
        self._d = np.zeros(N_JOINTS)

    def reset(self, rng: np.random.Generator) -> None:
        """Clear all state and derive the episode's random streams from ``rng``.

        Parameters
        ----------
        rng : numpy.random.Generator
            The episode generator; exactly four 32-bit words are drawn from it.
        """
        entropy = [int(x) for x in rng.integers(0, 2**32, size=4, dtype=np.uint64)]
        self._rng_torque = VariateBlock(_child(entropy, _KEY_TORQUE), N_JOINTS, "uniform")
        self._rng_encoder = VariateBlock(_child(entropy, _KEY_ENCODER), N_JOINTS, "normal")
        self._dist.reset(_child(entropy, _KEY_DISTURBANCE))
        for a_stage in self._act:
            a_stage.reset()
        for s_stage, k in zip(self._sen, self._sen_keys, strict=True):
            s_stage.reset(_child(entropy, _KEY_FAULT0 + k))
        self._clear()

    def _require_reset(self) -> None:
        if self._rng_torque is None:
            raise RuntimeError("FaultEngine.reset(rng) must be called before stepping")

    # ------------------------------------------------------------------ channels
    def actuator(self, t: float, tau_cmd: np.ndarray, q: np.ndarray,
                 dq: np.ndarray) -> np.ndarray:
        """Delivered torque for one control step.

        Parameters
        ----------
        t : float
            Time (s) of this control step.
        tau_cmd : ndarray, shape (7,)
            Commanded torque (N m), already clipped to the action box.
        q, dq : ndarray, shape (7,)
            True joint positions (rad) and velocities (rad/s), for state-dependent faults.

        Returns
        -------
        ndarray, shape (7,)
            Delivered torque (N m): actuator faults in card order, plus torque noise,
            clipped to the (possibly reduced) torque limits. A new array.
        """
        cmd = self._cmd
        cmd[:] = tau_cmd
        if self._fast_act:
            out = np.maximum(cmd, self._lo)
            np.minimum(out, self._hi, out=out)
            self._delivered[:] = out
            return out
        self._require_reset()
        u = self._u
        u[:] = cmd
        for stage in self._act:
            stage.apply(t, u, cmd, q, dq)
        if self._a_noise > 0.0:
            assert self._rng_torque is not None
            self._noise = torque_noise(self._a_noise, cmd, self._rng_torque.next())
            u += self._noise
        hi, lo = self._hi, self._lo
        if self._limiters:
            hi = self.torque_limits.copy()
            for stage in self._limiters:
                i = stage.idx
                hi[i] = np.minimum(hi[i], self.torque_limits[i] * stage.limit_factor(t))
            self._limit = hi
            lo = -hi
        out = np.maximum(u, lo)
        np.minimum(out, hi, out=out)
        self._delivered[:] = out
        return out

    def disturbance(self, t: float) -> np.ndarray:
        """Additive disturbance torque (N m, shape (7,)) at time ``t`` (s); zeros if none."""
        self._d = self._dist(t)
        return self._d.copy()

    def sensor(self, t: float, q_true: np.ndarray) -> np.ndarray:
        """Measured joint positions for one control step.

        Parameters
        ----------
        t : float
            Time (s) of this control step; calls must come in time order.
        q_true : ndarray, shape (7,)
            True joint positions (rad).

        Returns
        -------
        ndarray, shape (7,)
            Measurement (rad): ``q_true`` plus encoder noise ``N(0, encoder_std^2)``,
            then the sensor faults in card order. A new array.
        """
        self._q_true[:] = q_true
        if self._fast_sen:
            self._q_meas[:] = q_true
            return self._q_meas.copy()
        self._require_reset()
        y = self._q_true.copy()
        if self._enc_std > 0.0:
            assert self._rng_encoder is not None
            y += self._enc_std * self._rng_encoder.next()
        for stage in self._sen:
            stage.apply(t, y)
        self._q_meas[:] = y
        return y

    # ------------------------------------------------------------------ ground truth
    def info(self) -> dict[str, Any]:
        """Ground truth of the last step (copies; never part of the observation).

        Returns
        -------
        dict
            ``active`` (7,) bool: some fault present on the joint (actuator or sensor);
            ``type``: tuple of 7 str, the present faults' types joined by ``+``
            (sensor faults prefixed ``sensor_``), ``""`` when none; ``torque_added`` (7,) N m:
            delivered - commanded of the last :meth:`actuator` call (faults, noise and
            saturation together); ``sensor_error`` (7,) rad: measured - true of the
            last :meth:`sensor` call; ``torque_noise`` (7,) N m: the noise part;
            ``torque_limit`` (7,) N m: the saturation in force; ``disturbance`` (7,)
            N m; ``active_actuator`` and ``active_sensor`` (7,) bool.
        """
        if not (self._act or self._sen):  # a scenario without faults: nothing is ever active
            no = self._none
            return {
                "active": no.copy(),
                "type": NO_FAULT_TYPES,
                "torque_added": self._delivered - self._cmd,
                "sensor_error": self._q_meas - self._q_true,
                "torque_noise": self._noise.copy(),
                "torque_limit": self._limit.copy(),
                "disturbance": self._d.copy(),
                "active_actuator": no.copy(),
                "active_sensor": no.copy(),
            }
        a_act = np.zeros(N_JOINTS, dtype=bool)
        a_sen = np.zeros(N_JOINTS, dtype=bool)
        types: list[list[str]] = [[] for _ in range(N_JOINTS)]
        for stages, flags in ((self._act, a_act), (self._sen, a_sen)):
            for s in stages:
                if s.last_active:
                    flags[s.idx] = True
                    for i in s.idx:
                        if s.label not in types[i]:
                            types[i].append(s.label)
        names = tuple("+".join(x) for x in types)
        return {
            "active": a_act | a_sen,
            "type": names,
            "torque_added": self._delivered - self._cmd,
            "sensor_error": self._q_meas - self._q_true,
            "torque_noise": self._noise.copy(),
            "torque_limit": self._limit.copy(),
            "disturbance": self._d.copy(),
            "active_actuator": a_act,
            "active_sensor": a_sen,
        }

    @property
    def is_passive(self) -> bool:
        """True if the scenario has no fault, noise or disturbance: the engine then only
        clips the torque to the limits and passes the measurement through."""
        return self._fast_act and self._fast_sen and self._dist.spec is None

    @property
    def fault_onsets(self) -> list[tuple[str, float, str, str]]:
        """Every (joint name, onset s, channel, type), sorted by onset then joint order."""
        rows = [(j, f.onset, f.channel, f.type) for f in self.scenario.faults for j in f.joints]
        return sorted(rows, key=lambda r: (r[1], joint_index(r[0])))

    @property
    def faulty_joints(self) -> list[str]:
        """Names of the joints that carry any fault, canonical order."""
        named = {j for f in self.scenario.faults for j in f.joints}
        return [j for j in JOINT_NAMES if j in named]
