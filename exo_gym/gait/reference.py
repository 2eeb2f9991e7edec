"""The gait reference q_d(t), q_d'(t), q_d''(t): smooth, periodic, flat-foot consistent.

Construction (details in :mod:`exo_gym.gait.closure`): pelvis pitch, hips and knees from
the normative adult data, with small optimised corrections that make the pinned chain
close (the swing foot lands flat on the ground at phase 0.5); stance ankle from the flat
foot; swing ankle normative, blended to flat after lift-off and before landing. The left
leg is the right leg half a stride later. Zero angles = standing upright.

Phase ``(t / stride_time) mod 1``, 0 = right heel strike; the right foot is the stance
foot for phase in ``[0, 0.5)``, the left for ``[0.5, 1)``.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from exo_gym.gait.closure import FALL, RISE, Closure, solve_closure, window
from exo_gym.gait.normative import MAX_HARMONICS, fourier_basis, pad
from exo_gym.gait.waist import WaistProfile
from exo_gym.joints import JOINT_INDEX, SIDES, Side, leg_indices
from exo_gym.model.anthropometry import BodyModel

DOUBLE_SUPPORT = 0.1
"""Length of each double-support window after a heel strike (fraction of a stride)."""
STRIDE_TIME_RANGE_S = (0.6, 2.5)
HARMONICS_RANGE = (3, MAX_HARMONICS)


def geometry_ratios(body: BodyModel) -> tuple[float, float, float, float]:
    """``(thigh, ankle_height, heel, toe)`` over the leg length, the closure's cache key."""
    leg = body.thigh_m + body.shank_m
    return tuple(round(v / leg, 12) for v in (body.thigh_m, body.ankle_height_m,  # type: ignore[return-value]
                                              body.heel_m, body.toe_m))


