"""The policy protocol: what the benchmark harness, the commands and the tuner call.

Every policy evaluated by exo_gym, whether a built-in controller, a user's controller or a
trained agent, is an object with this shape (the stable-baselines3 ``predict``
signature, so a loaded SB3 model fits as well)::

    obs, info = env.reset(seed=s); policy.reset(seed=s)
    while not done:
        action, state = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        policy.observe_info(info)      # optional: only oracles act on ground truth
        record(policy.diagnostics())   # a flat dict of floats / arrays, may be empty

A policy may also have a *form over copies*: the same law over the ``n`` copies of
``gym.make_vec("ExoFault-v0", num_envs=n)``, whose ``predict`` maps ``(n, n_obs)``
observations to ``(n, 7)`` torques and whose ``reset(seed=None, mask=None)`` resets the
copies where ``mask`` is True. Registered with a ``vector_factory``
(:func:`exo_gym.controllers.register`), the sweeps run such a policy's episodes together.
Row ``i`` of the form over copies must give the single policy's bits for copy ``i``: the
stored results do not depend on the batch size.

See ``docs/custom_controller.md`` for a worked example.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """One policy for one env.

    Attributes
    ----------
    name : str
        Short name; the leaderboard label of the policy unless the spec gives one (a
        class attribute or an instance attribute).
    """

    @property
    def name(self) -> str:
        """Short name of the policy."""

    def reset(self, seed: int | None = None) -> None:
        """Clear the policy's state at the start of an episode (same seed as the env)."""

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Torque command for one observation.

        Parameters
        ----------
        obs : ndarray, shape (39,) or (38,)
            The env's observation (``env.unwrapped.observation_structure``).
        state, episode_start
            SB3's recurrent-state arguments (unused by memoryless policies).
        deterministic : bool
            SB3's flag; controllers are deterministic.

        Returns
        -------
        action : ndarray, shape (7,)
            Joint torques, N m.
        state : Any
            Recurrent state (None for most policies).
        """

    def diagnostics(self) -> dict[str, Any]:
        """Internal signals of the last step (recorded as ``diag.<key>``; may be empty)."""


@runtime_checkable
class VectorPolicy(Protocol):
    """A policy's form over the ``n`` copies of a vector env (see the module docstring)."""

    @property
    def name(self) -> str:
        """Short name of the policy."""

    def reset(self, seed: int | None = None, mask: np.ndarray | None = None) -> None:
        """Reset every copy, or the copies where ``mask`` (shape (n,), bool) is True."""

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Torques ``(n, 7)`` (N m) for observations ``(n, 39)`` (``(n, 38)`` with
        ``heel_strike="clock"``)."""

    def diagnostics(self) -> dict[str, Any]:
        """Internal signals of the last step, each with a leading axis of length ``n``."""


def observe_info(policy: Any, info: Any) -> None:
    """Hand ``info`` to a policy that reads it (its optional ``observe_info``)."""
    hook = getattr(policy, "observe_info", None)
    if hook is not None:
        hook(info)


def check_policy(policy: Any, where: str) -> None:
    """Raise TypeError unless ``policy`` has ``reset``, ``predict`` and ``diagnostics``.

    Parameters
    ----------
    policy : object
        What a factory returned.
    where : str
        The factory's name, for the message.
    """
    missing = [m for m in ("reset", "predict", "diagnostics")
               if not callable(getattr(policy, m, None))]
    if missing:
        raise TypeError(f"policy {where!r} returned a {type(policy).__name__} without "
                        f"{', '.join(missing)} (see exo_gym.controllers.protocol)")


__all__ = ["Policy", "VectorPolicy", "check_policy", "observe_info"]
