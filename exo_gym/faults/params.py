"""Typed parameters of every fault type, with their allowed ranges (SI units).

One frozen dataclass per (channel, type); the ranges live in field metadata so that
card validation (:func:`exo_gym.faults._validate.build_params`) and the documentation
read the same numbers. :data:`PARAMS` maps ``(channel, type)`` to its class.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

from exo_gym.faults._validate import number

CHANNELS: Final[tuple[str, ...]] = ("actuator", "sensor")


# ---------------------------------------------------------------- actuator faults
@dataclass(frozen=True)
class LossOfEffectivenessParams:
    """Delivered torque ``(1 - rho) u``."""

    rho: float = number(0.0, 1.0, doc="fraction of torque lost")


@dataclass(frozen=True)
class ActuatorBiasParams:
    """Added torque ``bias + amplitude sin(2 pi frequency_hz (t - T_f) + phase)``."""

    bias: float = number(-1000.0, 1000.0, unit="N m", default=0.0, doc="constant part")
    amplitude: float = number(0.0, 1000.0, unit="N m", default=0.0, doc="sinusoid amplitude")
    frequency_hz: float = number(0.0, 100.0, unit="Hz", default=0.0, doc="sinusoid frequency")
    phase: float = number(-2 * math.pi, 2 * math.pi, unit="rad", default=0.0,
                          doc="sinusoid phase at onset")

    def __post_init__(self) -> None:
        if self.amplitude > 0.0 and self.frequency_hz <= 0.0:
            raise ValueError("frequency_hz must be > 0 Hz when amplitude > 0")
        if self.bias == 0.0 and self.amplitude == 0.0:
            raise ValueError("bias or amplitude must be non-zero")


@dataclass(frozen=True)
class StateCoefficients:
    """Coefficients of phi = c_sin_q sin q + c_q q + c_dq dq + c_tau tau (per joint)."""

    sin_q: float = number(-1000.0, 1000.0, unit="N m", default=0.0, doc="times sin(q)")
    q: float = number(-1000.0, 1000.0, unit="N m/rad", default=0.0, doc="times q")
    dq: float = number(-1000.0, 1000.0, unit="N m s/rad", default=0.0, doc="times dq")
    tau: float = number(-1.0, 1.0, unit="-", default=0.0, doc="times the commanded torque")


@dataclass(frozen=True)
class StateDependentParams:
    """Added torque ``phi(q, dq, tau)``, a weighted sum of state and torque terms."""

    coefficients: StateCoefficients = field(metadata={"nested": StateCoefficients})

    def __post_init__(self) -> None:
        c = self.coefficients
        if c.sin_q == c.q == c.dq == c.tau == 0.0:
            raise ValueError("coefficients: at least one of sin_q, q, dq, tau must be non-zero")


@dataclass(frozen=True)
class StuckParams:
    """Delivered torque held at its value at onset (no parameters)."""


@dataclass(frozen=True)
class OutageParams:
    """Delivered torque zero (no parameters)."""


@dataclass(frozen=True)
class TorqueLimitParams:
    """Saturation reduced to ``fraction`` of the actuator's torque limit."""

    fraction: float = number(0.0, 1.0, doc="remaining fraction of the torque limit")


@dataclass(frozen=True)
class IntermittentParams:
    """Loss ``rho`` during the first ``duty`` fraction of every ``period_s`` after onset."""

    period_s: float = number(0.0, 60.0, unit="s", lo_open=True, doc="repetition period")
    duty: float = number(0.0, 1.0, doc="fraction of each period with the loss")
    rho: float = number(0.0, 1.0, default=1.0, doc="fraction of torque lost while on")


# ---------------------------------------------------------------- sensor faults
@dataclass(frozen=True)
class SensorBiasParams:
    """Measured ``q + bias``."""

    bias: float = number(-math.pi, math.pi, unit="rad", doc="constant offset")


@dataclass(frozen=True)
class DriftParams:
    """Measured ``q + rate (t - T_f)``."""

    rate: float = number(-1.0, 1.0, unit="rad/s", doc="drift rate")


@dataclass(frozen=True)
class SensorNoiseParams:
    """Measured ``q + std * N(0, 1)``, i.i.d. per joint and control step."""

    std: float = number(0.0, 0.5, unit="rad", doc="standard deviation")


@dataclass(frozen=True)
class FreezeParams:
    """Measured value held at its value at onset (no parameters)."""


@dataclass(frozen=True)
class DropoutParams:
    """With ``probability`` per step, the previous measurement is repeated."""

    probability: float = number(0.0, 1.0, doc="per-step probability of a dropped sample")


@dataclass(frozen=True)
class QuantizationParams:
    """Measured ``round(q / r) r`` with resolution ``r = 2 pi / counts_per_rev``."""

    counts_per_rev: int = number(2, 2**32, unit="counts", integer=True,
                                 doc="encoder counts per revolution")

    @property
    def resolution_rad(self) -> float:
        """Quantisation step (rad)."""
        return 2.0 * math.pi / self.counts_per_rev


@dataclass(frozen=True)
class DelayParams:
    """Measured value ``samples`` control steps old."""

    samples: int = number(1, 1000, unit="control steps", integer=True, doc="delay")


PARAMS: Final[dict[tuple[str, str], type]] = {
    ("actuator", "loss_of_effectiveness"): LossOfEffectivenessParams,
    ("actuator", "bias"): ActuatorBiasParams,
    ("actuator", "state_dependent"): StateDependentParams,
    ("actuator", "stuck"): StuckParams,
    ("actuator", "outage"): OutageParams,
    ("actuator", "torque_limit"): TorqueLimitParams,
    ("actuator", "intermittent"): IntermittentParams,
    ("sensor", "bias"): SensorBiasParams,
    ("sensor", "drift"): DriftParams,
    ("sensor", "noise"): SensorNoiseParams,
    ("sensor", "freeze"): FreezeParams,
    ("sensor", "dropout"): DropoutParams,
    ("sensor", "quantization"): QuantizationParams,
    ("sensor", "delay"): DelayParams,
}
"""Parameter class of each ``(channel, type)``."""


def fault_types(channel: str) -> tuple[str, ...]:
    """Fault type names of one channel, in documentation order."""
    return tuple(t for c, t in PARAMS if c == channel)
