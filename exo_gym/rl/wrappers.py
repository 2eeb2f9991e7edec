"""Gymnasium wrappers that turn ``ExoFault-v0`` into an RL training task.

* :class:`TuneSuiteEnv`: domain randomisation; every episode draws a scenario and a seed
  from the ``tune`` suite, which is checked to share neither with the leaderboard suites.
* :class:`NormalizedTorque`: agent actions in [-1, 1]^7 scaled to the torque limits.
* :class:`ResidualController`: agent actions in [-1, 1]^7 scaled to a bounded correction
  (a fraction of the torque limits) added to a model-based controller's torque; the
  controller runs inside the wrapper at the env's full rate, with its own state.
* :class:`ActionHold`: a lower agent rate; one agent action is held for ``k`` env steps,
  rewards summed, termination and truncation passed on at once.

:class:`TorqueMap` is the one place where an agent action becomes a torque, used both by
the wrappers (training) and by :mod:`exo_gym.rl.policy` (evaluation), so the two agree
exactly.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from exo_gym.faults import Suite, load_suite
from exo_gym.joints import N_JOINTS

LEADERBOARD_SUITES: tuple[str, ...] = ("paper", "full")
"""Suites the leaderboard reports; training must never see their scenarios or seeds."""

DEFAULT_ENV_ID = "ExoFault-v0"


class TorqueMap:
    """Agent action in [-1, 1]^7 -> joint torque (N m).

    Parameters
    ----------
    torque_limits : array_like, shape (7,)
        Actuator limits (N m).
    residual_fraction : float or None
        ``None``: torque = limits * a. A number in (0, 1]: torque =
        clip(base + fraction * limits * a, -limits, limits) around a base torque.
    """

    def __init__(self, torque_limits: Any, residual_fraction: float | None = None) -> None:
        lim = np.asarray(torque_limits, dtype=float).reshape(-1)
        if lim.shape != (N_JOINTS,) or not (np.all(lim > 0) and np.all(np.isfinite(lim))):
            raise ValueError(f"torque_limits must be 7 positive finite values (N m), got {lim}")
        if residual_fraction is not None:
            f = float(residual_fraction)
            if not 0.0 < f <= 1.0:
                raise ValueError(f"residual_fraction must be in (0, 1], got {residual_fraction!r}")
            residual_fraction = f
        self.limits = lim
        self.fraction = residual_fraction
        self.scale = lim * (residual_fraction if residual_fraction is not None else 1.0)

    @property
    def residual(self) -> bool:
        """Whether the map adds a correction to a base torque."""
        return self.fraction is not None

    def correction(self, action: Any) -> np.ndarray:
        """The agent's part of the torque (N m, (7,)): scale * clip(action, -1, 1)."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (N_JOINTS,):
            raise ValueError(f"action must have shape (7,) in [-1, 1], got {a.shape}")
        return self.scale * np.clip(a, -1.0, 1.0)

    def __call__(self, action: Any, base_torque: np.ndarray | None = None) -> np.ndarray:
        """Torque (N m, (7,)) for an action, around ``base_torque`` when residual."""
        corr = self.correction(action)
        if self.fraction is None:
            return corr
        if base_torque is None:
            raise ValueError("a residual TorqueMap needs the base controller's torque")
        return np.clip(base_torque + corr, -self.limits, self.limits)


def unit_box() -> gym.spaces.Box:
    """The agent's action space: [-1, 1]^7, float32 (what SB3 policies emit)."""
    return gym.spaces.Box(-1.0, 1.0, (N_JOINTS,), dtype=np.float32)


def hold_steps(env_dt: float, agent_hz: float | None) -> int:
    """Env steps per agent action for an agent rate.

    Parameters
    ----------
    env_dt : float
        Env control period (s).
    agent_hz : float or None
        Agent decision rate (Hz); ``None`` means the env's own rate.

    Raises
    ------
    ValueError
        If the agent period is not a whole number (>= 1) of env periods.
    """
    if agent_hz is None:
        return 1
    hz = float(agent_hz)
    if not (np.isfinite(hz) and hz > 0):
        raise ValueError(f"agent_hz must be a positive rate in Hz, got {agent_hz!r}")
    ratio = 1.0 / (float(env_dt) * hz)
    k = round(ratio)
    if k < 1 or abs(ratio - k) > 1e-6:
        raise ValueError(f"agent_hz must divide the env control rate {1.0 / env_dt:g} Hz into a "
                         f"whole number of env steps, got agent_hz={agent_hz!r} (ratio {ratio:g})")
    return k


# --------------------------------------------------------------------------- suites
def check_disjoint(suite: Suite, leaderboard: Iterable[str] = LEADERBOARD_SUITES) -> None:
    """Refuse a training suite that shares a scenario or a seed with a leaderboard suite.

    Raises
    ------
    ValueError
        Naming the shared scenarios or seeds.
    """
    for name in leaderboard:
        other = load_suite(name)
        shared_sc = sorted(set(suite.scenario_names) & set(other.scenario_names))
        shared_seeds = sorted(set(suite.seeds) & set(other.seeds))
        if shared_sc or shared_seeds:
            raise ValueError(f"training suite {suite.name!r} overlaps leaderboard suite {name!r}: "
                             f"scenarios {shared_sc}, seeds {shared_seeds[:10]}")


