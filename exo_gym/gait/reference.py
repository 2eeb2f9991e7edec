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
        # Rows: waist, then per leg hip, knee, shank pitch S, S - normative ankle (G).
        leg = np.stack([c.hip, c.knee, shank, shank - c.ankle_normative])
        leg = pad(leg, kmax)
        flip = np.ones(2 * kmax + 1)
        flip[1::2] = flip[2::2] = (-1.0) ** np.arange(1, kmax + 1)  # half a stride later
        rows0 = np.vstack([pad(self.waist.as_array(), kmax), leg, leg * flip])
        d1, d2 = _derivative_rows(rows0)
        T = self.stride_time_s
        self._rows = np.vstack([rows0, d1 / T, d2 / T**2])  # (27, 2 kmax + 1)
        self._jw = 2j * np.pi * np.arange(1, kmax + 1)
        self._kmax = kmax
        self._basis = np.empty(2 * kmax + 1)
        self._basis[0] = 1.0
        self._pelvis = pad(c.pelvis, kmax)
        self._idx = [JOINT_INDEX["waist"], *leg_indices("right"), *leg_indices("left")]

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
        phi = (float(t) / self.stride_time_s) % 1.0
        e = np.exp(self._jw * phi)
        b = self._basis
        b[1::2], b[2::2] = e.real, e.imag
        v = self._rows @ b
        T = self.stride_time_s
        wr, dwr, ddwr = _window_scalar(phi)
        wl, dwl, ddwl = _window_scalar((phi + 0.5) % 1.0)
        out = v.reshape(3, 9)
        q, dq, ddq = np.empty(7), np.empty(7), np.empty(7)
        order = self._idx
        q[order[:3]] = out[0, :3]
        q[order[4:6]] = out[0, 5:7]
        dq[order[:3]] = out[1, :3]
        dq[order[4:6]] = out[1, 5:7]
        ddq[order[:3]] = out[2, :3]
        ddq[order[4:6]] = out[2, 5:7]
        for col, ia, (w, dw, ddw) in ((3, order[3], (wr, dwr, ddwr)),
                                      (7, order[6], (wl, dwl, ddwl))):
            s0, s1, s2 = out[0, col], out[1, col], out[2, col]
            g0, g1, g2 = out[0, col + 1], out[1, col + 1], out[2, col + 1]
            dw, ddw = dw / T, ddw / (T * T)
            q[ia] = s0 - w * g0
            dq[ia] = s1 - (dw * g0 + w * g1)
            ddq[ia] = s2 - (ddw * g0 + 2.0 * dw * g1 + w * g2)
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
        out = v.reshape(-1, 3, 9)
        T = self.stride_time_s
        q, dq, ddq = (np.empty((phi.size, 7)) for _ in range(3))
        order = self._idx
        for dst, k in ((q, 0), (dq, 1), (ddq, 2)):
            dst[:, order[:3]] = out[:, k, :3]
            dst[:, order[4:6]] = out[:, k, 5:7]
        for col, ia, shift in ((3, order[3], 0.0), (7, order[6], 0.5)):
            w, dw, ddw = window(phi + shift)
            dw, ddw = dw / T, ddw / T**2
            s, g = out[:, :, col], out[:, :, col + 1]
            q[:, ia] = s[:, 0] - w * g[:, 0]
            dq[:, ia] = s[:, 1] - (dw * g[:, 0] + w * g[:, 1])
            ddq[:, ia] = s[:, 2] - (ddw * g[:, 0] + 2.0 * dw * g[:, 1] + w * g[:, 2])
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
