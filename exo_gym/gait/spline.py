"""Periodic piecewise-quintic Hermite table: C2 curves that are cheap to evaluate at 1 kHz.

Knots ``phi_i = i / n`` (period 1) carry exact values, first and second derivatives of
every curve; each interval is the quintic matching them at both ends. The result is C2
everywhere, exact at the knots, and its error between knots is O(h^6) wherever the
underlying curve is smooth (every non-smooth point of the gait, the C2 joins at lift-off
and heel strike, is a knot).
"""

from __future__ import annotations

import numpy as np

from exo_gym.gait.pattern import hermite_coefficients


class HermiteTable:
    """Periodic C2 table of ``m`` curves.

    Parameters
    ----------
    values, d1, d2 : ndarray, shape (n, m)
        Values and first and second phase derivatives at ``phi_i = i / n``.
    """

    def __init__(self, values: np.ndarray, d1: np.ndarray, d2: np.ndarray) -> None:
        v, a, b = (np.asarray(x, dtype=float) for x in (values, d1, d2))
        n, m = v.shape
        h = 1.0 / n
        roll = [np.roll(x, -1, axis=0) for x in (v, a, b)]
        ends = np.stack([v, a, b, roll[0], roll[1], roll[2]], axis=-1)  # (n, m, 6)
        c = hermite_coefficients(ends, h)  # (n, m, 6) in u^0..u^5
        # Rows of value, d/dphi and d2/dphi2 in the same monomial basis of u, so one
        # product with (1, u, .., u^5) gives all three.
        dc = np.zeros_like(c)
        ddc = np.zeros_like(c)
        k = np.arange(1, 6)
        dc[..., :5] = c[..., 1:] * k / h
        ddc[..., :4] = c[..., 2:] * (k[1:] * k[:-1]) / h**2
        self.n, self.m = n, m
        self.rows = np.concatenate([c, dc, ddc], axis=1)  # (n, 3 m, 6)
        self._bind()

    def _bind(self) -> None:
        # Coefficient-major copy of the rows, (n, 6, 3 m): one interval's block is a
        # contiguous (6, 3 m) matrix for the product with the powers of u.
        self._cols = np.ascontiguousarray(self.rows.transpose(0, 2, 1))

    def rescale(self, first: float, second: float) -> None:
        """Divide the first- and second-derivative rows by ``first`` and ``second``.

        Turns phase derivatives into time derivatives (``first = T``, ``second = T^2``
        for a period of ``T`` seconds).
        """
        m = self.m
        self.rows[:, m:2 * m] /= first
        self.rows[:, 2 * m:] /= second
        self._bind()

    def evaluate(self, phase: float) -> np.ndarray:
        """Values, d1, d2 stacked, shape (3 m,), at one phase (any real); a new array."""
        x = (phase % 1.0) * self.n
        i = int(x)
        if i >= self.n:  # phase rounding just below 1
            i = self.n - 1
        u = x - i
        u2 = u * u
        # One product of the powers (1, u, .., u^5) with the interval's coefficient rows:
        # a single BLAS call costs less than Horner's ten small in-place numpy operations.
        return np.array((1.0, u, u2, u2 * u, u2 * u2, u2 * u2 * u)).dot(self._cols[i])

    def evaluate_many(self, phase: np.ndarray) -> np.ndarray:
        """Values, d1, d2 stacked, shape (N, 3 m), at many phases."""
        x = np.mod(np.asarray(phase, dtype=float).ravel(), 1.0) * self.n
        i = np.minimum(x.astype(np.intp), self.n - 1)
        u = x - i
        powers = u[:, None] ** np.arange(6)
        return np.einsum("nrk,nk->nr", self.rows[i], powers)


__all__ = ["HermiteTable"]