class TuneSuiteEnv(gym.Env):
    """Domain randomisation over a training suite's scenarios and seeds.

    Each ``reset`` draws a scenario and an episode seed uniformly from the suite (with the
    generator seeded by ``reset(seed=...)``) and resets that scenario's env (built on
    first use, then kept). ``reset(options={"scenario": name, "episode_seed": s})`` forces
    one episode (used by the evaluation callback).

    Parameters
    ----------
    suite : str or mapping
        Suite name or card (default the shipped ``"tune"``); checked by
        :func:`check_disjoint`.
    env_kwargs : mapping, optional
        ``gym.make`` keyword arguments other than ``scenario`` (``duration``...).
    env_id : str
        Registered env id.
    """


    def __init__(self, suite: str | Mapping[str, Any] = "tune",
                 env_kwargs: Mapping[str, Any] | None = None,
                 env_id: str = DEFAULT_ENV_ID) -> None:
        import exo_gym  # noqa: F401  (registers ExoFault-v0)

        self.suite = load_suite(suite)
        check_disjoint(self.suite)
        if "scenario" in (env_kwargs or {}):
            raise ValueError("env_kwargs must not set 'scenario': the suite chooses it")
        self.env_kwargs = dict(env_kwargs or {})
        self.env_id = env_id
        self._envs: dict[str, gym.Env] = {}
        self._rng = np.random.default_rng(0)
        self._current = self._env(self.suite.scenario_names[0])
        self.observation_space = self._current.observation_space
        self.action_space = self._current.action_space
        self.episode_scenario = self.suite.scenario_names[0]
        self.episode_seed = int(self.suite.seeds[0])

    def _env(self, name: str) -> gym.Env:
        if name not in self._envs:
            scenario = self.suite.scenarios[self.suite.scenario_names.index(name)]
            self._envs[name] = gym.make(self.env_id, scenario=scenario,
                                        disable_env_checker=True, **self.env_kwargs)
        return self._envs[name]

    # The env-level attributes controllers and the runner read, from the current episode.
    @property
    def nominal(self) -> Any:
        """Nominal model (same for every scenario of the suite)."""
        return self._current.unwrapped.nominal  # type: ignore[attr-defined]

    @property
    def dt(self) -> float:
        """Env control period (s)."""
        return float(self._current.unwrapped.dt)  # type: ignore[attr-defined]

    @property
    def torque_limits(self) -> np.ndarray:
        """Actuator limits (N m, (7,))."""
        return np.asarray(self._current.unwrapped.torque_limits)  # type: ignore[attr-defined]

    @property
    def observation_structure(self) -> dict[str, slice]:
        """Name -> slice of the flat observation."""
        return self._current.unwrapped.observation_structure  # type: ignore[attr-defined]

    @property
    def fault_engine(self) -> Any:
        """The current episode's fault engine."""
        return self._current.unwrapped.fault_engine  # type: ignore[attr-defined]

    @property
    def scenario(self) -> Any:
        """The current episode's scenario."""
        return self._current.unwrapped.scenario  # type: ignore[attr-defined]

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw (or take from ``options``) a scenario and seed, and reset its env."""
        if seed is not None:
            self._rng = np.random.default_rng(int(seed))
        opts = dict(options or {})
        names = self.suite.scenario_names
        name = opts.pop("scenario", None)
        ep_seed = opts.pop("episode_seed", None)
        if opts:
            raise ValueError(f"unknown reset options {sorted(opts)}; "
                             f"allowed: scenario, episode_seed")
        if name is None:
            name = names[int(self._rng.integers(len(names)))]
        elif name not in names:
            raise ValueError(f"scenario {name!r} is not in suite {self.suite.name!r}: {names}")
        if ep_seed is None:
            ep_seed = int(self.suite.seeds[int(self._rng.integers(len(self.suite.seeds)))])
        self._current = self._env(name)
        self.episode_scenario, self.episode_seed = name, int(ep_seed)
        obs, info = self._current.reset(seed=int(ep_seed))
        info["scenario"], info["episode_seed"] = name, int(ep_seed)
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """One env step of the current scenario."""
        obs, reward, terminated, truncated, info = self._current.step(action)
        info["scenario"] = self.episode_scenario
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        """Close every scenario's env."""
        for env in self._envs.values():
            env.close()


