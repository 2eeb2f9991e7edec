"""Reinforcement-learning baselines for exo_gym: wrappers, training, and trained agents as policies.

* :func:`load_policy` (``agent_dir_or_zip, env``) -> :class:`AgentPolicy`, the harness's
  ``sb3:path`` policies (observation normalisation, agent-rate hold and residual
  controller included); :func:`load_policy_vector` the same agent over the copies of a
  vector env (:class:`AgentPolicyVector`, row by row the same bits).
* :mod:`exo_gym.rl.wrappers`: unit-action torque maps (pure and residual), the action
  hold, and domain randomisation over the ``tune`` suite.
* :func:`make_sb3_vec_env`: an SB3 ``VecEnv`` over the batched vector env (the wrappers
  in vector form; bit for bit a ``DummyVecEnv`` of single envs).
* :func:`exo_gym.rl.training.train`: resumable SB3 training (``baselines/train.py``),
  with the plateau stop rule of :mod:`exo_gym.rl.plateau`.
* :mod:`exo_gym.rl.features`: the AFTC's fault estimate and FDI flags as observations
  (``fault_features``).
* :mod:`exo_gym.rl.curves`: learning curves over training seeds; :mod:`exo_gym.rl.study`:
  the Optuna study; :mod:`exo_gym.rl.plan`: the training programme (``make rl``).
"""

from __future__ import annotations

from typing import Any

from exo_gym.rl.config import AgentSpec, RunConfig, parse_entry, read_hyperparams
from exo_gym.rl.policy import (
    AgentPolicy,
    AgentPolicyVector,
    ObsNormalizer,
    load_policy,
    load_policy_vector,
    read_agent,
)
from exo_gym.rl.types import ALGORITHMS, Policy
from exo_gym.rl.wrappers import (
    ActionHold,
    NormalizedTorque,
    ResidualController,
    TorqueMap,
    TuneSuiteEnv,
    check_disjoint,
    hold_steps,
    make_agent_env,
)

__all__ = [
    "ALGORITHMS", "ActionHold", "AgentPolicy", "AgentPolicyVector", "AgentSpec", "ExoSB3VecEnv",
    "NormalizedTorque", "ObsNormalizer", "Policy", "ResidualController", "RunConfig",
    "TorqueMap", "TuneSuiteEnv", "check_disjoint", "hold_steps", "load_policy",
    "load_policy_vector", "make_agent_env", "make_sb3_vec_env", "parse_entry", "read_agent",
    "read_hyperparams",
]

_LAZY = {"ExoSB3VecEnv", "make_sb3_vec_env"}  # import stable-baselines3 only when used


def __getattr__(name: str) -> Any:
    """``make_sb3_vec_env`` and ``ExoSB3VecEnv`` from :mod:`exo_gym.rl.vec_env`, on use."""
    if name in _LAZY:
        from exo_gym.rl import vec_env

        return getattr(vec_env, name)
    raise AttributeError(f"module 'exo_gym.rl' has no attribute {name!r}")
