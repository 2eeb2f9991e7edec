"""AFTC: the PFTC plus a third-order super-twisting observer, fault cancellation and FDI.

Paper eq. 10 with the sign of the method notes:

    tau = M^ Xi^-1 (U_n - U_as) - M^ z^

where z^ is the observer's estimate of the lumped unknown acceleration (fault,
uncertainty, disturbance), so M^ z^ estimates the unknown torque and the law cancels
it. The observer (:mod:`exo_gym.controllers.observer`) uses the measured angle, the
nominal model and the torque this controller applied on the previous period (its own
last action after clipping to the torque limits, i.e. what the env receives). The
same ``M^, h^`` (one ``nominal.dynamics`` call per step) serve the control and the
observer's model acceleration f = M^-1 (tau - h^).

Choices (named parameters):

* ``velocity_source = "observer"``: the control uses the observer's velocity x2^, the
  filter-free velocity estimate the paper cites as the observer's first advantage, in
  place of the encoder's finite difference; ``"measured"`` uses the latter.
* ``accel_source = "observer"``: S3 uses the observer's acceleration f + z^.
* ``observer_lipschitz`` is a bound on the rate of change of the unknown *torque*
  (N m/s). The observer works in accelerations, so its L is L_tau / M^_ii at each
  step: in the pinned model the stance ankle carries the whole body and its inertia
  is about a thousand times its swing inertia, and no fixed acceleration bound suits
  both phases.
* FDI (:mod:`exo_gym.controllers.fdi`): thresholds ``fdi_threshold`` (N m), calibrated
  by :func:`exo_gym.controllers.fdi.calibrate_thresholds`; the default is conservative.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from exo_gym.controllers.base import Measurement
from exo_gym.controllers.fdi import FaultDetector
from exo_gym.controllers.observer import DISCRETISATIONS, SuperTwistingObserver
from exo_gym.controllers.params import ParamsBase, SearchDim, document, spec
from exo_gym.controllers.pftc import PFTC, PFTCParams
from exo_gym.joints import N_JOINTS


@document
@dataclass(frozen=True)
class AFTCParams(PFTCParams):
    """Parameters of the AFTC: those of the PFTC plus observer and FDI settings.

    Default ``fdi_threshold`` (25 N m, about a sixth of the torque limits) is a
    conservative placeholder that the shipped parameter set replaces with calibrated
    values (see :mod:`exo_gym.controllers.fdi`).
    """

    accel_source: str = field(default="observer", metadata=spec(
        unit="-",
        choices=("observer", "difference", "model"),
        doc="joint acceleration for S3: observer estimate f + z^ "
        "(default), filtered finite difference, or model"))
    velocity_source: str = field(default="observer", metadata=spec(
        unit="-", choices=("observer", "measured"),
        doc="joint velocity used by the control law: observer's "
        "x2^ or the encoder finite difference"))
    compensate: bool = field(default=True, metadata=spec(
        unit="-", choices=(True, False),
        doc="subtract the estimated fault torque M^ z^ (eq. 10); "
        "False leaves the observer and FDI running on the PFTC law"))
    observer_lipschitz: Any = field(default=2000.0, metadata=spec(
        unit="N m/s", per_joint=True, gt=0.0,
        doc="bound on the rate of change of the unknown torque; "
        "observer L = this / M^_ii (Levant gains)",
        search=SearchDim(20.0, 5000.0, log=True, per_joint=True)))
    observer_discretisation: str = field(default="taylor", metadata=spec(
        unit="-", choices=DISCRETISATIONS,
        doc="observer integration scheme (observer module)"))
    fdi_threshold: Any = field(default=25.0, metadata=spec(
        unit="N m", per_joint=True, gt=0.0,
        doc="detection threshold T_i on the filtered |M^ z^|"))
    fdi_dwell_s: float = field(default=0.03, metadata=spec(
        unit="s", ge=0.0,
        doc="time above threshold before a joint is flagged"))
    fdi_warmup_s: float = field(default=0.3, metadata=spec(
        unit="s", ge=0.0,
        doc="no detection before this time after reset "
        "(observer convergence from its initial state)"))
    fdi_filter_hz: float = field(default=10.0, metadata=spec(
        unit="Hz", gt=0.0,
        doc="cut-off of the low-pass filter on M^ z^ that gives fault_torque_hat "
            "and the FDI residual (the raw estimate carries the observer's sampling "
            "chatter, about +-1.1 L_tau dt)"))


class AFTC(PFTC):
    """PFTC + third-order STO fault estimation, cancellation and FDI (``make("aftc", env)``)."""

    name = "aftc"
    Params: ClassVar[type[ParamsBase]] = AFTCParams
    params: AFTCParams

    def _setup(self) -> None:
        super()._setup()
        p = self.params
        self._l_tau = p.vec("observer_lipschitz")
        self.observer = SuperTwistingObserver(self._l_tau, self.dt, p.observer_discretisation)
        self.fdi = FaultDetector(p.vec("fdi_threshold"), p.fdi_dwell_s, p.fdi_warmup_s,
                                 self.dt, p.fdi_filter_hz)

    def _reset_state(self) -> None:
        super()._reset_state()
        self.observer.reset()
        self.fdi.reset()
        self._m = np.eye(N_JOINTS)
        self._h = np.zeros(N_JOINTS)
        self._fault_raw = np.zeros(N_JOINTS)

    def _control(self, meas: Measurement) -> np.ndarray:
        obs = self.observer
        if not obs.initialised:
            obs.reset(meas.q, meas.dq)
        p = self.params
        dq = obs.x2 if p.velocity_source == "observer" else meas.dq
        m, h = self.nominal.dynamics(meas.q, dq, meas.stance)
        self._m, self._h = m, h
        if p.accel_source == "observer":
            acc = obs.acceleration if self.step_count > 0 else meas.ddq_ref
        else:
            acc = self._acceleration(meas, m, h, dq)
        tau = self._sliding_torque(meas, dq, acc, m, h)
        if p.compensate:
            tau = tau - m @ obs.z
        return tau

    def _after_clip(self, meas: Measurement, tau_raw: np.ndarray,
                    tau_applied: np.ndarray) -> None:
        self._integrate(tau_raw)
        m, h = self._m, self._h
        f = np.linalg.solve(m, tau_applied - h)
        self.observer.update(meas.q, f, self._l_tau / np.diag(m))
        self._fault_raw = m @ self.observer.z
        self.fdi.update(self._fault_raw, self.time_s)

    def diagnostics(self) -> dict[str, Any]:
        """PFTC signals plus ``dq_hat`` (rad/s), ``z_hat`` (rad/s^2), ``fault_torque_hat``
        (N m: M^ z^ low-pass filtered at ``fdi_filter_hz``, the FDI residual; also under
        ``fdi_residual``), ``fault_torque_raw`` (N m: unfiltered M^ z^, what eq. 10
        cancels), ``fault_detected`` (7 bools), ``detection_time`` (s or None),
        ``isolated_joint`` (name or None); all copies."""
        fdi = self.fdi
        return {**super().diagnostics(),
                "dq_hat": self.observer.x2.copy(), "z_hat": self.observer.z.copy(),
                "fault_torque_hat": fdi.residual.copy(),
                "fault_torque_raw": self._fault_raw.copy(),
                "fdi_residual": fdi.residual.copy(), "fault_detected": fdi.flags.copy(),
                "detection_time": fdi.detection_time, "isolated_joint": fdi.isolated_joint}
