"""Waist (trunk relative to pelvis) reference: a small Fourier series in the gait phase.

The profile is a make-time parameter, tuned for ZMP margin by harmony search, so it is a
validated, frozen dataclass of a few numbers. ``WaistProfile.default()`` follows the
normative trunk flexion (pitch from vertical) minus the model's pelvis pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exo_gym.gait.normative import fourier_basis, fourier_eval, fourier_fit, normative_fit
from exo_gym.joints import RANGE_DEG

MAX_HARMONICS = 6
MAX_ABS_COEFFICIENT_RAD = 0.5
"""Bound on every coefficient (rad, about 29 deg)."""
DEFAULT_HARMONICS = 2


def _pelvis_pitch_coefficients() -> np.ndarray:
    # The model's pelvis pitch: even part of the normative tilt, mean removed (see closure).
    tilt = normative_fit(6).coefficients["pelvis_anterior_tilt"].copy()
    tilt[0] = 0.0
    for k in range(1, 7, 2):
        tilt[2 * k - 1: 2 * k + 1] = 0.0
    return tilt


@dataclass(frozen=True)
class WaistProfile:
    """Waist angle ``w(phi) = c0 + sum_k a_k cos(2 pi k phi) + b_k sin(2 pi k phi)``.

    Parameters
    ----------
    coefficients : tuple of float, optional
        ``(c0, a1, b1, ..., aK, bK)`` in rad, odd length 1 to ``2 * 6 + 1``, each at most
        :data:`MAX_ABS_COEFFICIENT_RAD` in magnitude, and with ``|c0| + sum_k
        hypot(a_k, b_k)`` inside the waist's joint range. ``None`` gives the default.

    Raises
    ------
    ValueError
        Naming ``coefficients`` and the rule it breaks.
    """

    coefficients: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        coef = self.coefficients
        if coef is None:
            coef = _default_coefficients(DEFAULT_HARMONICS)
        try:
            values = tuple(float(c) for c in coef)
        except (TypeError, ValueError):
            raise ValueError(f"coefficients must be a sequence of numbers, got {coef!r}") from None
        n = len(values)
        if n % 2 != 1 or not 1 <= n <= 2 * MAX_HARMONICS + 1:
            raise ValueError(
                f"coefficients must have odd length 1..{2 * MAX_HARMONICS + 1} "
                f"(mean, then cos/sin pairs), got length {n}")
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"coefficients must be finite, got {values}")
        worst = max(abs(v) for v in values)
        if worst > MAX_ABS_COEFFICIENT_RAD:
            raise ValueError(f"coefficients must each be within +-{MAX_ABS_COEFFICIENT_RAD} rad, "
                             f"got {worst:.3f}")
        amp = sum(math.hypot(values[2 * k - 1], values[2 * k]) for k in range(1, n // 2 + 1))
        lo, hi = (math.radians(v) for v in RANGE_DEG["waist"])
        if values[0] - amp < lo or values[0] + amp > hi:
            raise ValueError(
                f"coefficients reach [{math.degrees(values[0] - amp):.1f}, "
                f"{math.degrees(values[0] + amp):.1f}] deg; the waist range is "
                f"{RANGE_DEG['waist']} deg")
        object.__setattr__(self, "coefficients", values)

    @classmethod
    def default(cls, harmonics: int = DEFAULT_HARMONICS) -> WaistProfile:
        """Normative trunk flexion minus the model's pelvis pitch, fitted.

        Parameters
        ----------
        harmonics : int
            1 to 4 (the trunk data are five keypoints).

        Returns
        -------
        WaistProfile
        """
        if isinstance(harmonics, bool) or harmonics not in (1, 2, 3, 4):
            raise ValueError(f"harmonics must be 1, 2, 3 or 4, got {harmonics!r}")
        return cls(_default_coefficients(int(harmonics)))

    @property
    def n_params(self) -> int:
        """Number of coefficients."""
        return len(self.coefficients or ())

    @property
    def harmonics(self) -> int:
        """Number of harmonics ``K``."""
        return (self.n_params - 1) // 2

    def to_list(self) -> list[float]:
        """The coefficients (rad) as a plain list."""
        return list(self.coefficients or ())

    def as_array(self) -> np.ndarray:
        """The coefficients (rad), shape ``(2 K + 1,)``."""
        return np.array(self.coefficients, dtype=float)

    def evaluate(self, phase: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Waist angle and its phase derivatives.

        Parameters
        ----------
        phase : float or ndarray, shape (N,)
            Gait phase (period 1).

        Returns
        -------
        w, dw_dphase, d2w_dphase2 : ndarray, shape (N,)
            rad, rad per stride, rad per stride^2 (divide by the stride time (s) and its
            square for time derivatives).
        """
        c = self.as_array()
        return tuple(fourier_basis(phase, self.harmonics, k) @ c for k in range(3))  # type: ignore[return-value]


def _default_coefficients(harmonics: int) -> tuple[float, ...]:
    nf = normative_fit(6)
    grid = np.arange(200) / 200.0
    waist = fourier_eval(nf.trunk, grid) - fourier_eval(_pelvis_pitch_coefficients(), grid)
    return tuple(float(v) for v in fourier_fit(grid, waist, harmonics))
