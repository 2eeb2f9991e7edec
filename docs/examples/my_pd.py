"""A joint PD controller with gravity compensation, written against exo_gym's policy protocol.

    tau = kp (q_ref - q) + kd (dq_ref - dq) + h^(q, dq)

``h^`` is the nominal model's Coriolis, centrifugal and gravity torque of the chain
pinned at the stance foot (``env.unwrapped.nominal.dynamics``). The example of
``docs/custom_controller.md``: a policy for one env (:class:`PD`), its form over the
copies of a vector env (:class:`PDVector`) and two ways to declare what ``exo-gym tune``
searches (:class:`PDParams`, :data:`PD_BOUNDS`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exo_gym.controllers.params import ParamsBase, SearchDim, spec


@dataclass(frozen=True)
class PDParams(ParamsBase):
    """The PD's gains: documented, validated, with the tuner's search bounds."""

    kp: float = field(default=400.0, metadata=spec(
        unit="N m/rad", doc="joint stiffness", gt=0.0,
        search=SearchDim(100.0, 2000.0, log=True)))
    kd: float = field(default=40.0, metadata=spec(
        unit="N m s/rad", doc="joint damping", gt=0.0,
        search=SearchDim(5.0, 200.0, log=True)))


PD_BOUNDS = {"kp": (100.0, 2000.0, "log"), "kd": (5.0, 200.0, "log")}
"""The same search space as a plain mapping ``{name: (low, high, kind)}``."""


class PD:
    """The PD for one env (``reset``, ``predict``, ``diagnostics``, ``name``)."""

    name = "my_pd"

    def __init__(self, env: Any, params: PDParams) -> None:
        base = env.unwrapped
        self.params = params
        self.nominal = base.nominal
        self.obs_slices = base.observation_structure
        self.error = np.zeros(7)

    def reset(self, seed: int | None = None) -> None:
        """Start of an episode: the PD has no state to clear but its last error."""
        self.error = np.zeros(7)

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Torques (N m, shape (7,)) for one observation (shape (39,))."""
        s = self.obs_slices
        q, dq = obs[s["q"]], obs[s["dq"]]
        stance = "right" if obs[s["stance"]][0] > 0.5 else "left"
        _, h = self.nominal.dynamics(q, dq, stance)
        self.error = obs[s["q_ref"]] - q
        tau = self.params.kp * self.error + self.params.kd * (obs[s["dq_ref"]] - dq) + h
        return tau, None

    def diagnostics(self) -> dict[str, Any]:
        """Recorded as ``diag.error``: the tracking error (rad, shape (7,))."""
        return {"error": self.error.copy()}


class PDVector:
    """The same law over the ``n`` copies of ``gym.make_vec("ExoFault-v0", num_envs=n)``.

    Row ``i`` gives the bits of :class:`PD` on copy ``i``: the same element-wise
    arithmetic, and ``nominal.dynamics_many`` gives row by row the bits of ``dynamics``.
    """

    name = "my_pd"

    def __init__(self, venv: Any, params: PDParams) -> None:
        base = venv.unwrapped
        self.params = params
        self.nominal = base.nominal
        self.obs_slices = base.observation_structure
        self.error = np.zeros((venv.num_envs, 7))

    def reset(self, seed: int | None = None, mask: np.ndarray | None = None) -> None:
        """Reset every copy, or the copies where ``mask`` is True."""
        if mask is None:
            self.error[:] = 0.0
        else:
            self.error[np.asarray(mask, dtype=bool)] = 0.0

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Torques (N m, shape (n, 7)) for observations of shape (n, 39)."""
        if episode_start is not None and np.any(episode_start):
            self.reset(mask=episode_start)
        s = self.obs_slices
        q, dq = obs[:, s["q"]], obs[:, s["dq"]]
        stance = np.where(obs[:, s["stance"]][:, 0] > 0.5, "right", "left")
        _, h = self.nominal.dynamics_many(q, dq, list(stance))
        self.error = obs[:, s["q_ref"]] - q
        tau = self.params.kp * self.error + self.params.kd * (obs[:, s["dq_ref"]] - dq) + h
        return tau, None

    def diagnostics(self) -> dict[str, Any]:
        """``error`` of every copy (rad, shape (n, 7))."""
        return {"error": self.error.copy()}


def make_pd(env: Any, **params: Any) -> PD:
    """Factory: ``exo-gym bench --policy docs/examples/my_pd.py:make_pd?kp=800``."""
    return PD(env, PDParams.from_mapping(params))


def make_pd_vector(venv: Any, **params: Any) -> PDVector:
    """The factory of the form over copies (same parameters)."""
    return PDVector(venv, PDParams.from_mapping(params))


# What the harness and the commands read from the factory: its form over copies and
# its search space (a ParamsBase subclass; PD_BOUNDS would do as well).
make_pd.vector_factory = make_pd_vector  # type: ignore[attr-defined]
make_pd.search_space = PDParams  # type: ignore[attr-defined]
