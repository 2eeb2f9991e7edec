"""The benchmark harness: runner, metrics, sweeps (local processes, Ray), store, leaderboard.

Names are imported lazily so that ``exo-gym --help`` stays fast:

* :func:`rollout` -> :class:`EpisodeRecord` (``exo_gym.benchmark.runner``, ``.record``)
* :func:`compute_metrics`, :data:`METRIC_NAMES`, :data:`DIRECTION` (``.metrics``)
* :class:`PolicySpec`, :class:`EpisodeKey` (``.spec``); :func:`run_episode` (``.episode``)
* :func:`run_sweep` (``.sweep``); :func:`load_results` (``.store``)
* :func:`summarize`, :func:`write_leaderboard` (``.leaderboard``)
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    "rollout": "runner",
    "fault_onsets": "runner",
    "EpisodeRecord": "record",
    "Recorder": "record",
    "compute_metrics": "metrics",
    "METRIC_NAMES": "metrics",
    "DIRECTION": "metrics",
    "PolicySpec": "spec",
    "EpisodeKey": "spec",
    "code_version": "spec",
    "run_episode": "episode",
    "make_policy": "episode",
    "run_sweep": "sweep",
    "load_results": "store",
    "ResultStore": "store",
    "summarize": "leaderboard",
    "write_leaderboard": "leaderboard",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"exo_gym.benchmark.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'exo_gym.benchmark' has no attribute {name!r}")
