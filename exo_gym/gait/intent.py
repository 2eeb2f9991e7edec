"""The wearer's intended gait: the reference with stride-to-stride variability.

Stride ``i`` gets its own duration ``T_i = T (1 + cv_T e_i)`` and amplitude
``a_i = 1 + cv_a n_i`` (e, n standard normals clipped to +-3, two draws per stride in
stride order from the generator passed in, so a seed fixes every stride whatever the
query pattern). The intent is ``q_h = m + a(t) (q_ref(phi(t)) - m)`` with ``m`` the
reference's stride-mean posture. To keep q_h C2 across stride boundaries, the stride
counter ``Phi(t)`` (phase = Phi mod 1) is a quintic Hermite between heel strikes with
rates ``(1/T_{i-1} + 1/T_i) / 2`` and zero curvature at them, and ``a`` moves from
``a_i`` to ``a_{i+1}`` along a smootherstep over stride ``i``. With both cv zero the
reference is returned untouched.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from exo_gym.faults.ranges import AMPLITUDE_CV_MAX, STRIDE_TIME_CV_MAX
from exo_gym.gait.reference import GaitReference

CLIP_SIGMA = 3.0


def _check_cv(name: str, value: float, hi: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and 0.0 <= v <= hi):
        raise ValueError(f"{name} must be in [0, {hi}], got {value!r}")
    return v


class HumanIntent:
    """Intended joint trajectories of the wearer.

    Parameters
    ----------
    reference : GaitReference
        The gait the wearer intends.
    rng : numpy.random.Generator
        Source of the per-stride draws.
    stride_time_cv : float
        Coefficient of variation of the stride time, 0-0.1.
    amplitude_cv : float
        Coefficient of variation of the excursion about the mean posture, 0-0.2.
    """

    def __init__(self, reference: GaitReference, rng: np.random.Generator,
                 stride_time_cv: float = 0.0, amplitude_cv: float = 0.0) -> None:
        if not isinstance(reference, GaitReference):
            raise ValueError(f"reference must be a GaitReference, got {type(reference).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.reference = reference
        self.rng = rng
        self.stride_time_cv = _check_cv("stride_time_cv", stride_time_cv, STRIDE_TIME_CV_MAX)
        self.amplitude_cv = _check_cv("amplitude_cv", amplitude_cv, AMPLITUDE_CV_MAX)
        self.exact = self.stride_time_cv == 0.0 and self.amplitude_cv == 0.0
        T = reference.stride_time_s
        q, _, _ = reference.evaluate_many(np.arange(1000) * (T / 1000))
        self.mean_posture = q.mean(axis=0)
        self._durations: list[float] = []
        self._amplitudes: list[float] = []
        self._starts: list[float] = [0.0]

    def _draw(self) -> None:
        e, n = np.clip(self.rng.standard_normal(2), -CLIP_SIGMA, CLIP_SIGMA)
        T = self.reference.stride_time_s
        self._durations.append(T * (1.0 + self.stride_time_cv * float(e)))
        self._amplitudes.append(1.0 + self.amplitude_cv * float(n))
        self._starts.append(self._starts[-1] + self._durations[-1])

    def _stride(self, t: float) -> int:
        # Strides 0..i+1 must exist: stride i and the next one's knot values.
        while self._starts[-1] <= t:
            self._draw()
        i = bisect.bisect_right(self._starts, t) - 1
        while len(self._durations) < i + 2:
            self._draw()
        return i

    def _rate(self, i: int) -> float:
        # Phase rate at heel strike i (strides/s): mean of the two adjacent strides' rates.
        d = self._durations
        return 1.0 / d[0] if i == 0 else 0.5 * (1.0 / d[i - 1] + 1.0 / d[i])

    @property
    def strides(self) -> list[tuple[float, float, float]]:
        """Strides drawn so far: ``(start_s, duration_s, amplitude)`` each."""
        return list(zip(self._starts, self._durations, self._amplitudes, strict=False))

    def stride_counter(self, t: float) -> tuple[float, float, float]:
        """Stride counter ``Phi`` (strides) and its first two time derivatives at ``t`` (s)."""
        return self._counter(float(t))[1:]

    def _counter(self, t: float) -> tuple[int, float, float, float]:
        if not t >= 0.0:
            raise ValueError(f"t must be >= 0 s, got {t}")
        i = self._stride(t)
        h = self._durations[i]
        u = (t - self._starts[i]) / h
        m0, m1 = self._rate(i) * h, self._rate(i + 1) * h
        # Quintic Hermite on [0, 1]: p(0)=0, p(1)=1, p'(0)=m0, p'(1)=m1, p''(0)=p''(1)=0.
        u2, u3 = u * u, u * u * u
        h10 = u - 6 * u3 + 8 * u2 * u2 - 3 * u3 * u2
        h01 = 10 * u3 - 15 * u2 * u2 + 6 * u3 * u2
        h11 = -4 * u3 + 7 * u2 * u2 - 3 * u3 * u2
        d10 = 1 - 18 * u2 + 32 * u3 - 15 * u2 * u2
        d01 = 30 * u2 - 60 * u3 + 30 * u2 * u2
        d11 = -12 * u2 + 28 * u3 - 15 * u2 * u2
        s10 = -36 * u + 96 * u2 - 60 * u3
        s01 = 60 * u - 180 * u2 + 120 * u3
        s11 = -24 * u + 84 * u2 - 60 * u3
        p = m0 * h10 + h01 + m1 * h11
        dp = m0 * d10 + d01 + m1 * d11
        ddp = m0 * s10 + s01 + m1 * s11
        return i, i + p, dp / h, ddp / (h * h)

    def phase(self, t: float) -> float:
        """Intended gait phase in [0, 1) at ``t`` (s)."""
        if self.exact:
            return self.reference.phase(t)
        return self._counter(float(t))[1] % 1.0

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Intended q, q', q'' at ``t`` (s), like :meth:`GaitReference.evaluate`.

        Returns
        -------
        q_h, dq_h, ddq_h : ndarray, shape (7,)
            rad, rad/s, rad/s^2.
        """
        ref = self.reference
        if self.exact:
            return ref.evaluate(t)
        i, big, w, alpha = self._counter(float(t))
        T = ref.stride_time_s
        q, dq, ddq = ref.evaluate((big % 1.0) * T)
        x = min(max(big - i, 0.0), 1.0)
        s = x**3 * (10.0 - 15.0 * x + 6.0 * x * x)  # smootherstep
        ds = 30.0 * x * x * (1.0 - x) ** 2
        dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
        a0, a1 = self._amplitudes[i], self._amplitudes[i + 1]
        a, a_p, a_pp = a0 + (a1 - a0) * s, (a1 - a0) * ds, (a1 - a0) * dds
        da = a_p * w
        dda = a_pp * w * w + a_p * alpha
        # Chain rule with r = q_ref - mean, r' = T dq_ref, r'' = T^2 ddq_ref (per stride):
        # q_h = m + a r;  q_h' = a' r + a w r';  q_h'' = a'' r + (2 a' w + a alpha) r' + a w^2 r''.
        wt = w * T
        mix = np.array([[a, 0.0, 0.0],
                        [da, a * wt, 0.0],
                        [dda, (2.0 * da * w + a * alpha) * T, a * wt * wt]])
        out = mix @ np.vstack((q - self.mean_posture, dq, ddq))
        q_h, dq_h, ddq_h = out[0] + self.mean_posture, out[1], out[2]
        return q_h, dq_h, ddq_h
