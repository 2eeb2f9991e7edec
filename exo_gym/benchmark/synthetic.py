"""A tiny analytic stand-in for ``ExoFault-v0`` and a PD policy, for testing the harness.

``ExoSynthetic-v0`` is seven decoupled damped unit-inertia joints tracking sinusoids, with
the same observation layout, the same ``info`` keys (a crude ZMP, cuff forces, faults)
and a ``fault_engine.fault_onsets`` schedule, at a fraction of MuJoCo's cost. Use it to
test runners, stores, executors and metrics without the full model: it makes no claim
about exoskeleton physics. Policies are built by :func:`make_policy` (PolicySpec name
``"exo_gym.benchmark.synthetic:make_policy"``).
"""

from __future__ import annotations

import hashlib
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from exo_gym.joints import JOINT_INDEX, JOINT_NAMES, N_JOINTS

ENV_ID = "ExoSynthetic-v0"
POLICY = "exo_gym.benchmark.synthetic:make_policy"

# name -> list of (joint, onset_s, channel, type, added torque N m)
SCENARIOS: dict[str, list[tuple[str, float, str, str, float]]] = {
    "clean": [],
    "bias_knee_r": [("knee_r", 1.0, "actuator", "bias", 20.0)],
    "bias_hip_l": [("hip_l", 0.5, "actuator", "bias", -15.0)],
}


def scenario_hash(name: str) -> str:
    """Content hash of a synthetic scenario (its fault list)."""
    if name not in SCENARIOS:
        raise ValueError(f"scenario must be one of {sorted(SCENARIOS)}, got {name!r}")
    return hashlib.sha256(repr(SCENARIOS[name]).encode()).hexdigest()[:16]


class _Faults:
    def __init__(self, faults: list[tuple[str, float, str, str, float]]) -> None:
        self.faults = faults
        self.fault_onsets = [(j, t, c, k) for j, t, c, k, _ in faults]


