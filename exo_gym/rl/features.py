"""Fault-aware observations: the AFTC's fault estimate and FDI flags appended for an agent.

A fault-aware agent sees, after the env's own observation, 14 more numbers:

* ``fault_torque_hat / torque_limits`` (7): the AFTC's estimate of the unknown joint
  torque (N m, the FDI residual: the fault estimator's torque less the friction fit,
  low-passed at ``fdi_filter_hz``), divided by the actuator limits so that every joint's
  feature is of order 1 whatever its actuator;
* ``fault_detected`` (7): the FDI flags, 0 or 1.

They come from the AFTC itself (:class:`exo_gym.controllers.AFTC`: its super-twisting
observers, friction fit, stance-switch safeguards and fault detector), not from a copy
of it: :class:`AppliedTorqueObserver` is the AFTC fed, at every env step (1 kHz), the
measured observation and the torque *another* policy (the agent) applied, instead of
the torque of its own law. Its law's torque is computed and thrown away (the observer's
stance-switch and blanking logic share its model evaluation), so the features are
exactly the ``fault_torque_hat`` and ``fault_detected`` an AFTC would report had it
applied the agent's torque.

Timing. At env step ``t`` the agent's torque ``tau_t`` is known before the env steps;
:meth:`FaultFeatures.update` advances the observer on ``(obs_t, tau_t)`` and the env
then returns ``obs_{t+1}``: the agent's next observation is ``obs_{t+1}`` with the
features of the update at ``t`` (the AFTC's diagnostics after its step ``t``). After a
reset the features are those of a fresh AFTC: zero estimate, no flag. Training
(:class:`FaultFeatureObservation` on one env, :class:`exo_gym.rl.vec_env.ExoSB3VecEnv`
over copies) and evaluation (:class:`exo_gym.rl.policy.AgentPolicyVector`) run the same
sequence, so a reloaded agent sees the same bits it was trained on.

One env that changes scenario. An observer reads its env's nominal model, which follows
that env's own state (with the pinned ground's event heel strikes, its support phase),
and the AFTC picks its threshold set (clean or noisy) from the scenario card
(``fdi_condition = "auto"``). Over copies each copy keeps its scenario and the AFTC over
copies does both per copy. One training env draws a new scenario, and steps another
env, at every reset (:class:`~exo_gym.rl.wrappers.TuneSuiteEnv`), so on one env an
observer is kept per (nominal model, condition), built on first use, and the episode
chooses at reset.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from exo_gym.controllers import AFTC, AFTCParams, VectorController
from exo_gym.controllers.detector import is_noisy_scenario
from exo_gym.controllers.params import resolve
from exo_gym.joints import JOINT_NAMES, N_JOINTS

N_FEATURES = 2 * N_JOINTS
"""Features appended to the observation: 7 scaled estimates, then 7 flags."""
FEATURE_NAMES: tuple[str, ...] = (tuple(f"fault_torque_hat_scaled.{j}" for j in JOINT_NAMES)
                                  + tuple(f"fault_detected.{j}" for j in JOINT_NAMES))
"""Names of the appended entries, in order."""


class AppliedTorqueObserver(AFTC):
    """The AFTC's observers, friction fit and FDI driven by a torque someone else applied.

    ``observe(obs, tau)`` is one AFTC step in which the torque the observers take as
    applied over the period is ``tau`` (clipped to the limits, as the AFTC clips its own),
    not the law's. Everything else (model, stance switches, blanking, warm-up) is the
    AFTC's own code; the one-copy case is this class, the copies' case
    :class:`AppliedTorqueObserverVector`.
    """

    name = "aftc_observer"

    def _setup(self) -> None:
        super()._setup()
        self._applied = np.zeros((self.num_envs, N_JOINTS))

    def observe(self, obs: np.ndarray, tau: np.ndarray) -> None:
        """Advance on the observations (n, n_obs) and the applied torques (N m, (n, 7))."""
        t = np.asarray(tau, dtype=np.float64)
        if t.size != self.num_envs * N_JOINTS or not np.all(np.isfinite(t)):
            raise ValueError(f"tau must be {self.num_envs} x 7 finite applied torques (N m), got "
                             f"shape {t.shape}")
        self._applied[...] = t.reshape(self.num_envs, N_JOINTS)
        np.clip(self._applied, -self.torque_limits, self.torque_limits, out=self._applied)
        self._act(np.asarray(obs, dtype=np.float64).reshape(self.num_envs, -1))

    def _after_clip(self, meas: Any, tau_raw: np.ndarray, tau_applied: np.ndarray) -> None:
        # The law's clipped torque is replaced by the torque that was applied.
        tau_applied[...] = self._applied
        super()._after_clip(meas, tau_raw, tau_applied)

    def features(self) -> np.ndarray:
        """(n, 14): fault_torque_hat / torque_limits, then the FDI flags as 0.0 / 1.0."""
        return np.concatenate([self.fdi.residual / self.torque_limits,
                               self.fdi.flags.astype(np.float64)], axis=1)


class AppliedTorqueObserverVector(VectorController, AppliedTorqueObserver):
    """:class:`AppliedTorqueObserver` over the copies of a vector env."""


def resolve_params(params: Mapping[str, Any] | None) -> dict[str, Any]:
    """The AFTC's full parameter set for the features: ``params`` over the shipped set
    (``envs/params/aftc.yaml``) when ``params`` is None or partial, recorded in full so
    that an agent is rebuilt with exactly its observer whatever the shipped file becomes."""
    return resolve(AFTCParams, "aftc", dict(params or {}), True).to_dict()


class FaultFeatures:
    """The features of :mod:`exo_gym.rl.features` for one env or the copies of a vector env.

    Parameters
    ----------
    env : gymnasium.Env or gymnasium.vector.VectorEnv
        One env (``ExoFault-v0``, a :class:`~exo_gym.rl.wrappers.TuneSuiteEnv`), or
        ``gym.make_vec("ExoFault-v0", num_envs=n)`` when ``vector``.
    params : mapping
        The AFTC's full parameter set (:func:`resolve_params`).
    vector : bool
        Over the copies of a vector env.
    """

    def __init__(self, env: Any, params: Mapping[str, Any], vector: bool = False) -> None:
        self.params = AFTCParams.from_mapping(dict(params))
        self._env = env
        self.vector = bool(vector)
        self._observers: dict[tuple[int, bool], AppliedTorqueObserver] = {}
        if self.vector:
            self.observer: AppliedTorqueObserver = AppliedTorqueObserverVector(env, self.params)
        else:
            self.observer = self._one_env_observer()
        self.num_envs = self.observer.num_envs

    def _one_env_observer(self) -> AppliedTorqueObserver:
        """The observer of the env's current nominal model and operating condition."""
        p = self.params
        noisy = (bool(is_noisy_scenario(self._env)) if p.fdi_condition == "auto"
                 else p.fdi_condition == "noisy")
        key = (id(getattr(self._env, "unwrapped", self._env).nominal), noisy)
        if key not in self._observers:
            q = AFTCParams.from_mapping({**p.to_dict(),
                                         "fdi_condition": "noisy" if noisy else "clean"})
            self._observers[key] = AppliedTorqueObserver(self._env, q)
        return self._observers[key]

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Start the copies in ``mask`` (default all) afresh, after their env reset."""
        if not self.vector:
            self.observer = self._one_env_observer()
        if isinstance(self.observer, VectorController):
            self.observer.reset(mask=mask)
        else:
            self.observer.reset()

    def update(self, obs: np.ndarray, tau: np.ndarray) -> None:
        """One env step: the observation before it (n, n_obs) and the torque applied over
        it (N m, (n, 7))."""
        self.observer.observe(obs, tau)

    def values(self) -> np.ndarray:
        """The current features, shape (n, 14)."""
        return self.observer.features()

    def augment(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` ((n, n_obs) or (n_obs,) for one copy) with the features appended."""
        arr = np.asarray(obs, dtype=np.float64)
        if arr.ndim == 1:
            return np.concatenate([arr, self.values()[0]])
        return np.concatenate([arr, self.values()], axis=1)


