"""Process channel: torque noise proportional to the command, and disturbance torques.

Torque noise (the paper's "white noise with 20 % amplitude of the control signal")::

    n_i(k) = a * |tau_cmd_i(k)| * u_i(k),    u_i(k) ~ U(-1, 1) i.i.d. per joint and step

so ``a`` (``noise.torque``, 0.2 for the paper) is the noise's *amplitude*, its bound
relative to the command: ``|n_i| <= a |tau_cmd_i|``, with standard deviation
``a |tau_cmd_i| / sqrt(3)``. Uniform rather than Gaussian because the paper states an
amplitude, which a bounded distribution honours exactly; a Gaussian has none.

Disturbance torque ``d(t)`` on ``[onset, end)``: a sinusoid of given peak, or a
band-limited signal, a sum of ``N`` sinusoids with frequencies ``f_k ~ U(low, high)``
and phases ``phi_k ~ U(0, 2 pi)`` drawn at reset (per target joint), scaled to the
given RMS: ``d(t) = A sqrt(2 / N) sum_k sin(2 pi f_k (t - onset) + phi_k)``.
"""

from __future__ import annotations

import math

import numpy as np

from exo_gym.faults.scenario import DisturbanceSpec
from exo_gym.faults.schedule import TIME_EPS_S
from exo_gym.joints import N_JOINTS, joint_index


class VariateBlock:
    """Successive draws of ``width`` variates from one stream, generated in blocks.

    Drawing 256 steps at a time costs a fraction of a microsecond per step instead
    of one Generator call per step; the sequence depends only on the stream.

    Parameters
    ----------
    rng : numpy.random.Generator
        The stream.
    width : int
        Variates per step.
    kind : {"uniform", "normal"}
        ``U(-1, 1)`` or ``N(0, 1)``.
    rows : int
        Steps per block.
    """

    def __init__(self, rng: np.random.Generator, width: int, kind: str, rows: int = 256) -> None:
        if kind not in ("uniform", "normal"):
            raise ValueError(f"kind must be 'uniform' or 'normal', got {kind!r}")
        self.rng, self.width, self.kind, self.rows = rng, width, kind, rows
        self._block = np.zeros((0, width))
        self._k = 0

    def next(self) -> np.ndarray:
        """The next step's variates, shape (width,) (a view: use before the next call)."""
        if self._k >= len(self._block):
            shape = (self.rows, self.width)
            self._block = (self.rng.uniform(-1.0, 1.0, shape) if self.kind == "uniform"
                           else self.rng.standard_normal(shape))
            self._k = 0
        row = self._block[self._k]
        self._k += 1
        return row


def torque_noise(amplitude: float, tau_cmd: np.ndarray, u: np.ndarray) -> np.ndarray:
    """One step of torque noise from its uniform variates.

    Parameters
    ----------
    amplitude : float
        Bound ``a`` as a fraction of the command, in [0, 1].
    tau_cmd : ndarray, shape (7,)
        Commanded torque (N m).
    u : ndarray, shape (7,)
        Variates ``U(-1, 1)`` for this step (from the torque-noise stream).

    Returns
    -------
    ndarray, shape (7,)
        Noise torque (N m), ``a |tau_cmd| u``.
    """
    out = np.abs(tau_cmd)
    out *= u
    out *= amplitude
    return out


class Disturbance:
    """Compiled disturbance torque generator (N m, shape (7,))."""

    def __init__(self, spec: DisturbanceSpec | None) -> None:
        self.spec = spec
        self.idx = (np.array([joint_index(j) for j in spec.joints], dtype=np.intp)
                    if spec is not None else np.zeros(0, dtype=np.intp))
        self._freq = np.zeros((0, 0))
        self._phase = np.zeros((0, 0))

    def reset(self, rng: np.random.Generator) -> None:
        """Draw the band-limited components (per target joint) from this stream."""
        s = self.spec
        if s is None or s.type != "band_limited":
            return
        assert s.band_hz is not None
        lo, hi = s.band_hz
        shape = (len(self.idx), s.components)
        self._freq = rng.uniform(lo, hi, size=shape)
        self._phase = rng.uniform(0.0, 2.0 * math.pi, size=shape)

    def __call__(self, t: float) -> np.ndarray:
        """Disturbance torque at time ``t`` (s)."""
        out = np.zeros(N_JOINTS)
        s = self.spec
        if s is None or t < s.onset - TIME_EPS_S or (s.end is not None
                                                      and t >= s.end - TIME_EPS_S):
            return out
        tau = t - s.onset
        if s.type == "sinusoidal":
            out[self.idx] = s.amplitude * math.sin(2.0 * math.pi * s.frequency_hz * tau + s.phase)
        else:
            arg = 2.0 * math.pi * self._freq * tau + self._phase
            out[self.idx] = s.amplitude * math.sqrt(2.0 / s.components) * np.sin(arg).sum(axis=1)
        return out