class SyntheticExoEnv(gym.Env):
    """Seven decoupled joints ``ddq = tau - damping dq`` tracking ``A sin(2 pi t / stride)``.

    Parameters
    ----------
    scenario : str
        One of :data:`SCENARIOS`.
    duration : float
        Episode length (s), > 0.
    control_hz : float
        Control rate (Hz), > 0.
    encoder_std : float
        Encoder noise standard deviation (rad), >= 0; drawn from ``self.np_random``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}  # type: ignore[misc]
    _TORQUE_LIMIT = 60.0

    def __init__(
        self,
        scenario: str = "clean",
        duration: float = 2.0,
        control_hz: float = 200.0,
        encoder_std: float = 0.0,
    ) -> None:
        scenario_hash(scenario)
        if duration <= 0:
            raise ValueError(f"duration must be > 0 s, got {duration}")
        if control_hz <= 0:
            raise ValueError(f"control_hz must be > 0, got {control_hz}")
        if encoder_std < 0:
            raise ValueError(f"encoder_std must be >= 0, got {encoder_std}")
        self.scenario = scenario
        self.duration = float(duration)
        self.dt = 1.0 / float(control_hz)
        self.encoder_std = float(encoder_std)
        self.fault_engine = _Faults(SCENARIOS[scenario])
        names = ("q", "dq", "q_ref", "dq_ref", "ddq_ref")
        self.observation_structure = {n: slice(7 * i, 7 * i + 7) for i, n in enumerate(names)}
        self.observation_structure["phase"] = slice(35, 37)
        self.observation_structure["stance"] = slice(37, 38)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (38,), np.float64)
        lim = np.full(N_JOINTS, self._TORQUE_LIMIT)
        self.action_space = gym.spaces.Box(-lim, lim, dtype=np.float64)
        self._amp = np.linspace(0.2, 0.5, N_JOINTS)
        self._w = 2.0 * np.pi

    def _ref(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, c = np.sin(self._w * t), np.cos(self._w * t)
        return self._amp * s, self._amp * self._w * c, -self._amp * self._w**2 * s

    def _obs(self) -> np.ndarray:
        q_ref, dq_ref, ddq_ref = self._ref(self.t)
        noise = self.np_random.normal(0.0, self.encoder_std, N_JOINTS) if self.encoder_std else 0.0
        phase = [np.sin(self._w * self.t), np.cos(self._w * self.t)]
        stance = [1.0 if np.sin(self._w * self.t) >= 0 else 0.0]
        return np.concatenate([self.q + noise, self.dq, q_ref, dq_ref, ddq_ref, phase, stance])

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        super().reset(seed=seed)
        self.t = 0.0
        self.q = self.np_random.normal(0.0, 0.01, N_JOINTS)
        self.dq = np.zeros(N_JOINTS)
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple:
        u = np.asarray(action, dtype=np.float64)
        tau = np.clip(u, -self._TORQUE_LIMIT, self._TORQUE_LIMIT)
        added = np.zeros(N_JOINTS)
        active = np.zeros(N_JOINTS, dtype=bool)
        types = [""] * N_JOINTS
        for joint, onset, _, kind, value in self.fault_engine.faults:
            if self.t + self.dt >= onset:
                j = JOINT_INDEX[joint]
                added[j] += value
                active[j], types[j] = True, kind
        tau = tau + added
        self.dq = self.dq + self.dt * (tau - 2.0 * self.dq)
        self.q = self.q + self.dt * self.dq
        self.t += self.dt
        q_ref = self._ref(self.t)[0]
        zmp = 0.08 + 0.002 * float(np.sum(tau[1:4] - tau[4:7]))
        support = np.array([0.0, 0.2])
        margin = min(zmp - support[0], support[1] - zmp)
        fell = bool(np.max(np.abs(self.q - q_ref)) > 1.0)
        info = {
            "q_true": self.q.copy(), "dq_true": self.dq.copy(), "q_ref": q_ref,
            "torque_command": u.copy(), "torque_delivered": tau, "zmp": zmp, "zmp_cop": zmp,
            "support": support, "zmp_margin": margin, "com": np.array([zmp, 0.9]),
            "cuff_force_n": 100.0 * np.abs(self.q - q_ref)[[1, 2, 4, 5]],
            "stance": "right" if np.sin(self._w * self.t) >= 0 else "left",
            "fell": fell, "diverged": False, "saturated": np.abs(u) > self._TORQUE_LIMIT,
            "time": self.t,
            "fault": {"active": active, "type": types, "torque_added": added,
                      "sensor_error": np.zeros(N_JOINTS)},
            "reward_tracking": -float(np.sum((self.q - q_ref) ** 2)),
        }
        truncated = self.t >= self.duration - 1e-9
        return self._obs(), info["reward_tracking"], fell, truncated, info


class SyntheticPD:
    """PD plus feedforward tracking; with ``observer=True`` a disturbance observer and FDI.

    The observer low-passes the residual ``ddq_hat - u + damping dq`` (``ddq_hat`` from
    differenced velocities) with time constant ``tau_obs`` and flags joints whose
    estimate exceeds ``threshold`` N m.
    """

    uses_ground_truth = False

    def __init__(self, env: Any, kp: float = 400.0, kd: float = 40.0, observer: bool = False,
                 threshold: float = 5.0, tau_obs: float = 0.02) -> None:
        self.env = env.unwrapped
        self.name = "synthetic_pd_obs" if observer else "synthetic_pd"
        self.kp, self.kd, self.observer = kp, kd, observer
        self.threshold, self.tau_obs = threshold, tau_obs
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self._hat = np.zeros(N_JOINTS)
        self._prev: tuple[np.ndarray, np.ndarray] | None = None
        self._detected = np.zeros(N_JOINTS, dtype=bool)
        self._t_detect: float | None = None
        self._steps = 0

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        s = self.env.observation_structure
        q, dq, q_ref = obs[s["q"]], obs[s["dq"]], obs[s["q_ref"]]
        dq_ref, ddq_ref = obs[s["dq_ref"]], obs[s["ddq_ref"]]
        dt = self.env.dt
        if self.observer and self._prev is not None:
            prev_dq, prev_u = self._prev
            residual = (dq - prev_dq) / dt - prev_u + 2.0 * prev_dq
            self._hat += dt / self.tau_obs * (residual - self._hat)
            newly = (np.abs(self._hat) > self.threshold) & ~self._detected
            if newly.any() and self._t_detect is None:
                self._t_detect = self._steps * dt
            self._detected |= newly
        u = ddq_ref + 2.0 * dq - self.kp * (q - q_ref) - self.kd * (dq - dq_ref) - self._hat
        self._prev = (dq.copy(), u.copy())
        self._steps += 1
        return u, state

    def observe_info(self, info: dict) -> None:
        """No ground truth is used."""

    def diagnostics(self) -> dict[str, Any]:
        if not self.observer:
            return {}
        iso = JOINT_NAMES[int(np.argmax(np.abs(self._hat)))] if self._detected.any() else None
        return {"fault_torque_hat": self._hat.copy(), "fault_detected": self._detected.copy(),
                "detection_time": self._t_detect, "isolated_joint": iso}


def make_policy(env: Any, **params: Any) -> SyntheticPD:
    """Build a :class:`SyntheticPD` for ``env`` (keyword arguments as its constructor)."""
    return SyntheticPD(env, **params)


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="exo_gym.benchmark.synthetic:SyntheticExoEnv")
