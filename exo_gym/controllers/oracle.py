"""Fault-informed oracles: a control law with the true actuator-fault torque cancelled.

An oracle reads ground truth (``uses_ground_truth = True``) and is labelled so in every
leaderboard; it is a diagnostic, never a contender. The harness passes ``info`` after
each ``env.step`` through :meth:`Controller.observe_info`; the info of step k arrives
after the torque of step k was applied, so the cancellation uses the fault torque of
the *previous* step (one control period of lag):

    tau_k = tau_law,k - torque_added_(k-1)

For an additive fault this is exact up to how much the fault changes in one period; for
a multiplicative fault (loss of effectiveness) it cancels the previous step's lost
torque, i.e. only the part that persists. ``torque_added`` also holds the torque noise
and the effect of a reduced torque limit; the noise part (``info["fault"]
["torque_noise"]``) is left out of the cancellation by default. Where the law itself
needs the torque the plant received (the PFTC's model acceleration, ``accel_source =
"model"``), the oracle gives it the applied command plus the whole true fault torque
of that period.

Three oracles share this mechanism (:class:`TrueFaultCancellation`):

* ``smc_oracle``: the conventional SMC, the paper's "SMC with fault information";
* ``pftc_oracle``: the PFTC's law and set, the passive law given the fault;
* ``aftc_oracle``: the AFTC's law and set with the torque its observer estimates and
  eq. 10 cancels replaced by the true fault torque (observer, S3 acceleration and FDI
  run as in the AFTC). It separates what a better estimate can win from what the
  AFTC's law allows.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from exo_gym.controllers.aftc import AFTC, AFTCParams
from exo_gym.controllers.base import Measurement
from exo_gym.controllers.params import ParamsBase, document, spec
from exo_gym.controllers.pftc import PFTC, PFTCParams
from exo_gym.controllers.smc import SMC, SMCParams
from exo_gym.joints import N_JOINTS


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

    Raises
    ------
    ValueError
        If ``info`` lacks the key or it does not hold 7 values.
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


def cancel_noise_field() -> Any:
    """The ``cancel_noise`` parameter of an oracle's parameter set (a dataclass field)."""
    return field(default=False, metadata=spec(
        unit="-", choices=(True, False),
        doc="also cancel the torque-noise part of torque_added (info['fault']"
            "['torque_noise']); off because white noise of the previous step is "
            "uncorrelated with the next, so cancelling it only adds its variance"))


class TrueFaultCancellation:
    """Mixin: subtract the previous step's true fault torque from a controller's law.

    Put it before the controller class (``class X(TrueFaultCancellation, SMC)``); the
    parameter set must have a ``cancel_noise`` field (:func:`cancel_noise_field`).
    """

    uses_ground_truth: ClassVar[bool] = True
    _fault: np.ndarray
    _added: np.ndarray

    def _reset_state(self) -> None:
        super()._reset_state()  # type: ignore[misc]
        self._fault = np.zeros(N_JOINTS)
        self._added = np.zeros(N_JOINTS)

    def observe_info(self, info: dict) -> None:
        """Store the fault torque of the step just taken (called after ``env.step``).

        Parameters
        ----------
        info : dict
            The env's step info (``info["fault"]["torque_added"]``, N m, (7,)).
        """
        added = self._added = fault_torque_from_info(info)
        noise = info["fault"].get("torque_noise")
        if noise is not None and not self.params.cancel_noise:  # type: ignore[attr-defined]
            added = added - np.asarray(noise, dtype=float).reshape(N_JOINTS)
        self._fault = added

    def _control(self, meas: Measurement) -> np.ndarray:
        return super()._control(meas) - self._fault  # type: ignore[misc]

    def _torque_delivered(self) -> np.ndarray:
        """The applied command plus the true fault torque (noise included) of last period."""
        return self.last_action + self._added  # type: ignore[attr-defined]

    def diagnostics(self) -> dict[str, Any]:
        """The law's signals and ``fault_cancelled`` (N m, (7,)), the torque subtracted."""
        return {**super().diagnostics(),  # type: ignore[misc]
                "fault_cancelled": self._fault.copy()}


@document
@dataclass(frozen=True)
class SMCOracleParams(SMCParams):
    """SMC gains plus what the oracle cancels."""

    cancel_noise: bool = cancel_noise_field()


class SMCOracle(TrueFaultCancellation, SMC):
    """SMC with the true fault torque cancelled (an oracle: reads ``info``).

    ``tau = tau_smc - torque_added(previous step)`` (without its noise part unless
    ``cancel_noise``). It starts from the SMC's parameter file.
    """

    name = "smc_oracle"
    param_file = "smc"
    Params: ClassVar[type[ParamsBase]] = SMCOracleParams
    params: SMCOracleParams


@document
@dataclass(frozen=True)
class PFTCOracleParams(PFTCParams):
    """PFTC gains plus what the oracle cancels."""

    cancel_noise: bool = cancel_noise_field()


class PFTCOracle(TrueFaultCancellation, PFTC):
    """The PFTC law with the true fault torque cancelled (an oracle: reads ``info``).

    ``tau = tau_pftc - torque_added(previous step)`` (without its noise part unless
    ``cancel_noise``). It starts from the PFTC's parameter file, the gains the AFTC's
    law is tuned alongside.
    """

    name = "pftc_oracle"
    param_file = "pftc"
    Params: ClassVar[type[ParamsBase]] = PFTCOracleParams
    params: PFTCOracleParams


@document
@dataclass(frozen=True)
class AFTCOracleParams(AFTCParams):
    """AFTC parameters plus what the oracle cancels."""

    cancel_noise: bool = cancel_noise_field()


class AFTCOracle(TrueFaultCancellation, AFTC):
    """The AFTC with its cancelled estimate replaced by the true fault torque (an oracle).

    ``tau = tau_law - torque_added(previous step)`` where the AFTC subtracts its
    estimate (eq. 10, on every step, stance-switch blanking included); with
    ``compensate = False`` nothing is subtracted, as in the AFTC. The observer, the S3
    acceleration and the FDI run unchanged. It starts from the AFTC's parameter file.
    """

    name = "aftc_oracle"
    param_file = "aftc"
    Params: ClassVar[type[ParamsBase]] = AFTCOracleParams
    params: AFTCOracleParams

    def _control(self, meas: Measurement) -> np.ndarray:
        tau = AFTC._control(self, meas)
        if not self.params.compensate:
            return tau
        # AFTC._control returned tau_law - cancelled: swap the estimate for the truth.
        tau = tau + self._cancelled - self._fault
        self._cancelled = self._fault.copy()
        return tau