# --------------------------------------------------------------------------- actions
class NormalizedTorque(gym.ActionWrapper):
    """Agent actions in [-1, 1]^7 -> torques ``limits * a`` (N m)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.torque_map = TorqueMap(env.unwrapped.torque_limits)  # type: ignore[attr-defined]
        self.action_space = unit_box()

    def action(self, action: Any) -> np.ndarray:
        """Torque (N m, (7,)) for a unit action."""
        return self.torque_map(action)


class ResidualController(gym.Wrapper):
    """A bounded agent correction added to a model-based controller's torque.

    torque = clip(controller(obs) + fraction * limits * a, -limits, limits), with the
    controller stepped on every env step (its own state, reset with the env). A controller
    reads its env's nominal model, which follows that env's state (its support phase);
    over a :class:`TuneSuiteEnv`, which steps another env per scenario, one controller is
    kept per nominal model (built on first use) and the episode's is taken at reset.

    Parameters
    ----------
    env : gymnasium.Env
        The 1 kHz env (or a :class:`TuneSuiteEnv`).
    fraction : float
        Bound of the correction as a fraction of the torque limits, in (0, 1].
    controller : str
        Name for ``exo_gym.controllers.make`` (default ``"pftc"``).
    controller_params : mapping, optional
        Controller parameters; ``None`` takes the shipped defaults.
    """

    def __init__(self, env: gym.Env, fraction: float = 0.1, controller: str = "pftc",
                 controller_params: Mapping[str, Any] | None = None) -> None:
        super().__init__(env)
        self._make = (controller, controller_params)
        self._controllers: dict[int, Any] = {}
        self.controller = self._current_controller()
        self.torque_map = TorqueMap(env.unwrapped.torque_limits, fraction)  # type: ignore[attr-defined]
        self.action_space = unit_box()
        self._obs: np.ndarray | None = None
        self.last_correction = np.zeros(N_JOINTS)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env and the controller."""
        obs, info = self.env.reset(seed=seed, options=options)
        self.controller = self._current_controller()
        self.controller.reset(seed=seed)
        self._obs = obs
        self.last_correction = np.zeros(N_JOINTS)
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Controller torque plus the agent's correction for one env step."""
        if self._obs is None:
            raise RuntimeError("ResidualController.step called before reset")
        base, _ = self.controller.predict(self._obs)
        tau = self.torque_map(action, base)
        self.last_correction = tau - base
        obs, reward, terminated, truncated, info = self.env.step(tau)
        self.controller.observe_info(info)
        self._obs = obs
        return obs, reward, terminated, truncated, info


    def _current_controller(self) -> Any:
        """The controller of the env's current nominal model (built on first use)."""
        key = id(self.env.unwrapped.nominal)  # type: ignore[attr-defined]
        if key not in self._controllers:
            self._controllers[key] = make_controller(self.env, *self._make)
        return self._controllers[key]


def make_controller(env: gym.Env, name: str, params: Mapping[str, Any] | None) -> Any:
    """A model-based controller for ``env``; explicit ``params`` bypass the shipped file.

    Passing the full recorded parameter set (``controller.params.to_dict()``) rebuilds
    exactly the controller an agent was trained with, whatever the shipped file says.
    """
    from exo_gym import controllers

    if params is None:
        return controllers.make(name, env)
    return controllers.make(name, env, params_path=False, **dict(params))


class ActionHold(gym.Wrapper):
    """Hold each agent action for ``k`` env steps (a lower agent rate).

    The returned observation is the last env observation, the reward the sum of the
    ``k`` rewards; the hold stops early when the env terminates or truncates. ``info``
    is the last step's, with ``hold_steps`` (env steps actually taken).
    """

    def __init__(self, env: gym.Env, k: int) -> None:
        super().__init__(env)
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise ValueError(f"k (env steps per agent action) must be an int >= 1, got {k!r}")
        self.k = int(k)

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Repeat ``action`` up to ``k`` env steps."""
        total, n = 0.0, 0
        while n < self.k:
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            n += 1
            if terminated or truncated:
                break
        info["hold_steps"] = n
        return obs, total, terminated, truncated, info


def make_agent_env(env: gym.Env, agent_hz: float | None = None,
                   residual_fraction: float | None = None, controller: str = "pftc",
                   controller_params: Mapping[str, Any] | None = None,
                   fault_features: Mapping[str, Any] | None = None) -> gym.Env:
    """Wrap an env as the agent sees it: the fault features (if any), unit actions (pure
    or residual), then the hold.

    Parameters
    ----------
    env : gymnasium.Env
        ``ExoFault-v0`` or a :class:`TuneSuiteEnv`.
    agent_hz : float or None
        Agent decision rate (Hz); ``None`` for the env's rate.
    residual_fraction : float or None
        ``None`` for a pure agent; else the correction bound (fraction of the limits).
    controller, controller_params
        Base controller of a residual agent (see :class:`ResidualController`).
    fault_features : mapping, optional
        The AFTC's full parameter set of the fault features
        (:class:`exo_gym.rl.features.FaultFeatureObservation`, on the torque-level env);
        None: none.

    Returns
    -------
    gymnasium.Env
        Action space [-1, 1]^7, observation space the env's (with the 14 features).
    """
    k = hold_steps(env.unwrapped.dt, agent_hz)  # type: ignore[attr-defined]
    if fault_features is not None:
        from exo_gym.rl.features import FaultFeatureObservation

        env = FaultFeatureObservation(env, fault_features)
    wrapped: gym.Env
    if residual_fraction is None:
        wrapped = NormalizedTorque(env)
    else:
        wrapped = ResidualController(env, residual_fraction, controller, controller_params)
    return ActionHold(wrapped, k) if k > 1 else wrapped
