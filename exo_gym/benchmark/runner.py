"""The episode runner: one policy, one env, one seed -> an :class:`EpisodeRecord`.

Every policy (model-based controller, oracle, SB3 agent) goes through the same loop, in
the stable-baselines3 calling convention::

    obs = env.reset(seed); policy.reset(seed)
    loop: action = policy.predict(obs); diag = policy.diagnostics()
          obs', info = env.step(action); policy.observe_info(info); record(obs, action, info, diag)

``observe_info`` is how an oracle (``uses_ground_truth = True``) receives ground truth;
it is a no-op for every honest policy, and the record says which kind ran.

Failed episodes: a step whose physics diverged (``info["diverged"]``) ends the episode
(the env terminates it) and the record's ``meta["diverged"]`` is True. A policy that
raises in ``predict``, ``diagnostics`` or ``observe_info``, or returns an action the env
refuses as not finite, ends its episode in :func:`rollout` as well: the record keeps the
steps before, ``meta["policy_error"]`` holds ``"<ExceptionType>: <message>"`` (``""``
when the policy did not raise). :mod:`~exo_gym.benchmark.metrics` scores both as a fall
at that time. ``rollout(..., policy_errors="raise")`` lets the exception through.

:func:`rollout_vector` runs the episodes of several (scenario, seed) pairs at once: a
policy over copies (``exo_gym.controllers.make_vector``) on the vector env
(``gym.make_vec("ExoFault-v0", num_envs=n, scenario=[...])``), recorded by a
:class:`~exo_gym.benchmark.record.BatchRecorder`. Copy ``i``'s record is the one
:func:`rollout` gives for its scenario and seed, column for column and bit for bit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from exo_gym.benchmark.record import BatchRecorder, EpisodeRecord, Recorder
from exo_gym.controllers.protocol import Policy, VectorPolicy
from exo_gym.joints import JOINT_NAMES

FaultOnset = tuple[str, float, str, str]
"""``(joint, onset_s, channel, type)`` of one scheduled fault."""


def fault_onsets(env: Any) -> list[FaultOnset]:
    """Scheduled faults of an env's current episode, sorted by onset.

    Parameters
    ----------
    env : gymnasium.Env
        A (possibly wrapped) env; read after ``reset``.

    Returns
    -------
    list of (joint, onset_s, channel, type)
        Empty when the env has no ``fault_engine`` (a fault-free env).
    """
    engine = getattr(env.unwrapped, "fault_engine", None)
    onsets = getattr(engine, "fault_onsets", None) if engine is not None else None
    if not onsets:
        return []
    out = [(str(j), float(t), str(c), str(k)) for j, t, c, k in onsets]
    return sorted(out, key=lambda o: o[1])


def _capacity(env: Any) -> int:
    """Expected episode length (steps), so the recorder never reallocates."""
    spec = getattr(env, "spec", None)
    steps = getattr(spec, "max_episode_steps", None)
    if steps:
        return int(steps) + 1
    unwrapped = env.unwrapped
    duration = getattr(unwrapped, "duration", None)
    dt = getattr(unwrapped, "dt", None)
    if duration and dt:
        return math.ceil(float(duration) / float(dt)) + 2
    return 1024


def _scenario_name(env: Any) -> str:
    scenario = getattr(env.unwrapped, "scenario", None)
    return str(getattr(scenario, "name", scenario if scenario is not None else ""))


def rollout(
    policy: Policy,
    env: Any,
    seed: int,
    record_diagnostics: bool = True,
    *,
    meta: Mapping[str, Any] | None = None,
    policy_errors: str = "record",
) -> EpisodeRecord:
    """Run one episode and record every step.

    Parameters
    ----------
    policy : Policy
        :class:`exo_gym.controllers.protocol.Policy`: ``reset(seed)``, ``predict(obs,
        state, episode_start, deterministic) -> (action, state)``, ``diagnostics() ->
        dict``; optionally ``observe_info(info)`` and ``uses_ground_truth``.
    env : gymnasium.Env
        An ``ExoFault-v0``-compatible env (see the ``info`` contract).
    seed : int
        Seed for ``env.reset`` and ``policy.reset``; same seed, same record.
    record_diagnostics : bool, default True
        Record ``policy.diagnostics()`` each step (needed for the FDI metrics).
    meta : mapping, optional
        Extra metadata (``policy``, ``label``, ``scenario``...) merged into the record's.
    policy_errors : {"record", "raise"}, default "record"
        What an exception of the policy mid-episode (in ``predict``, ``diagnostics`` or
        ``observe_info``, or a non-finite action the env refuses) does: end the episode
        and record it as failed (``meta["policy_error"]``), or propagate. Errors in
        ``reset`` and in the env always propagate.

    Returns
    -------
    EpisodeRecord
        Columns of shape ``(n_steps, ...)``; metadata with ``dt`` (s), ``fault_onsets``,
        ``joint_names``, ``seed``, ``uses_ground_truth``, ``terminated``, ``diverged``
        (bool), ``policy_error`` (str, ``""`` if none) and ``body_weight_n`` (N, the
        env's ``body_weight_n`` after reset; None if it has none).
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    if policy_errors not in ("record", "raise"):
        raise ValueError(f"policy_errors must be 'record' or 'raise', got {policy_errors!r}")
    catch = policy_errors == "record"
    seed = int(seed)
    start = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    onsets = fault_onsets(env)
    unwrapped = env.unwrapped
    weight = _body_weight(unwrapped)
    recorder = Recorder(_capacity(env))
    diagnostics = getattr(policy, "diagnostics", None) if record_diagnostics else None
    observe = getattr(policy, "observe_info", None)
    state = None
    episode_start = np.ones(1, dtype=bool)
    error = ""
    terminated = False
    while True:
        try:
            action, state = policy.predict(
                obs, state=state, episode_start=episode_start, deterministic=True
            )
            episode_start = np.zeros(1, dtype=bool)
            diag = diagnostics() if diagnostics is not None else None
        except Exception as exc:
            if not catch:
                raise
            error = _error_text(exc)
            break
        try:
            next_obs, reward, terminated, truncated, info = env.step(action)
        except ValueError as exc:
            # The env refuses a non-finite action (a policy that blew up); anything else
            # it raises is not the policy's failure.
            if not catch or _finite(action):
                raise
            error = f"non-finite action: {_error_text(exc)}"
            break
        observe_error = ""
        if observe is not None:
            try:
                observe(info)
            except Exception as exc:
                if not catch:
                    raise
                observe_error = _error_text(exc)
        recorder.add(obs, action, info, diag, float(reward))
        obs = next_obs
        if observe_error:
            error = observe_error
            break
        if terminated or truncated:
            break
    info_meta = _episode_meta(policy, unwrapped, _scenario_name(env), seed, onsets,
                              bool(terminated) or bool(error), time.perf_counter() - start,
                              meta)
    info_meta["policy_error"] = error
    info_meta["body_weight_n"] = weight
    return _with_failure(recorder.finish(info_meta))


def _body_weight(env: Any) -> float | None:
    """The episode's body weight (N) an env states (``body_weight_n``, read after
    ``reset``), None if it states none: the reference of the metrics' load share."""
    w = getattr(env, "body_weight_n", None)
    return float(w) if w is not None else None


def _error_text(exc: BaseException) -> str:
    """``"<ExceptionType>: <first line of the message>"`` of a policy's exception."""
    lines = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {lines[0] if lines else ''}".rstrip(": ")


def _finite(action: Any) -> bool:
    """Whether an action converts to finite numbers (False for NaN, inf or garbage)."""
    try:
        return bool(np.isfinite(np.asarray(action, dtype=np.float64)).all())
    except (TypeError, ValueError):
        return False


def _with_failure(record: EpisodeRecord) -> EpisodeRecord:
    """Set ``meta["diverged"]`` (any step with ``info["diverged"]``) and default
    ``meta["policy_error"]`` to ``""``: the same on the single and the batched path."""
    col = record.data.get("diverged")
    record.meta["diverged"] = bool(col.any()) if col is not None else False
    record.meta.setdefault("policy_error", "")
    return record


def _episode_meta(policy: Any, base: Any, scenario: str, seed: int, onsets: list[FaultOnset],
                  terminated: bool, wall_s: float,
                  extra: Mapping[str, Any] | None) -> dict[str, Any]:
    """A record's metadata (see :class:`EpisodeRecord`), ``extra`` merged last."""
    structure = getattr(base, "observation_structure", {})
    out: dict[str, Any] = {
        "policy": str(getattr(policy, "name", type(policy).__name__)),
        "scenario": scenario,
        "seed": seed,
        "dt": float(base.dt),
        "fault_onsets": onsets,
        "joint_names": tuple(JOINT_NAMES),
        "uses_ground_truth": bool(getattr(policy, "uses_ground_truth", False)),
        "observation_structure": {k: (s.start, s.stop) for k, s in structure.items()},
        "terminated": terminated,
        "wall_time_s": wall_s,
    }
    out.update(extra or {})
    return out


def rollout_vector(
    policy: VectorPolicy,
    venv: Any,
    seeds: Any,
    record_diagnostics: bool = True,
    *,
    metas: Any = None,
) -> list[EpisodeRecord]:
    """Run one episode per copy of a vector env and record every step of each.

    Parameters
    ----------
    policy : VectorPolicy
        A policy over the copies (:class:`exo_gym.controllers.protocol.VectorPolicy`):
        ``reset()``, ``predict(obs (n, n_obs), state,
        episode_start (n,)) -> (actions (n, 7), state)``; optionally ``diagnostics()``
        (values with a leading axis of copies), ``observe_info(batched info)`` (after
        each step), ``uses_ground_truth`` and ``diagnostics_none_as_nan`` (keys whose NaN
        stands for the single policy's ``None``).
    venv : gymnasium.vector.VectorEnv
        ``gym.make_vec("ExoFault-v0", num_envs=n, ...)`` (next-step autoreset).
    seeds : sequence of int, shape (n,)
        Copy ``i``'s episode seed (non-negative).
    record_diagnostics : bool, default True
        Record the policy's diagnostics each step.
    metas : sequence of mapping, optional
        Extra metadata of each copy's record (``policy``, ``label``, ``scenario``...).

    Returns
    -------
    list of EpisodeRecord
        Copy ``i``'s record equals ``rollout(single_policy, single_env, seeds[i])`` for
        copy ``i``'s scenario (a diverged copy included). Every copy's episode ends at its
        own termination or truncation; copies that end early are stepped on (autoreset)
        but not recorded.

    Raises
    ------
    Exception
        Whatever the policy over copies raises: its failure cannot be told apart by
        copy, so the episodes are to be run again one by one (:func:`rollout` records
        a policy's error per episode), as :func:`exo_gym.benchmark.sweep.run_job` does.
    """
    n = int(venv.num_envs)
    seeds = list(seeds)
    if len(seeds) != n:
        raise ValueError(f"seeds must hold num_envs={n} seeds, got {len(seeds)}")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
            raise ValueError(f"seeds must be non-negative ints, got {s!r}")
    seeds = [int(s) for s in seeds]
    metas = list(metas) if metas is not None else [{}] * n
    if len(metas) != n:
        raise ValueError(f"metas must hold num_envs={n} mappings, got {len(metas)}")
    start = time.perf_counter()
    obs, _ = venv.reset(seed=seeds)
    policy.reset()
    base = venv.unwrapped
    copies = list(getattr(base, "envs", ()))
    onsets = [fault_onsets(e) for e in copies] if copies else [[] for _ in range(n)]
    weights = [_body_weight(e.unwrapped) for e in copies] if copies else [None] * n
    steps = getattr(base, "_n_steps", None)
    capacity = int(np.max(steps)) + 1 if steps is not None else 1024
    recorder = BatchRecorder(n, capacity, getattr(policy, "diagnostics_none_as_nan", ()))
    diagnostics = getattr(policy, "diagnostics", None) if record_diagnostics else None
    observe = getattr(policy, "observe_info", None)
    lengths = np.zeros(n, dtype=np.int64)
    terminated_at = np.zeros(n, dtype=bool)
    running = np.ones(n, dtype=bool)
    starts = np.zeros(n, dtype=bool)
    ended = np.zeros(n, dtype=bool)
    k = 0
    while running.any():
        action, _ = policy.predict(obs, episode_start=starts, deterministic=True)
        diag = diagnostics() if diagnostics is not None else None
        next_obs, reward, terminated, truncated, info = venv.step(action)
        if observe is not None:
            observe(info)
        recorder.add(obs, action, info, diag, reward)
        k += 1
        done = (terminated | truncated) & running
        lengths[done] = k
        terminated_at |= terminated & running
        running &= ~done
        starts, ended = ended, terminated | truncated
        obs = next_obs
    wall = (time.perf_counter() - start) / n
    out_metas = []
    for i in range(n):
        scenario = copies[i].scenario if copies else getattr(base, "scenario", "")
        out_metas.append(_episode_meta(policy, base, str(getattr(scenario, "name", scenario)),
                                       seeds[i], onsets[i], bool(terminated_at[i]), wall,
                                       metas[i]))
        out_metas[-1]["body_weight_n"] = weights[i]
    return [_with_failure(r) for r in recorder.finish(lengths, out_metas)]