def _derivative_rows(coef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of the first and second phase derivatives of Fourier series (rows)."""
    k = np.arange(1, (coef.shape[-1] - 1) // 2 + 1)
    w = 2.0 * np.pi * k
    d1, d2 = np.zeros_like(coef), np.zeros_like(coef)
    a, b = coef[..., 1::2], coef[..., 2::2]
    d1[..., 1::2], d1[..., 2::2] = w * b, -w * a
    d2[..., 1::2], d2[..., 2::2] = -(w**2) * a, -(w**2) * b
    return d1, d2


def _window_scalar(phi: float) -> tuple[float, float, float]:
    """:func:`exo_gym.gait.closure.window` for one phase in [0, 1), in plain floats."""
    s = phi - 0.5
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s < RISE:
        x, scale, sign = s / RISE, RISE, 1.0
    else:
        x, scale, sign = min((0.5 - s) / FALL, 1.0), FALL, -1.0
    x = max(x, 0.0)
    w = x**3 * (10.0 - 15.0 * x + 6.0 * x * x)
    dw = sign * 30.0 * x * x * (1.0 - x) ** 2 / scale
    ddw = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / scale**2
    return w, dw, ddw


class GaitReference:
    """Desired joint trajectories of the 7 joints for level walking.

    Parameters
    ----------
    body : BodyModel
        Segment lengths (the construction depends on their ratios only; cached).
    stride_time_s : float
        Stride (two steps) duration (s), 0.6-2.5; default 1.1.
    waist : WaistProfile, optional
        Waist profile; default ``WaistProfile.default()``.
    harmonics : int
        Harmonics of the normative Fourier fit, 3-12; default 6.

    Raises
    ------
    ValueError
        On a parameter outside its range (named in the message).
    """

    def __init__(self, body: BodyModel, stride_time_s: float = 1.1,
                 waist: WaistProfile | None = None, harmonics: int = 6) -> None:
        if not isinstance(body, BodyModel):
            raise ValueError(f"body must be a BodyModel, got {type(body).__name__}")
        try:
            stride = float(stride_time_s)
        except (TypeError, ValueError):
            raise ValueError(f"stride_time_s must be a number, got {stride_time_s!r}") from None
        lo, hi = STRIDE_TIME_RANGE_S
        if not (math.isfinite(stride) and lo <= stride <= hi):
            raise ValueError(f"stride_time_s must be in [{lo}, {hi}] s, got {stride_time_s!r}")
        if (isinstance(harmonics, bool) or not isinstance(harmonics, int | np.integer)
                or not HARMONICS_RANGE[0] <= harmonics <= HARMONICS_RANGE[1]):
            raise ValueError(f"harmonics must be an integer in {list(HARMONICS_RANGE)}, "
                             f"got {harmonics!r}")
        if waist is not None and not isinstance(waist, WaistProfile):
            raise ValueError(f"waist must be a WaistProfile or None, got {type(waist).__name__}")
        self.body = body
        self.stride_time_s = stride
        self.harmonics = int(harmonics)
        self.waist = waist if waist is not None else WaistProfile.default()
        self.closure: Closure = solve_closure(geometry_ratios(body), self.harmonics)
        self._report: dict[str, Any] | None = None
        self._build()

    # -- precomputation ---------------------------------------------------------------
    def _build(self) -> None:
        c = self.closure
        kmax = max(self.harmonics, self.waist.harmonics)
        shank = c.shank
        flip = np.ones(2 * kmax + 1)
        flip[1::2] = flip[2::2] = (-1.0) ** np.arange(1, kmax + 1)  # half a stride later
        # Rows 0-6: the joints in canonical order, with the shank pitch S in the ankle slots
        # (the stance ankle); rows 7, 8: G = S - normative ankle of the right and left leg,
        # so that ankle = S - window * G.
        rows0 = np.zeros((9, 2 * kmax + 1))
        rows0[JOINT_INDEX["waist"]] = pad(self.waist.as_array(), kmax)
        for side, sign, g_row in (("right", 1.0, 7), ("left", flip, 8)):
            ih, ik, ia = leg_indices(side)  # type: ignore[arg-type]
            rows0[ih] = pad(c.hip, kmax) * sign
            rows0[ik] = pad(c.knee, kmax) * sign
            rows0[ia] = pad(shank, kmax) * sign
            rows0[g_row] = pad(shank - c.ankle_normative, kmax) * sign
        d1, d2 = _derivative_rows(rows0)
        T = self.stride_time_s
        self._rows = np.vstack([rows0, d1 / T, d2 / T**2])  # (27, 2 kmax + 1)
        self._jw = 2j * np.pi * np.arange(1, kmax + 1)
        self._kmax = kmax
        self._basis = np.empty(2 * kmax + 1)
        self._basis[0] = 1.0
        self._pelvis = pad(c.pelvis, kmax)
        self._ankle = (leg_indices("right")[2], leg_indices("left")[2])

    # -- phase and stance -------------------------------------------------------------
    def phase(self, t: float) -> float:
        """Gait phase in [0, 1) at time ``t`` (s); 0 = right heel strike."""
        p = (float(t) / self.stride_time_s) % 1.0
        return 0.0 if p >= 1.0 else p

    def stance(self, t: float) -> Side:
        """``"right"`` for phase in [0, 0.5), else ``"left"``."""
        return SIDES[0] if self.phase(t) < 0.5 else SIDES[1]

    def double_support(self, t: float) -> bool:
        """Whether ``t`` is in a double-support window, phase [0, 0.1) or [0.5, 0.6)."""
        return (self.phase(t) % 0.5) < DOUBLE_SUPPORT

    # -- evaluation ---------------------------------------------------------------------
    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference at one instant.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        q_d, dq_d, ddq_d : ndarray, shape (7,)
            rad, rad/s, rad/s^2 in canonical joint order.
        """
        T = self.stride_time_s
        phi = (float(t) / T) % 1.0
        e = np.exp(self._jw * phi)
        b = self._basis
        b[1::2] = e.real
        b[2::2] = e.imag
        v = self._rows @ b
        q, dq, ddq = v[0:7], v[9:16], v[18:25]  # views of a fresh array: safe to return
        for ia, g, p in ((self._ankle[0], 7, phi), (self._ankle[1], 8, (phi + 0.5) % 1.0)):
            if p <= 0.5:
                continue  # stance: the window is zero, ankle = shank pitch
            w, dw, ddw = _window_scalar(p)
            dw, ddw = dw / T, ddw / (T * T)
            g0, g1, g2 = v[g], v[g + 9], v[g + 18]
            q[ia] -= w * g0
            dq[ia] -= dw * g0 + w * g1
            ddq[ia] -= ddw * g0 + 2.0 * dw * g1 + w * g2
        return q, dq, ddq

    def evaluate_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference at many instants.

        Parameters
        ----------
        t : ndarray, shape (N,)
            Times (s).

        Returns
        -------
        q_d, dq_d, ddq_d : ndarray, shape (N, 7)
            rad, rad/s, rad/s^2.
        """
        phi = np.mod(np.atleast_1d(np.asarray(t, dtype=float)) / self.stride_time_s, 1.0)
        v = fourier_basis(phi, self._kmax) @ self._rows.T  # (N, 27)
        T = self.stride_time_s
        q, dq, ddq = v[:, 0:7].copy(), v[:, 9:16].copy(), v[:, 18:25].copy()
        for ia, g, shift in ((self._ankle[0], 7, 0.0), (self._ankle[1], 8, 0.5)):
            w, dw, ddw = window(phi + shift)
            dw, ddw = dw / T, ddw / T**2
            g0, g1, g2 = v[:, g], v[:, g + 9], v[:, g + 18]
            q[:, ia] -= w * g0
            dq[:, ia] -= dw * g0 + w * g1
            ddq[:, ia] -= ddw * g0 + 2.0 * dw * g1 + w * g2
        return q, dq, ddq

    def pelvis_pitch(self, t: np.ndarray | float) -> np.ndarray:
        """Designed pelvis pitch (rad) at time(s) ``t`` (s); shape of ``t``."""
        phi = np.asarray(t, dtype=float) / self.stride_time_s
        return (fourier_basis(phi.ravel(), self._kmax) @ self._pelvis).reshape(phi.shape)

    def report(self) -> dict[str, Any]:
        """Departures from the normative data, fit residuals and landing quality.

        Returns
        -------
        dict
            See :func:`exo_gym.gait.report.build_report`.
        """
        if self._report is None:
            from exo_gym.gait.report import build_report

            self._report = build_report(self)
        return copy.deepcopy(self._report)


__all__ = ["DOUBLE_SUPPORT", "GaitReference", "geometry_ratios"]
