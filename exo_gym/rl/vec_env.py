"""stable-baselines3 on the batched vector env: :func:`make_sb3_vec_env` and :class:`ExoSB3VecEnv`.

SB3 trains on its own ``VecEnv`` interface, not on Gymnasium's vector envs. This adapter
puts ``gym.make_vec("ExoFault-v0", num_envs=n)`` (:class:`exo_gym.env.vector.ExoFaultVectorEnv`,
every plant stepped in one MuJoCo batch call) behind that interface, with the training
wrappers of :mod:`exo_gym.rl.wrappers` in vector form:

* unit actions in [-1, 1]^7 mapped to the torque limits (``normalize_actions``), or a
  residual correction around a model-based controller over copies (``residual``), by
  the same :class:`~exo_gym.rl.wrappers.TorqueMap` arithmetic;
* the action hold (``agent_hz``): one agent action held for ``k`` env steps, rewards
  summed, a copy's hold ending at the step its episode ends.

For the same seeds its observations, rewards, dones, ``terminal_observation`` and
``TimeLimit.truncated`` equal, bit for bit, an SB3 ``DummyVecEnv`` of single envs wrapped
by :func:`~exo_gym.rl.wrappers.make_agent_env` (tested). Episodes end and reset as in
``DummyVecEnv``: a copy whose episode ends is reset at once (with the seed stream of the
single env), its last observation goes to ``infos[i]["terminal_observation"]``.

How a copy waits: the batched env steps every copy together, so a copy whose episode
ends inside a hold is stepped at zero torque for the rest of the hold (its next episode,
started by the env's own autoreset, is thrown away), and is then reset again from the
random state it had when its episode ended, which gives exactly the episode the single
env would have started (every random stream of an episode is drawn at reset from the
env's ``np_random``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from exo_gym.joints import N_JOINTS
from exo_gym.rl.features import N_FEATURES
from exo_gym.rl.wrappers import DEFAULT_ENV_ID, TorqueMap, hold_steps, unit_box

try:  # SB3 is an optional dependency (the ``rl`` extra)
    from stable_baselines3.common.vec_env import VecEnv as _VecEnvBase
except ImportError:  # pragma: no cover - exercised only without the extra
    _VecEnvBase = object  # type: ignore[assignment,misc]

DEFAULT_INFO_KEYS: tuple[str, ...] = ("time", "fell")
"""Env ``info`` keys copied into each copy's SB3 info (its value at the hold's last step)."""


class ExoSB3VecEnv(_VecEnvBase):  # type: ignore[misc,valid-type]
    """An SB3 ``VecEnv`` over a Gymnasium vector env of ``ExoFault-v0`` copies.

    Parameters
    ----------
    venv : gymnasium.vector.VectorEnv
        ``gym.make_vec("ExoFault-v0", num_envs=n, ...)``; next-step autoreset, resets
        with ``options={"reset_mask": ...}``, its copies in ``venv.envs``.
    normalize_actions : bool
        Agent actions in [-1, 1]^7 (float32), torque = limits * a. False: raw torques
        (N m, the env's float64 action space). A residual agent always uses unit actions.
    agent_hz : float or None
        Agent decision rate (Hz); None for the env's rate.
    residual : float or None
        Correction bound as a fraction of the torque limits, in (0, 1]; None: no
        controller.
    controller : str
        Base controller of a residual agent (``exo_gym.controllers.make_vector``).
    controller_params : mapping, optional
        Its parameters (None: the shipped set).
    info_keys : sequence of str
        Env ``info`` keys copied into each copy's SB3 info; ``"scenario"`` (not an env
        key) gives the copy's scenario name.
    suite_seeds : sequence of int, optional
        If given, every episode's seed is drawn (uniformly, by a generator seeded by
        :meth:`seed`) from these, as :class:`~exo_gym.rl.wrappers.TuneSuiteEnv` does.
    fault_features : mapping, optional
        The AFTC's full parameter set: every copy's observation gets the fault features
        of :mod:`exo_gym.rl.features`, the AFTC over copies run on each env step's
        observation and applied torque (None: the env's observation only).
    """

    def __init__(self, venv: Any, normalize_actions: bool = True, agent_hz: float | None = None,
                 residual: float | None = None, controller: str = "pftc",
                 controller_params: Mapping[str, Any] | None = None,
                 info_keys: Sequence[str] = DEFAULT_INFO_KEYS,
                 suite_seeds: Sequence[int] | None = None,
                 fault_features: Mapping[str, Any] | None = None) -> None:
        if _VecEnvBase is object:
            raise ImportError("make_sb3_vec_env needs stable-baselines3 (pip install "
                              "'exo_gym[rl]')")
        base = venv.unwrapped
        n = int(venv.num_envs)
        self.venv = venv
        self.k = hold_steps(float(base.dt), agent_hz)
        self.torque_map = TorqueMap(base.torque_limits, residual)
        self.unit = bool(normalize_actions) or residual is not None
        space = unit_box() if self.unit else venv.single_action_space
        self.features: Any = None
        obs_space = venv.single_observation_space
        if fault_features is not None:
            from exo_gym.rl.features import FaultFeatures, feature_space

            self.features = FaultFeatures(venv, fault_features, vector=True)
            obs_space = feature_space(obs_space)
        super().__init__(n, obs_space, space)
        self.info_keys = tuple(str(k) for k in info_keys)
        self.controller: Any = None
        if residual is not None:
            from exo_gym import controllers

            self.controller = (controllers.make_vector(controller, venv) if controller_params
                               is None else controllers.make_vector(
                                   controller, venv, params_path=False, **dict(controller_params)))
        self._suite_seeds = None if suite_seeds is None else np.asarray(suite_seeds, dtype=np.int64)
        scenarios = getattr(base, "scenarios", None)
        # The copies' scenario names, for info_keys' "scenario" (fixed per copy).
        self._scenario = (None if scenarios is None or "scenario" not in self.info_keys
                          else np.array([sc.name for sc in scenarios], dtype=object))
        self._draw = np.random.default_rng(0)
        self._obs = np.zeros((n, *venv.single_observation_space.shape))
        self._actions = np.zeros((n, N_JOINTS))

    # ------------------------------------------------------------------ SB3 VecEnv API
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed copy ``i``'s next reset with ``seed + i`` (SB3's convention); with
        ``suite_seeds``, seed the generator that draws each episode's seed."""
        if seed is not None and self._suite_seeds is not None:
            self._draw = np.random.default_rng(int(seed))
        return super().seed(seed)

    def seed_copies(self, seeds: Sequence[int]) -> None:
        """Seed copy ``i``'s next reset with ``seeds[i]`` (one seed per copy; without
        ``suite_seeds``), as :meth:`seed` does with ``seed + i``."""
        if len(seeds) != self.num_envs or any(isinstance(s, bool) or int(s) < 0 for s in seeds):
            raise ValueError(f"seeds must be {self.num_envs} non-negative ints (one per copy), "
                             f"got {list(seeds)!r}")
        self._seeds = [int(s) for s in seeds]

    def reset(self) -> np.ndarray:
        """Reset every copy (with the seeds of :meth:`seed` once), return (n, n_obs)."""
        n = self.num_envs
        if self._suite_seeds is not None:
            seeds: list[int | None] = self._episode_seeds(n)
        else:
            seeds = list(self._seeds)
        obs, info = (self.venv.reset(seed=seeds) if any(s is not None for s in seeds)
                     else self.venv.reset())
        self.reset_infos = self._rows(info, np.ones(n, dtype=bool))
        if self.controller is not None:
            self.controller.reset()
        if self.features is not None:
            self.features.reset()
        self._obs = np.array(obs)
        self._reset_seeds()
        self._reset_options()
        return self._agent_obs(self._obs)

    def step_async(self, actions: np.ndarray) -> None:
        """Store the agents' actions ((n, 7))."""
        a = np.asarray(actions)
        if a.shape != (self.num_envs, N_JOINTS):
            raise ValueError(f"actions must have shape ({self.num_envs}, 7), got {a.shape}")
        self._actions = a

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One agent step of every copy (``k`` env steps, or fewer where an episode ends).

        Returns
        -------
        obs : ndarray, shape (n, n_obs)
            After the step; a copy whose episode ended shows its next first observation.
        rewards : ndarray, shape (n,), float32
            Sum of the env rewards of the hold (in float64, then cast, as DummyVecEnv).
        dones : ndarray, shape (n,), bool
        infos : list of dict
            ``info_keys`` of each copy's last env step, ``TimeLimit.truncated``,
            ``hold_steps`` (k > 1) and, at an episode's end, ``terminal_observation``.
        """
        n = self.num_envs
        a = np.asarray(self._actions, dtype=np.float64)
        running = np.ones(n, dtype=bool)
        total = np.zeros(n)
        taken = np.zeros(n, dtype=np.int64)
        term = np.zeros(n, dtype=bool)
        trunc = np.zeros(n, dtype=bool)
        kept: dict[str, np.ndarray] = {}
        rng_state: dict[int, Any] = {}
        obs = last_obs = self._obs
        features = self.features
        end_features = None if features is None else np.zeros((n, N_FEATURES))
        corr = self.torque_map.scale * np.clip(a, -1.0, 1.0) if self.unit else a
        for _ in range(self.k):
            everyone = bool(running.all())
            tau = self._torque(corr, obs)
            if not everyone:
                tau[~running] = 0.0
            if features is not None:
                features.update(obs, tau)
            obs, reward, terminated, truncated, info = self.venv.step(tau)
            if self.controller is not None and hasattr(self.controller, "observe_info"):
                self.controller.observe_info(info)
            if everyone:  # the common case: whole arrays
                total += reward
                taken += 1
                last_obs = obs
                for key in self.info_keys:
                    if key in info:
                        kept[key] = np.array(info[key])
            else:
                total[running] += reward[running]
                taken[running] += 1
                last_obs = last_obs.copy()
                last_obs[running] = obs[running]
                for key in self.info_keys:
                    if key in info:
                        kept[key][running] = info[key][running]
            ended = running & (terminated | truncated)
            if ended.any():
                if end_features is not None:  # what the copy's last observation carries
                    end_features[ended] = features.values()[ended]
                term |= ended & terminated
                trunc |= ended & truncated
                for i in np.flatnonzero(ended).tolist():
                    rng_state[i] = self.venv.envs[i].np_random.bit_generator.state
                running &= ~ended
                if not running.any():
                    break
        done = term | trunc
        new_obs = np.array(last_obs)
        columns = [(key, kept[key].tolist()) for key in self.info_keys if key in kept]
        if self._scenario is not None and "scenario" not in kept:
            columns.append(("scenario", self._scenario.tolist()))
        steps, cut = taken.tolist(), (trunc & ~term).tolist()
        infos: list[dict[str, Any]] = []
        for i in range(n):
            row = {key: values[i] for key, values in columns}
            if self.k > 1:
                row["hold_steps"] = steps[i]
            row["TimeLimit.truncated"] = cut[i]
            infos.append(row)
        if done.any():
            final = (last_obs if end_features is None
                     else np.concatenate([last_obs, end_features], axis=1))
            new_obs = self._reset_done(done, rng_state, final, new_obs, infos)
        self._obs = new_obs
        return self._agent_obs(new_obs), total.astype(np.float32), done, infos

    def _agent_obs(self, obs: np.ndarray) -> np.ndarray:
        """What the agent sees of the copies' observations (n, n_obs): a copy, with the
        fault features appended when there are some."""
        return obs.copy() if self.features is None else self.features.augment(obs)

    def _reset_done(self, done: np.ndarray, rng_state: dict[int, Any], final: np.ndarray,
                    new_obs: np.ndarray, infos: list[dict[str, Any]]) -> np.ndarray:
        """Reset the copies whose episode ended, from their random state at its end;
        ``final`` holds their last observations as the agent sees them."""
        for i in np.flatnonzero(done).tolist():
            infos[i]["terminal_observation"] = final[i].copy()
            self.venv.envs[i].np_random.bit_generator.state = rng_state[i]
        n = self.num_envs
        options = {"reset_mask": done}
        if self._suite_seeds is not None:
            obs, info = self.venv.reset(seed=self._episode_seeds(n, done), options=options)
        else:
            obs, info = self.venv.reset(options=options)
        for i, row in zip(np.flatnonzero(done).tolist(), self._rows(info, done), strict=True):
            self.reset_infos[i] = row
        if self.controller is not None:
            self.controller.reset(mask=done)
        if self.features is not None:
            self.features.reset(mask=done)
        out = np.array(new_obs)
        out[done] = obs[done]
        return out

    def _torque(self, corr: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Env torques (N m, (n, 7)) for the agents' part ``corr`` (unit actions already
        mapped by the torque map, or raw torques), as the single wrappers."""
        if self.controller is None:
            return corr.copy()
        base, _ = self.controller.predict(obs)
        lim = self.torque_map.limits
        return np.clip(base + corr, -lim, lim)

    def _episode_seeds(self, n: int, mask: np.ndarray | None = None) -> list[int | None]:
        """A drawn suite seed for every copy (or those in ``mask``), in copy order."""
        assert self._suite_seeds is not None
        rows = range(n) if mask is None else np.flatnonzero(mask).tolist()
        seeds: list[int | None] = [None] * n
        for i in rows:
            seeds[i] = int(self._suite_seeds[int(self._draw.integers(len(self._suite_seeds)))])
        return seeds

    def _rows(self, info: Mapping[str, Any], mask: np.ndarray) -> list[dict[str, Any]]:
        """Per-copy dicts of ``info_keys`` for the copies in ``mask``."""
        out = []
        for i in np.flatnonzero(mask).tolist():
            out.append({key: info[key][i] for key in self.info_keys if key in info})
        return out

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """An attribute of each copy's env (``venv.envs[i]``)."""
        return [getattr(self.venv.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute on copies' envs."""
        for i in self._get_indices(indices):
            setattr(self.venv.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call a method of copies' envs."""
        return [getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs)
                for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No copy is wrapped (monitor with SB3's ``VecMonitor``)."""
        return [False for _ in self._get_indices(indices)]


def make_sb3_vec_env(env_id: str = DEFAULT_ENV_ID, n_envs: int = 16, seed: int | None = 0, *,
                     normalize_actions: bool = True, agent_hz: float | None = None,
                     residual: float | None = None, controller: str = "pftc",
                     controller_params: Mapping[str, Any] | None = None,
                     info_keys: Sequence[str] = DEFAULT_INFO_KEYS,
                     suite: Any = None, fault_features: Mapping[str, Any] | None = None,
                     **kwargs: Any) -> ExoSB3VecEnv:
    """An SB3 ``VecEnv`` over ``gym.make_vec(env_id, num_envs=n_envs, **kwargs)``.

    Parameters
    ----------
    env_id : str
        ``"ExoFault-v0"`` (batched) or another id with a vector entry point.
    n_envs : int
        Copies, 1 to 65536.
    seed : int or None
        Copy ``i``'s first episode is seeded ``seed + i`` (as SB3's ``make_vec_env``);
        later episodes continue each copy's seed stream, as a single env's ``reset()``.
    normalize_actions : bool
        Agent actions in [-1, 1]^7 mapped to the torque limits (default), so SB3's env
        checker sees a symmetric unit box; False: raw torques (N m).
    agent_hz : float or None
        Agent rate (Hz): each action held for ``k = 1 / (dt * agent_hz)`` env steps.
    residual : float or None
        Residual agent: torque = clip(controller + residual * limits * a, +-limits).
    controller, controller_params
        Base controller of a residual agent (over copies, ``controllers.make_vector``).
    info_keys : sequence of str
        Env ``info`` keys in each copy's SB3 info (default ``time``, ``fell``).
    suite : str or mapping, optional
        Train on a suite: copy ``i`` runs scenario ``i mod m`` of its ``m`` scenarios (a
        scenario card per copy; ``n_envs`` a multiple of ``m`` weighs them equally) and
        every episode draws its seed from the suite's seeds, with a generator seeded by
        ``seed``. The suite must share no scenario and no seed with the leaderboard's.
        ``kwargs`` must then not set ``scenario``.
    fault_features : mapping, optional
        The AFTC parameters of the fault features (:mod:`exo_gym.rl.features`;
        :func:`exo_gym.rl.features.resolve_params` fills in a partial set); None: none.
    **kwargs
        ``gym.make`` keyword arguments of the env (``duration``, ``scenario``...).

    Returns
    -------
    ExoSB3VecEnv

    Raises
    ------
    ValueError
        On a bad ``n_envs``, ``seed``, ``agent_hz`` or ``residual``, before any env is built.
    """
    import exo_gym  # noqa: F401  (registers the env ids)

    if isinstance(n_envs, bool) or not isinstance(n_envs, int | np.integer) or not (
            1 <= n_envs <= 65536):
        raise ValueError(f"n_envs must be an integer in [1, 65536], got {n_envs!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)
                             or seed < 0):
        raise ValueError(f"seed must be a non-negative int or None, got {seed!r}")
    if residual is not None and not (isinstance(residual, int | float) and 0.0 < residual <= 1.0):
        raise ValueError(f"residual must be None or a fraction in (0, 1], got {residual!r}")
    if agent_hz is not None and not (isinstance(agent_hz, int | float) and np.isfinite(agent_hz)
                                     and agent_hz > 0):
        raise ValueError(f"agent_hz must be None or a positive rate in Hz, got {agent_hz!r}")
    suite_seeds = None
    if suite is not None:
        from exo_gym.faults import load_suite
        from exo_gym.rl.wrappers import check_disjoint

        if "scenario" in kwargs:
            raise ValueError("kwargs must not set 'scenario' when suite is given: the suite "
                             "chooses it")
        s = load_suite(suite)
        check_disjoint(s)
        if int(n_envs) < len(s.scenarios):
            raise ValueError(f"n_envs must be at least the {len(s.scenarios)} scenarios of suite "
                             f"{s.name!r} (one scenario per copy), got {n_envs}")
        kwargs["scenario"] = [s.scenarios[i % len(s.scenarios)] for i in range(int(n_envs))]
        suite_seeds = list(s.seeds)
    venv = gym.make_vec(env_id, num_envs=int(n_envs), **kwargs)
    try:
        features = None
        if fault_features is not None:
            from exo_gym.rl.features import resolve_params

            features = resolve_params(fault_features)
        env = ExoSB3VecEnv(venv, normalize_actions, agent_hz, residual, controller,
                           controller_params, info_keys, suite_seeds, features)
    except Exception:
        venv.close()
        raise
    if seed is not None:  # as make_vec_env: no seed, unseeded first episodes
        env.seed(int(seed))
    return env
