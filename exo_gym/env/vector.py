"""``ExoFault-v0`` stepped ``num_envs`` at a time: :class:`ExoFaultVectorEnv`.

``gym.make_vec("ExoFault-v0", num_envs=n)`` gives this vector environment. It is the
same environment as ``n`` copies of ``gym.make("ExoFault-v0")`` in a
``gymnasium.vector.SyncVectorEnv``: for the same seeds the observations, rewards,
flags and ``info`` (batched the way ``SyncVectorEnv`` batches it, with its ``_key``
masks) are the same bit for bit, autoreset (next step) included; only the work is
organised differently:

both are the batched core :class:`exo_gym.env.core.PinnedCore`, here over ``n``
copies with the plants stepped in one call to MuJoCo's batch API
(:class:`exo_gym.env.batch.PhysicsBatch`, one thread), there over one copy on its own
``MjData``; this class only translates the core's arrays into the batched ``info``
and runs gymnasium's next-step autoreset.

``ground="contact"`` and rendering are not batched: :func:`make_exo_vector_env` then
returns a ``SyncVectorEnv`` of single environments.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space

from exo_gym.env.core import PinnedCore, action_array
from exo_gym.env.exo_env import ExoEnvBase, check_cuffs
from exo_gym.faults import load_scenario
from exo_gym.joints import N_JOINTS, SIDES

MAX_ENVS = 65536


def make_exo_vector_env(num_envs: int = 1, **kwargs: Any) -> gym.vector.VectorEnv:
    """Vector entry point of ``ExoFault-v0`` (``gym.make_vec``).

    Parameters
    ----------
    num_envs : int
        Number of copies, 1 to 65536.
    **kwargs
        Keyword arguments of ``ExoFault-v0``; ``scenario`` may be a list of
        ``num_envs`` scenarios, one per copy.

    Returns
    -------
    gymnasium.vector.VectorEnv
        :class:`ExoFaultVectorEnv`; a ``SyncVectorEnv`` of single environments for
        ``ground="contact"`` or a ``render_mode``, which are not batched.
    """
    _check_num_envs(num_envs)
    if kwargs.get("ground", "pinned") == "contact" or kwargs.get("render_mode") is not None:
        from exo_gym.env.contact_env import make_exo_env

        per_copy = _copy_scenarios(kwargs.get("scenario", "nominal"), int(num_envs))
        return SyncVectorEnv([lambda sc=sc: make_exo_env(**{**kwargs, "scenario": sc})
                              for sc in per_copy])
    return ExoFaultVectorEnv(num_envs, **kwargs)


def _check_num_envs(num_envs: Any) -> None:
    if (isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer)
            or not 1 <= num_envs <= MAX_ENVS):
        raise ValueError(f"num_envs must be an integer in [1, {MAX_ENVS}], got {num_envs!r}")


def _copy_scenarios(scenario: Any, n: int) -> list[Any]:
    """The scenario of each of ``n`` copies: one for all, or a list or tuple of ``n``."""
    if not isinstance(scenario, list | tuple):
        return [scenario] * n
    if len(scenario) != n:
        raise ValueError(f"scenario must be one scenario or a list of num_envs={n} scenarios, "
                         f"got a list of {len(scenario)}")
    return list(scenario)


def _objects(values: Iterable[Any], count: int) -> np.ndarray:
    """A 1-D object array of the ``count`` ``values`` (tuples and lists kept as elements)."""
    return np.fromiter(values, dtype=object, count=count)


_SIDE_NAMES = np.array(SIDES, dtype=object)
_MASK_NAMES: dict[str, str] = {}  # info key -> its SyncVectorEnv mask key


class ExoFaultVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` copies of ``ExoFault-v0`` (pinned ground) stepped together.

    Parameters
    ----------
    num_envs : int
        Number of copies, 1 to 65536.
    **kwargs
        Keyword arguments of ``ExoFault-v0`` (:class:`exo_gym.env.config.EnvConfig`),
        shared by every copy; ``ground`` must be ``"pinned"`` and ``render_mode`` None.
        ``scenario`` may also be a list of ``num_envs`` scenarios, one per copy (they
        must share the wearer's cuff stiffness and damping; their durations may differ).

    Attributes
    ----------
    scenarios : tuple of Scenario
        Each copy's scenario card.
    scenario : Scenario or None
        The card every copy shares, None when the copies' cards differ.
    envs : list of EnvCopy
        Each copy's own parts (:class:`exo_gym.env.core.EnvCopy`: its scenario, episode
        length, random generator ``np_random`` and plant ``physics``).
    core : PinnedCore
        The batched core.

    Notes
    -----
    Seeds follow ``SyncVectorEnv``: ``reset(seed=s)`` seeds copy ``i`` with ``s + i``.
    Autoreset is gymnasium's next-step mode: the step after a copy's episode ended
    resets it (its action is ignored) and returns its first observation and reset
    ``info`` with reward 0 and both flags False. ``options={"reset_mask": mask}``
    resets only the masked copies.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's class attribute)
        "autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        _check_num_envs(num_envs)
        per_copy = _copy_scenarios(kwargs.get("scenario", "nominal"), int(num_envs))
        if kwargs.get("ground", "pinned") != "pinned":
            raise ValueError("ExoFaultVectorEnv batches ground='pinned' only, got "
                             f"ground={kwargs['ground']!r}: use gym.make_vec("
                             "'ExoFaultContact-v0', num_envs=n, vectorization_mode='sync')")
        if kwargs.get("render_mode") is not None:
            raise ValueError("ExoFaultVectorEnv does not render (render_mode must be None); "
                             "render a single gym.make('ExoFault-v0', render_mode='rgb_array')")
        base = ExoEnvBase(**{**kwargs, "scenario": per_copy[0]})
        cfg = self.config = base.config
        scenarios = [load_scenario(sc) for sc in per_copy]
        cuffs = {check_cuffs(cfg, sc) for sc in scenarios}
        if len(cuffs) > 1:
            raise ValueError("scenario: the copies' scenarios must share the wearer's cuff "
                             f"stiffness and damping (N/m, N s/m), got {sorted(cuffs)}")
        self.num_envs = int(num_envs)
        self.single_observation_space = base.observation_space
        self.single_action_space = base.action_space
        self.observation_space = batch_space(base.observation_space, self.num_envs)
        self.action_space = batch_space(base.action_space, self.num_envs)
        self.render_mode = None
        self.dt = base.dt
        self.reference = base.reference
        # What a controller reads (the same for every copy): the nominal model, the
        # observation layout and the scenario cards (their noise and uncertainty levels).
        self.nominal = base.nominal
        self.observation_structure = base.observation_structure
        self.core = PinnedCore(cfg, scenarios, base.body, base.joint_params, base.reference,
                               base.cuffs, base.rewards, batched=True, nominal=base.nominal)
        self.envs = self.core.copies
        self.scenarios: tuple[Any, ...] = tuple(c.scenario for c in self.envs)
        hashes = {sc.hash() for sc in self.scenarios}
        self.scenario = self.scenarios[0] if len(hashes) == 1 else None
        self.torque_limits = base.torque_limits.copy()
        n = self.num_envs
        self._autoreset = np.zeros(n, dtype=bool)
        self._reward_keys = tuple(f"reward_{k}" for k in base.rewards.names)
        self.closed = False

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every copy (or those of ``options["reset_mask"]``).

        Parameters
        ----------
        seed : int or list, optional
            ``s`` seeds copy ``i`` with ``s + i``; a list gives each copy its seed.
        options : dict, optional
            ``{"reset_mask": ndarray of bool, shape (num_envs,)}`` to reset some copies.

        Returns
        -------
        observations : ndarray, shape (num_envs, 39)
        info : dict
            Batched reset ``info`` of the reset copies (``SyncVectorEnv``'s layout).
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)  # type: ignore[arg-type]
            if len(seeds) != n:
                raise ValueError(f"seed must be an int or a list of {n} seeds, got {seed!r}")
        mask = np.ones(n, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = options["reset_mask"]
            # The errors of SyncVectorEnv for the same mistakes.
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:
                raise TypeError(f"options['reset_mask'] must be a numpy array of dtype bool, "
                                f"got {type(mask).__name__}")
            if mask.shape != (n,) or not mask.any():
                raise ValueError(f"options['reset_mask'] must have shape ({n},) and at least "
                                 f"one True, got {mask}")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask).tolist():
            self.core.reset(i, seeds[i])
            infos = self._add_info(infos, self.core.reset_values(i), i)
        self._autoreset[mask] = False
        return self.core.obs.copy(), infos

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray, dict[str, Any]]:
        """Step every copy one control period (reset those whose episode ended).

        Parameters
        ----------
        actions : array_like, shape (num_envs, 7)
            Commanded joint torques (N m) per copy: exactly that shape and a real
            numeric dtype (else ``ValueError``), as the single env's action; clipped to
            the limits before any arithmetic; non-finite values raise ``ValueError``
            (naming the copy and joints) in the copies that step.

        Returns
        -------
        observations : ndarray, shape (num_envs, 38)
        rewards : ndarray, shape (num_envs,)
        terminations, truncations : ndarray, shape (num_envs,), bool
        info : dict
            ``info`` of ``ExoFault-v0`` batched as ``SyncVectorEnv`` batches it.
        """
        n = self.num_envs
        a = action_array(actions, (n, N_JOINTS), "actions")
        resetting = self._autoreset
        any_reset = bool(resetting.any())
        r = self.core.step(a, ~resetting if any_reset else None)
        v = r.values
        v["stance"] = _SIDE_NAMES[v["stance"]]
        for key in ("phase", "double_support"):  # one value for every copy: one per copy
            if type(v[key]) is not np.ndarray:
                v[key] = np.full(n, v[key])
        lo, hi = v.pop("support_lo"), v.pop("support_hi")
        v["support"] = _objects(zip(lo.tolist(), hi.tolist(), strict=True), n)
        order = ("time", "phase", "q_true", "dq_true", "q_ref", "dq_ref", "torque_command",
                 "torque_delivered", "saturated", "com", "cuff_force_n", "stance",
                 "stance_switched", "landing", "swing_clearance_m", "fell", "diverged", "fault",
                 "zmp", "zmp_cop", "support", "zmp_margin", "double_support", "grf_z_n",
                 *self._reward_keys)
        info = self._batched({key: v[key] for key in order})
        obs, reward, terminated, truncated = r.obs, r.reward, r.terminated, r.truncated
        if any_reset:
            for i in np.flatnonzero(resetting).tolist():
                self.core.reset(i, None)
                obs[i] = self.core.obs[i]
                reward[i] = 0.0
                terminated[i] = truncated[i] = False
                self._put_row(info, self.core.reset_values(i), i)
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ info
    def _batched(self, values: dict[str, Any]) -> dict[str, Any]:
        """``values`` (each batched) with ``SyncVectorEnv``'s all-true ``_key`` masks."""
        masks = iter(np.ones((len(values), self.num_envs), dtype=bool))
        out: dict[str, Any] = {}
        for key, v in values.items():
            out[key] = self._batched(v) if type(v) is dict else v
            name = _MASK_NAMES.get(key)
            if name is None:
                name = _MASK_NAMES[key] = f"_{key}"
            out[name] = next(masks)
        return out

    def _put_row(self, info: dict[str, Any], row: dict[str, Any], i: int) -> None:
        """Write one copy's own ``info`` into row ``i`` of the batched ``info``."""
        for key, v in row.items():
            if isinstance(v, dict):
                self._put_row(info[key], v, i)
            else:
                info[key][i] = v

    def close_extras(self, **kwargs: Any) -> None:
        """Free the physics batches."""
        self.core.close()
