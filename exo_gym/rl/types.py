"""Protocols and type aliases shared by exo_gym's reinforcement-learning code.

A *policy* here is anything the benchmark runner can drive (the stable-baselines3
``predict`` shape); an *algorithm* is one of the stable-baselines3 classes named in
:data:`ALGORITHMS`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

ALGORITHMS: tuple[str, ...] = ("ppo", "sac", "td3")
"""Algorithm names accepted by the training script (lower case)."""

OFF_POLICY: frozenset[str] = frozenset({"sac", "td3"})
"""Algorithms with a replay buffer."""


@runtime_checkable
class Policy(Protocol):
    """What the benchmark runner calls on a policy (see ``exo_gym.benchmark.runner``)."""

    name: str
    uses_ground_truth: bool

    def reset(self, seed: int | None = None) -> None:
        """Clear every internal state before an episode."""

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Joint torques (N m, shape (7,)) for one observation."""
        ...

    def diagnostics(self) -> dict[str, Any]:
        """Internal signals of the last step."""
        ...

    def observe_info(self, info: dict[str, Any]) -> None:
        """Ground truth after a step (ignored by honest policies)."""


def algorithm_class(algo: str) -> Any:
    """The stable-baselines3 class for an algorithm name.

    Parameters
    ----------
    algo : str
        One of :data:`ALGORITHMS` (case-insensitive).

    Raises
    ------
    ValueError
        For any other name.
    """
    key = str(algo).lower()
    if key not in ALGORITHMS:
        raise ValueError(f"algo must be one of {', '.join(ALGORITHMS)}, got {algo!r}")
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[key]
