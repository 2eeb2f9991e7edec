"""Parametric plant uncertainty: segment and friction multipliers drawn at reset.

The simulated plant is built from the nominal body model times these multipliers; the
controllers' nominal model is never touched. Every multiplier is
``1 + f * u`` with ``u ~ U(-1, 1)``, i.e. uniform on ``[1 - f, 1 + f]``, drawn in a
fixed order (mass, inertia, CoM for each segment of
:data:`~exo_gym.model.anthropometry.SEGMENTS`, then friction for each joint of
:data:`~exo_gym.joints.JOINT_NAMES`). The same number of variates is drawn whatever
the fractions, so a seed gives the same downstream random stream with and without
uncertainty, and zero fractions give exactly the identity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from exo_gym.faults.scenario import UncertaintySpec
from exo_gym.joints import JOINT_NAMES, N_JOINTS
from exo_gym.model.anthropometry import SEGMENTS, BodyModel

N_VARIATES = 3 * len(SEGMENTS) + N_JOINTS
"""Uniform variates consumed by one :func:`sample_uncertainty` call."""


@dataclass(frozen=True)
class PlantPerturbation:
    """Multipliers (dimensionless) applied to the plant, never to the nominal model.

    Attributes
    ----------
    mass, inertia, com : dict of str to float
        Per segment (keys :data:`~exo_gym.model.anthropometry.SEGMENTS`): mass, moment
        of inertia about the CoM, and CoM distance from the proximal joint.
    friction : tuple of float
        Per joint (canonical order, 7): multiplier of joint friction (viscous and
        Coulomb alike).
    """

    mass: dict[str, float]
    inertia: dict[str, float]
    com: dict[str, float]
    friction: tuple[float, ...]

    @classmethod
    def identity(cls) -> PlantPerturbation:
        """All multipliers 1.0."""
        ones = {s: 1.0 for s in SEGMENTS}
        return cls(dict(ones), dict(ones), dict(ones), (1.0,) * N_JOINTS)

    @property
    def friction_array(self) -> np.ndarray:
        """Friction multipliers as an array, shape (7,)."""
        return np.array(self.friction, dtype=float)

    @property
    def is_identity(self) -> bool:
        """True when every multiplier is exactly 1.0."""
        vals = [*self.mass.values(), *self.inertia.values(), *self.com.values(), *self.friction]
        return all(x == 1.0 for x in vals)

    def apply(self, body: BodyModel) -> BodyModel:
        """The perturbed copy of ``body`` (``body`` itself is unchanged).

        Parameters
        ----------
        body : BodyModel
            Nominal segment parameters.

        Returns
        -------
        BodyModel
            Segment masses, inertias and CoM distances multiplied. Friction is not
            part of the body model: the plant builder scales its joint friction by
            :attr:`friction`.
        """
        out = body
        for name in SEGMENTS:
            out = out.scaled(name, mass=self.mass[name], inertia=self.inertia[name],
                             com=self.com[name])
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for logging: friction keyed by joint name."""
        return {"mass": dict(self.mass), "inertia": dict(self.inertia), "com": dict(self.com),
                "friction": dict(zip(JOINT_NAMES, self.friction, strict=True))}


def sample_uncertainty(spec: UncertaintySpec, rng: np.random.Generator) -> PlantPerturbation:
    """Draw the plant multipliers for one episode.

    Parameters
    ----------
    spec : UncertaintySpec
        Fractions f (each in [0, 0.5]).
    rng : numpy.random.Generator
        Source of randomness; exactly :data:`N_VARIATES` uniforms are drawn.

    Returns
    -------
    PlantPerturbation
        Multipliers uniform on ``[1 - f, 1 + f]``.
    """
    for k in ("mass", "inertia", "com", "friction"):
        f = getattr(spec, k)
        if not 0.0 <= f <= 0.5:
            raise ValueError(f"uncertainty.{k} must be in [0, 0.5], got {f}")
    u = rng.uniform(-1.0, 1.0, size=N_VARIATES)
    n = len(SEGMENTS)
    seg = u[: 3 * n].reshape(n, 3)

    def mult(f: float, x: float) -> float:
        # f == 0 must give exactly 1.0, not 1.0 + 0.0 * x (same thing, stated for clarity).
        return 1.0 if f == 0.0 else float(1.0 + f * x)

    return PlantPerturbation(
        mass={s: mult(spec.mass, seg[i, 0]) for i, s in enumerate(SEGMENTS)},
        inertia={s: mult(spec.inertia, seg[i, 1]) for i, s in enumerate(SEGMENTS)},
        com={s: mult(spec.com, seg[i, 2]) for i, s in enumerate(SEGMENTS)},
        friction=tuple(mult(spec.friction, x) for x in u[3 * n:]),
    )
