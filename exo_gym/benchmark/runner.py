"""The episode runner: one policy, one env, one seed -> an :class:`EpisodeRecord`.

Every policy (model-based controller, oracle, SB3 agent) goes through the same loop, in
the stable-baselines3 calling convention::

    obs = env.reset(seed); policy.reset(seed)
    loop: action = policy.predict(obs); diag = policy.diagnostics()
          obs', info = env.step(action); policy.observe_info(info); record(obs, action, info, diag)

``observe_info`` is how an oracle (``uses_ground_truth = True``) receives ground truth;
it is a no-op for every honest policy, and the record says which kind ran.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from exo_gym.benchmark.record import EpisodeRecord, Recorder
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
    policy: Any,
    env: Any,
    seed: int,
    record_diagnostics: bool = True,
    *,
    meta: Mapping[str, Any] | None = None,
) -> EpisodeRecord:
    """Run one episode and record every step.

    Parameters
    ----------
    policy : object
        ``reset(seed)``, ``predict(obs, state, episode_start, deterministic) -> (action,
        state)``; optionally ``diagnostics() -> dict``, ``observe_info(info)`` and
        ``uses_ground_truth``.
    env : gymnasium.Env
        An ``ExoFault-v0``-compatible env (see the ``info`` contract).
    seed : int
        Seed for ``env.reset`` and ``policy.reset``; same seed, same record.
    record_diagnostics : bool, default True
        Record ``policy.diagnostics()`` each step (needed for the FDI metrics).
    meta : mapping, optional
        Extra metadata (``policy``, ``label``, ``scenario``...) merged into the record's.

    Returns
    -------
    EpisodeRecord
        Columns of shape ``(n_steps, ...)``; metadata with ``dt`` (s), ``fault_onsets``,
        ``joint_names``, ``seed`` and ``uses_ground_truth``.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    seed = int(seed)
    start = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    onsets = fault_onsets(env)
    unwrapped = env.unwrapped
    recorder = Recorder(_capacity(env))
    diagnostics = getattr(policy, "diagnostics", None) if record_diagnostics else None
    observe = getattr(policy, "observe_info", None)
    state = None
    episode_start = np.ones(1, dtype=bool)
    while True:
        action, state = policy.predict(
            obs, state=state, episode_start=episode_start, deterministic=True
        )
        episode_start = np.zeros(1, dtype=bool)
        diag = diagnostics() if diagnostics is not None else None
        next_obs, reward, terminated, truncated, info = env.step(action)
        if observe is not None:
            observe(info)
        recorder.add(obs, action, info, diag, float(reward))
        obs = next_obs
        if terminated or truncated:
            break
    structure = getattr(unwrapped, "observation_structure", {})
    info_meta: dict[str, Any] = {
        "policy": str(getattr(policy, "name", type(policy).__name__)),
        "scenario": _scenario_name(env),
        "seed": seed,
        "dt": float(unwrapped.dt),
        "fault_onsets": onsets,
        "joint_names": tuple(JOINT_NAMES),
        "uses_ground_truth": bool(getattr(policy, "uses_ground_truth", False)),
        "observation_structure": {k: (s.start, s.stop) for k, s in structure.items()},
        "terminated": bool(terminated),
        "wall_time_s": time.perf_counter() - start,
    }
    info_meta.update(meta or {})
    return recorder.finish(info_meta)
