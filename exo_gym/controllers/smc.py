"""Conventional sliding mode control (the baseline) and its fault-informed oracle.

    s   = e' + Lambda e                                   (e = q - q_ref)
    tau = M^(q) (ddq_ref - Lambda e') + h^(q, dq) - K sign(s)

With the nominal model exact, s' = -M^-1 K sign(s) + (uncertainty): s reaches zero in
finite time when K dominates the uncertainty torque, then e decays as exp(-Lambda t).
The discontinuous term switches at the control rate and chatters by design; the
optional boundary layer replaces sign(s) by sat(s / Phi) (off by default: Phi = 0).

``smc_oracle`` is the same law with the true actuator-fault torque cancelled, the
paper's "SMC with fault information". It reads ground truth and is labelled so
(``uses_ground_truth = True``). The harness passes ``info`` after each ``env.step``
via :meth:`SMCOracle.observe_info`; since the info of step k arrives after the torque
of step k was applied, the cancellation uses the fault torque of the *previous*
step (one control period of lag). For an additive fault that is exact up to how much
the fault changes in one period; for a multiplicative fault (loss of effectiveness)
it cancels the previous step's lost torque, i.e. only the part that persists.
``torque_added`` also holds the torque noise and the effect of a reduced torque
limit; the noise part (``info["fault"]["torque_noise"]``) is left out by default.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from exo_gym.controllers.base import Controller, Measurement
from exo_gym.controllers.params import ParamsBase, SearchDim, document, spec
from exo_gym.joints import N_JOINTS


@document
@dataclass(frozen=True)
class SMCParams(ParamsBase):
    """Conventional SMC gains.

    Defaults: Lambda = 15 1/s (surface time constant 67 ms, slower than the gait's
    fastest reference content, faster than a stride) and K = 20 N m, of the order of
    the model-error torque expected from 20 % parameter uncertainty on the hip and
    knee gravity torques.
    """

    lam: Any = field(default=15.0, metadata=spec(
        unit="1/s", per_joint=True, gt=0.0,
        doc="slope Lambda of the sliding surface s = e' + Lambda e",
        search=SearchDim(2.0, 50.0, per_joint=True)))
    k: Any = field(default=20.0, metadata=spec(
        unit="N m", per_joint=True, gt=0.0,
        doc="switching gain K: must exceed the unknown torque to reach s = 0",
        search=SearchDim(1.0, 80.0, per_joint=True)))
    phi: Any = field(default=0.0, metadata=spec(
        unit="rad/s", per_joint=True, ge=0.0,
        doc="boundary layer width Phi: sat(s/Phi) replaces sign(s) when > 0 "
        "(0 = pure switching, the conventional law)"))


class SMC(Controller):
    """Conventional sliding mode controller (``make("smc", env)``)."""

    name = "smc"
    Params: ClassVar[type[ParamsBase]] = SMCParams
    params: SMCParams

    def _setup(self) -> None:
        self.lam = self.params.vec("lam")
        self.k = self.params.vec("k")
        self.phi = self.params.vec("phi")
        self._layer = self.phi > 0.0
        # Where the layer is off the divisor is 1 and sign() is used instead.
        self._phi_safe = np.where(self._layer, self.phi, 1.0)

    def _reset_state(self) -> None:
        self._s = np.zeros(N_JOINTS)

    def _switch(self, s: np.ndarray) -> np.ndarray:
        return np.where(self._layer, np.clip(s / self._phi_safe, -1.0, 1.0), np.sign(s))

    def _control(self, meas: Measurement) -> np.ndarray:
        e = meas.q - meas.q_ref
        de = meas.dq - meas.dq_ref
        s = de + self.lam * e
        self._s = s
        m, h = self.nominal.dynamics(meas.q, meas.dq, meas.stance)
        return m @ (meas.ddq_ref - self.lam * de) + h - self.k * self._switch(s)

    def diagnostics(self) -> dict[str, Any]:
        """``s``: sliding variable (rad/s, (7,)) of the last step."""
        return {"s": self._s.copy()}


def fault_torque_from_info(info: dict) -> np.ndarray:
    """True actuator-fault torque of the last step, ``info["fault"]["torque_added"]``.

    Parameters
    ----------
    info : dict
        The env's step info.

    Returns
    -------
    ndarray, shape (7,)
        Delivered minus commanded torque caused by actuator faults (N m).
    """
    try:
        added = info["fault"]["torque_added"]
    except (KeyError, TypeError):
        raise ValueError("info lacks ['fault']['torque_added'] (the oracle needs it)") from None
    arr = np.asarray(added, dtype=float).reshape(-1)
    if arr.shape != (N_JOINTS,):
        raise ValueError(f"info['fault']['torque_added'] must have {N_JOINTS} values, "
                         f"got shape {arr.shape}")
    return arr


@document
@dataclass(frozen=True)
class SMCOracleParams(SMCParams):
    """SMC gains plus what the oracle cancels."""

    cancel_noise: bool = field(default=False, metadata=spec(
        unit="-", choices=(True, False),
        doc="also cancel the torque-noise part of torque_added (info['fault']"
            "['torque_noise']); off because white noise of the previous step is "
            "uncorrelated with the next, so cancelling it only adds its variance"))


class SMCOracle(SMC):
    """SMC with the true fault torque cancelled (an oracle: reads ``info``).

    ``tau = tau_smc - torque_added(previous step)`` (without its noise part unless
    ``cancel_noise``); see the module docstring for the one-step lag.
    """

    name = "smc_oracle"
    # The oracle is the (tuned) SMC plus cancellation: it starts from the SMC's file.
    param_file = "smc"
    uses_ground_truth = True
    Params: ClassVar[type[ParamsBase]] = SMCOracleParams
    params: SMCOracleParams

    def _reset_state(self) -> None:
        super()._reset_state()
        self._fault = np.zeros(N_JOINTS)

    def observe_info(self, info: dict) -> None:
        """Store the fault torque of the step just taken (called after ``env.step``)."""
        added = fault_torque_from_info(info)
        noise = info["fault"].get("torque_noise")
        if noise is not None and not self.params.cancel_noise:
            added = added - np.asarray(noise, dtype=float).reshape(N_JOINTS)
        self._fault = added

    def _control(self, meas: Measurement) -> np.ndarray:
        return super()._control(meas) - self._fault

    def diagnostics(self) -> dict[str, Any]:
        """``s`` and ``fault_cancelled`` (N m, (7,)), the oracle torque subtracted."""
        return {**super().diagnostics(), "fault_cancelled": self._fault.copy()}
