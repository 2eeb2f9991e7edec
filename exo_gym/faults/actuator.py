"""Actuator faults compiled for the control loop: each acts in place on the torque vector.

Every stage holds one :class:`~exo_gym.faults.scenario.FaultSpec` and its joint
indices. ``apply`` receives the torque so far in the chain ``u`` (N m, shape (7,)),
blends the fault's fully developed effect ``f(u)`` in by the schedule's profile,
``u <- u + beta (f(u) - u)``, and returns beta. Stages run in card order.
"""

from __future__ import annotations

import math

import numpy as np

from exo_gym.faults.scenario import FaultSpec
from exo_gym.faults.schedule import TIME_EPS_S
from exo_gym.joints import joint_index

Vec = np.ndarray
"""A joint-space vector, shape (7,), canonical order."""


class ActuatorStage:
    """One actuator fault on its target joints (base class: bookkeeping only)."""

    def __init__(self, spec: FaultSpec) -> None:
        self.spec = spec
        self.schedule = spec.schedule
        self.params = spec.params
        self.idx = np.array([joint_index(j) for j in spec.joints], dtype=np.intp)
        # An int index for a single joint: scalar indexing is ten times cheaper.
        self.sel: int | np.ndarray = int(self.idx[0]) if len(self.idx) == 1 else self.idx
        self.label = spec.type
        self.last_active = False

    def reset(self) -> None:
        """Forget any state from the previous episode."""
        self.last_active = False

    def is_active(self, t: float) -> bool:
        """Whether the fault is present at ``t`` (its interval, and any duty window)."""
        return self.schedule.active(t)

    def apply(self, t: float, u: Vec, tau_cmd: Vec, q: Vec, dq: Vec) -> float:
        """Modify ``u`` in place at the target joints; return beta(t)."""
        self.last_active = self.is_active(t)
        beta = self.schedule.beta(t)
        if beta > 0.0:
            self._effect(t, beta, u, tau_cmd, q, dq)
        return beta

    def _effect(self, t: float, beta: float, u: Vec, tau_cmd: Vec, q: Vec, dq: Vec) -> None:
        """The blended effect; overridden by each fault type."""

    def limit_factor(self, t: float) -> float:
        """Multiplier of the joint's torque limit (1.0 unless a torque_limit fault)."""
        return 1.0


class LossOfEffectiveness(ActuatorStage):
    """``f(u) = (1 - rho) u``."""

    def _effect(self, t: float, beta: float, u: Vec, tau_cmd: Vec, q: Vec, dq: Vec) -> None:
        u[self.sel] *= 1.0 - beta * self.params.rho


class Bias(ActuatorStage):
    """``f(u) = u + bias + amplitude sin(2 pi frequency_hz (t - T_f) + phase)``."""

    def _effect(self, t: float, beta: float, u: Vec, tau_cmd: Vec, q: Vec, dq: Vec) -> None:
        p = self.params
        b = p.bias
        if p.amplitude > 0.0:
            b += p.amplitude * math.sin(2.0 * math.pi * p.frequency_hz
                                        * (t - self.schedule.onset) + p.phase)
        u[self.sel] += beta * b


class StateDependent(ActuatorStage):
    """``f(u) = u + c_sin_q sin q + c_q q + c_dq dq + c_tau tau_cmd`` per target joint."""

    def _effect(self, t: float, beta: float, u: Vec, tau_cmd: Vec, q: Vec, dq: Vec) -> None:
        c = self.params.coefficients
        i = self.sel
        if isinstance(i, int):
            qi = float(q[i])
            u[i] += beta * (c.sin_q * math.sin(qi) + c.q * qi + c.dq * float(dq[i])
                            + c.tau * float(tau_cmd[i]))
        else:
            u[i] += beta * (c.sin_q * np.sin(q[i]) + c.q * q[i] + c.dq * dq[i]
                            + c.tau * tau_cmd[i])


class Stuck(ActuatorStage):
    """``f(u) = u(T_f)``: the torque (at this point of the chain) at the first step at onset."""

    held: np.ndarray | None = None

    def reset(self) -> None:
        super().reset()
        self.held = None

    def apply(self, t: float, u: Vec, tau_cmd: Vec, q: Vec, dq: Vec) -> float:
        # Captured at the first step on or after onset, even when an incipient beta is 0.
        if self.held is None and self.schedule.active(t):
            self.held = u[self.sel].copy()
        return super().apply(t, u, tau_cmd, q, dq)

    def _effect(self, t: float, beta: float, u: Vec, tau_cmd: Vec, q: Vec, dq: Vec) -> None:
        assert self.held is not None
        # Exactly the held value once fully developed (no rounding from the blend).
        u[self.sel] = self.held if beta == 1.0 else u[self.sel] + beta * (self.held - u[self.sel])


class Outage(ActuatorStage):
    """``f(u) = 0``."""

    def _effect(self, t: float, beta: float, u: Vec, tau_cmd: Vec, q: Vec, dq: Vec) -> None:
        u[self.sel] *= 1.0 - beta


class TorqueLimit(ActuatorStage):
    """Saturation at ``fraction`` of the limit: the limit factor is ``1 - beta (1 - fraction)``."""

    def limit_factor(self, t: float) -> float:
        return 1.0 - self.schedule.beta(t) * (1.0 - self.params.fraction)


class Intermittent(ActuatorStage):
    """``f(u) = (1 - rho) u`` while ``(t - T_f) mod period_s < duty period_s``, else ``u``."""

    def window_on(self, t: float) -> bool:
        """Whether ``t`` falls in the lossy part of its period."""
        p = self.params
        phase = (t - self.schedule.onset + TIME_EPS_S) % p.period_s
        return phase < p.duty * p.period_s

    def is_active(self, t: float) -> bool:
        return self.schedule.active(t) and self.window_on(t)

    def _effect(self, t: float, beta: float, u: Vec, tau_cmd: Vec, q: Vec, dq: Vec) -> None:
        if self.window_on(t):
            u[self.sel] *= 1.0 - beta * self.params.rho


STAGES: dict[str, type[ActuatorStage]] = {
    "loss_of_effectiveness": LossOfEffectiveness,
    "bias": Bias,
    "state_dependent": StateDependent,
    "stuck": Stuck,
    "outage": Outage,
    "torque_limit": TorqueLimit,
    "intermittent": Intermittent,
}


def make_stage(spec: FaultSpec) -> ActuatorStage:
    """Compile one actuator fault."""
    stage = STAGES[spec.type](spec)
    stage.reset()
    return stage