def feature_space(space: gym.spaces.Box) -> gym.spaces.Box:
    """The observation space with the 14 features appended (estimates unbounded, flags in
    [0, 1])."""
    low = np.concatenate([space.low, np.full(N_JOINTS, -np.inf), np.zeros(N_JOINTS)])
    high = np.concatenate([space.high, np.full(N_JOINTS, np.inf), np.ones(N_JOINTS)])
    return gym.spaces.Box(low.astype(space.dtype), high.astype(space.dtype), dtype=space.dtype)


class FaultFeatureObservation(gym.Wrapper):
    """One env's observation with the fault features appended (training, one env).

    Wraps the torque-level env (its action is the applied torque, N m), under the
    action maps of :func:`~exo_gym.rl.wrappers.make_agent_env`, so it sees exactly the
    torque the env receives. A residual agent's base controller above it reads the env's
    entries by position and ignores the appended ones.

    Parameters
    ----------
    env : gymnasium.Env
        ``ExoFault-v0`` or a :class:`~exo_gym.rl.wrappers.TuneSuiteEnv`.
    params : mapping
        The AFTC's full parameter set (:func:`resolve_params`).
    """

    def __init__(self, env: gym.Env, params: Mapping[str, Any]) -> None:
        super().__init__(env)
        self.features = FaultFeatures(env, params)
        self.observation_space = feature_space(env.observation_space)  # type: ignore[arg-type]
        self._obs: np.ndarray | None = None

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env, then the observer (the episode's card sets its thresholds)."""
        obs, info = self.env.reset(seed=seed, options=options)
        self.features.reset()
        self._obs = np.asarray(obs)
        return self.features.augment(obs), info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Advance the observer on (observation, applied torque), then step the env."""
        if self._obs is None:
            raise RuntimeError("FaultFeatureObservation.step called before reset")
        tau = np.asarray(action, dtype=np.float64)
        self.features.update(self._obs[None], tau[None])
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._obs = np.asarray(obs)
        return self.features.augment(obs), reward, terminated, truncated, info
