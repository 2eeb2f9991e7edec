"""Encoder faults compiled for the control loop: each acts in place on the measurement.

A stage receives the measurement so far in the chain ``y`` (rad, shape (7,)), blends
its fully developed effect in by the profile, ``y <- y + beta (f(y) - y)``, and
returns beta. Stages run in card order, after the encoder noise of the scenario.
Random stages (noise, dropout) draw from their own generator at every call, active or
not, so that a stream never depends on when a fault starts.
"""

from __future__ import annotations

import numpy as np

from exo_gym.faults.process import VariateBlock
from exo_gym.faults.scenario import FaultSpec
from exo_gym.joints import joint_index

Vec = np.ndarray
"""A joint-space vector, shape (7,), canonical order."""


def blend(cur: np.ndarray, target: np.ndarray, beta: float) -> np.ndarray:
    """``cur + beta (target - cur)``, exactly ``target`` when beta is 1."""
    return target if beta == 1.0 else cur + beta * (target - cur)


class SensorStage:
    """One encoder fault on its target joints (base class: bookkeeping only)."""

    def __init__(self, spec: FaultSpec) -> None:
        self.spec = spec
        self.schedule = spec.schedule
        self.params = spec.params
        self.idx = np.array([joint_index(j) for j in spec.joints], dtype=np.intp)
        self.label = f"sensor_{spec.type}"
        self.last_active = False
        self.rng = np.random.default_rng(0)

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the previous episode; ``rng`` is this stage's own stream."""
        self.rng = rng
        self.last_active = False

    def apply(self, t: float, y: Vec) -> float:
        """Modify ``y`` in place at the target joints; return beta(t)."""
        self.last_active = self.schedule.active(t)
        beta = self.schedule.beta(t)
        if beta > 0.0:
            self._effect(t, beta, y)
        return beta

    def _effect(self, t: float, beta: float, y: Vec) -> None:
        """The blended effect; overridden by each fault type."""


class Bias(SensorStage):
    """``f(y) = y + bias``."""

    def _effect(self, t: float, beta: float, y: Vec) -> None:
        y[self.idx] += beta * self.params.bias


class Drift(SensorStage):
    """``f(y) = y + rate (t - T_f)``."""

    def _effect(self, t: float, beta: float, y: Vec) -> None:
        y[self.idx] += beta * self.params.rate * (t - self.schedule.onset)


class Noise(SensorStage):
    """``f(y) = y + std n``, ``n ~ N(0, 1)`` i.i.d. per joint and step."""

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self._draws = VariateBlock(rng, len(self.idx), "normal")

    def apply(self, t: float, y: Vec) -> float:
        self._n = self._draws.next()
        return super().apply(t, y)

    def _effect(self, t: float, beta: float, y: Vec) -> None:
        y[self.idx] += beta * self.params.std * self._n


class Freeze(SensorStage):
    """``f(y) = y(T_f)``: the value at the first step on or after onset."""

    held: np.ndarray | None = None

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.held = None

    def apply(self, t: float, y: Vec) -> float:
        if self.held is None and self.schedule.active(t):
            self.held = y[self.idx].copy()
        return super().apply(t, y)

    def _effect(self, t: float, beta: float, y: Vec) -> None:
        assert self.held is not None
        y[self.idx] = blend(y[self.idx], self.held, beta)


class Dropout(SensorStage):
    """With probability p per joint and step, ``f(y)`` = this stage's previous output."""

    prev: np.ndarray | None = None

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.prev = None
        self._draws = VariateBlock(rng, len(self.idx), "uniform")

    def apply(self, t: float, y: Vec) -> float:
        # U(-1, 1) variates: a sample drops when (r + 1) / 2 < p.
        self._r = 0.5 * (self._draws.next() + 1.0)
        if self.prev is None:
            self.prev = y[self.idx].copy()
        beta = super().apply(t, y)
        self.prev = y[self.idx].copy()
        return beta

    def _effect(self, t: float, beta: float, y: Vec) -> None:
        assert self.prev is not None
        drop = self._r < self.params.probability
        if drop.any():
            cur = y[self.idx]
            y[self.idx] = np.where(drop, blend(cur, self.prev, beta), cur)


class Quantization(SensorStage):
    """``f(y) = round(y / r) r`` with ``r = 2 pi / counts_per_rev`` (round half to even)."""

    def _effect(self, t: float, beta: float, y: Vec) -> None:
        r = self.params.resolution_rad
        cur = y[self.idx]
        y[self.idx] = blend(cur, np.rint(cur / r) * r, beta)


class Delay(SensorStage):
    """``f(y_k) = y_(k - samples)``; before ``samples`` steps of history, the first value."""

    buf: np.ndarray | None = None
    k: int = 0

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.buf = None
        self.k = 0

    def apply(self, t: float, y: Vec) -> float:
        n = self.params.samples + 1
        if self.buf is None:
            self.buf = np.repeat(y[self.idx][None, :], n, axis=0)
        self.buf[self.k % n] = y[self.idx]
        self._old = self.buf[(self.k + 1) % n].copy()
        self.k += 1
        return super().apply(t, y)

    def _effect(self, t: float, beta: float, y: Vec) -> None:
        y[self.idx] = blend(y[self.idx], self._old, beta)


STAGES: dict[str, type[SensorStage]] = {
    "bias": Bias,
    "drift": Drift,
    "noise": Noise,
    "freeze": Freeze,
    "dropout": Dropout,
    "quantization": Quantization,
    "delay": Delay,
}


def make_stage(spec: FaultSpec, rng: np.random.Generator) -> SensorStage:
    """Compile one sensor fault with its own random stream."""
    stage = STAGES[spec.type](spec)
    stage.reset(rng)
    return stage
