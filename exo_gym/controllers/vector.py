"""Controllers over the copies of a vector env: one object, state arrays of shape (n, 7).

``make_vector(name, venv)`` (``exo_gym.controllers.make_vector``) builds the CTC, the
SMC, the PFTC or the AFTC for the ``n`` copies of ``gym.make_vec("ExoFault-v0", num_envs=n)``. One
``predict`` takes the (n, 38) observation and returns the (n, 7) torques; the nominal
model of every copy comes from one batched call (``nominal.dynamics_many``) and the law,
the observers, the friction fit and the FDI run with numpy over the copies.

Row ``i`` gives the same bits as a single controller (:func:`exo_gym.controllers.make`)
that saw copy ``i``'s observations since its last reset: the arithmetic is the single
controllers' own (their shape-generic methods), and what the single controllers decide
with ``if`` on their clock (the stance switch, blanking, warm-up, the start of the
friction fit, detection and isolation) is decided per copy with masks.

Call sequence (gymnasium's next-step autoreset: the step after a copy's episode ended
resets it, ignores its action and returns its first observation)::

    obs, info = venv.reset(seed=s); policy.reset()
    starts = np.zeros(n, bool)
    while ...:
        action, _ = policy.predict(obs, episode_start=starts)
        obs, r, term, trunc, info = venv.step(action)
        starts = ended                     # copies whose step was a reset
        ended = term | trunc

``episode_start`` resets the marked copies before their observation is used (as for a
stable-baselines3 recurrent policy); :meth:`VectorController.reset` with ``mask`` does
the same outside ``predict``.
"""

# The classes here subclass the single controllers and hold the same state with a
# leading axis of copies (a step count per copy, detection times as an array), which
# the single classes' scalar annotations do not describe.
# mypy: disable-error-code="assignment,index,operator,arg-type,return-value"

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from exo_gym.controllers.aftc import AFTC, AFTCParams
from exo_gym.controllers.base import Controller
from exo_gym.controllers.ctc import CTC, CTCParams
from exo_gym.controllers.fdi import FaultDetector, is_noisy_card
from exo_gym.controllers.friction import FrictionIdentifier, rls_step
from exo_gym.controllers.linalg import inv, matvec, solve, with_rows
from exo_gym.controllers.observer import SuperTwistingObserver
from exo_gym.controllers.params import ParamsBase
from exo_gym.controllers.pftc import PFTC, PFTCParams
from exo_gym.controllers.smc import SMC, SMCParams
from exo_gym.joints import JOINT_NAMES, N_JOINTS

_NEVER = np.iinfo(np.int64).max // 4
"""Steps since a stance switch of a copy whose stance has not changed since reset."""


class MeasurementBatch:
    """The observations of ``n`` copies split into named parts (canonical joint order).

    Attributes
    ----------
    q, dq, q_ref, dq_ref, ddq_ref : ndarray, shape (n, 7)
        As in :class:`exo_gym.controllers.base.Measurement`, one row per copy (rad,
        rad/s, rad/s^2).
    right : ndarray of bool, shape (n,)
        True where the right foot is the stance foot.
    stance : ndarray of str, shape (n,)
        ``"right"`` or ``"left"`` per copy.
    """

    __slots__ = ("ddq_ref", "dq", "dq_ref", "q", "q_ref", "right", "stance")

    def __init__(self, obs: np.ndarray, slices: dict[str, Any], stance_index: int) -> None:
        # Contiguous copies: row by row the same memory layout as a single observation.
        self.q = np.ascontiguousarray(obs[:, slices["q"]])
        self.dq = np.ascontiguousarray(obs[:, slices["dq"]])
        self.q_ref = np.ascontiguousarray(obs[:, slices["q_ref"]])
        self.dq_ref = np.ascontiguousarray(obs[:, slices["dq_ref"]])
        self.ddq_ref = np.ascontiguousarray(obs[:, slices["ddq_ref"]])
        self.right = obs[:, stance_index] > 0.5
        self.stance = np.where(self.right, "right", "left")


class VectorController(Controller):
    """Common machinery of the controllers over copies (mixed in before a controller).

    Parameters
    ----------
    env : gymnasium.vector.VectorEnv
        The vector env (``gym.make_vec("ExoFault-v0", num_envs=n)``); ``num_envs``,
        ``unwrapped.nominal``, ``.dt`` and ``.observation_structure`` are read.
    params : ParamsBase
        The controller's validated parameter set.
    """

    def __init__(self, env: Any, params: ParamsBase) -> None:
        n = getattr(env, "num_envs", None)
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ValueError(f"env must be a vector env with num_envs >= 1, got "
                             f"num_envs={n!r}: build the controller for one env with "
                             f"exo_gym.controllers.make")
        base = getattr(env, "unwrapped", env)
        if not all(hasattr(base, a) for a in ("nominal", "dt", "observation_structure")):
            raise ValueError(
                f"env must be gym.make_vec('ExoFault-v0', num_envs=n, ...) (ExoFaultVectorEnv), "
                f"got {type(base).__name__}: on ground='contact' or with a render_mode "
                "make_vec gives a SyncVectorEnv of single envs, whose copies each keep their "
                "own nominal model; control those with exo_gym.controllers.make per env")
        self.num_envs = int(n)
        super().__init__(env, params)

    # ------------------------------------------------------------------ public API
    def reset(self, seed: int | None = None, mask: Any = None) -> None:
        """Clear the internal state of every copy, or of the copies in ``mask``.

        Parameters
        ----------
        seed : int, optional
            Accepted for the common policy interface; these controllers are deterministic.
        mask : array of bool, shape (n,), optional
            The copies to reset (default all).
        """
        n = self.num_envs
        if mask is None or not hasattr(self, "_switch_step"):
            rows = np.ones(n, dtype=bool)
            self.last_action = np.zeros((n, N_JOINTS))
            self.step_count = np.zeros(n, dtype=np.int64)
            self._stance_prev = np.full(n, -1, dtype=np.int8)
            self._switch_step = np.full(n, -1, dtype=np.int64)
            self._reset_state()
            if mask is None:
                return
        rows = self._mask(mask, "mask")
        if not rows.any():
            return
        self.last_action = self.last_action.copy()
        self.last_action[rows] = 0.0
        self.step_count[rows] = 0
        self._stance_prev[rows] = -1
        self._switch_step[rows] = -1
        self._reset_rows(rows)

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Joint torques of every copy for one observation each.

        Parameters
        ----------
        obs : ndarray, shape (n, n_obs)
            The vector env's observation.
        state : Any
            Passed through unchanged (``None``).
        episode_start : array of bool, shape (n,), optional
            Copies to reset before their observation is used (a copy's first step).
        deterministic : bool
            Ignored: the control laws are deterministic.

        Returns
        -------
        action : ndarray, shape (n, 7), float64
            Joint torques (N m), clipped to ``+-torque_limits``.
        state : Any
            ``state`` unchanged.
        """
        arr = np.asarray(obs, dtype=float)
        n = self.num_envs
        if arr.ndim != 2 or arr.shape[0] != n:
            raise ValueError(f"obs must have shape ({n}, n_obs) for {n} copies, got "
                             f"{arr.shape}")
        if episode_start is not None:
            starts = self._mask(episode_start, "episode_start")
            if starts.any():
                self.reset(mask=starts)
        meas = MeasurementBatch(arr, self._slices, self._stance_index)
        cur = meas.right.astype(np.int8)
        switched = (self._stance_prev >= 0) & (cur != self._stance_prev)
        if switched.any():
            self._switch_step[switched] = self.step_count[switched]
        self._stance_prev = cur
        tau = self._control(meas)  # type: ignore[arg-type]
        self.last_action = np.minimum(np.maximum(tau, -self.torque_limits), self.torque_limits)
        self._after_clip(meas, tau, self.last_action)  # type: ignore[arg-type]
        self.step_count = self.step_count + 1
        return self.last_action.copy(), state

    @property
    def time_s(self) -> np.ndarray:  # type: ignore[override]
        """Time of the current step (s) since each copy's reset, shape (n,)."""
        return self.step_count * self.dt

    @property
    def steps_since_switch(self) -> np.ndarray:  # type: ignore[override]
        """Control periods since each copy's stance flag last changed, shape (n,); -1
        where it has not changed since reset (the single controllers' None)."""
        return np.where(self._switch_step >= 0, self.step_count - self._switch_step, -1)

    # ------------------------------------------------------------------ helpers
    def _model(self, q: np.ndarray, dq: np.ndarray,
               stance: Any) -> tuple[np.ndarray, np.ndarray]:
        """M^ (n, 7, 7) and h^ (n, 7) of every copy: one ``nominal.dynamics_many`` call."""
        return self.nominal.dynamics_many(q, dq, stance)

    def _since(self) -> np.ndarray:
        """:attr:`steps_since_switch` with a large count where there was no switch."""
        return np.where(self._switch_step >= 0, self.step_count - self._switch_step, _NEVER)

    def _mask(self, value: Any, name: str) -> np.ndarray:
        rows = np.asarray(value, dtype=bool).reshape(-1)
        if rows.shape != (self.num_envs,):
            raise ValueError(f"{name} must hold {self.num_envs} bools (one per copy), got "
                             f"shape {np.shape(value)}")
        return rows

    def _reset_rows(self, rows: np.ndarray) -> None:
        """Clear the subclass's state of the copies ``rows`` (bool, shape (n,))."""
        raise NotImplementedError



class CTCVector(VectorController, CTC):
    """The computed-torque PD over the copies of a vector env (``make_vector("ctc", venv)``)."""

    name = "ctc"
    Params: ClassVar[type[ParamsBase]] = CTCParams
    params: CTCParams

    def _reset_state(self) -> None:
        self._e = np.zeros((self.num_envs, N_JOINTS))

    def _reset_rows(self, rows: np.ndarray) -> None:
        self._e = with_rows(self._e, rows, 0.0)


class SMCVector(VectorController, SMC):
    """The conventional SMC over the copies of a vector env (``make_vector("smc", venv)``)."""

    name = "smc"
    Params: ClassVar[type[ParamsBase]] = SMCParams
    params: SMCParams

    def _reset_state(self) -> None:
        self._s = np.zeros((self.num_envs, N_JOINTS))

    def _reset_rows(self, rows: np.ndarray) -> None:
        self._s = with_rows(self._s, rows, 0.0)


class PFTCVector(VectorController, PFTC):
    """The PFTC over the copies of a vector env (``make_vector("pftc", venv)``)."""

    name = "pftc"
    Params: ClassVar[type[ParamsBase]] = PFTCParams
    params: PFTCParams

    def _reset_state(self) -> None:
        z = np.zeros((self.num_envs, N_JOINTS))
        self.s1, self.i3, self.u_as = z.copy(), z.copy(), z.copy()
        self.a_hat = np.tile(self._a_hat0, (self.num_envs, 1))
        self.v1, self.v2, self.v3, self._s2 = z.copy(), z.copy(), z.copy(), z.copy()
        self._dq_prev = z.copy()
        self._has_prev = np.zeros(self.num_envs, dtype=bool)
        self._acc = z.copy()

    def _reset_rows(self, rows: np.ndarray) -> None:
        for name in ("s1", "i3", "u_as", "v1", "v2", "v3", "_s2", "_dq_prev", "_acc"):
            setattr(self, name, with_rows(getattr(self, name), rows, 0.0))
        self.a_hat = with_rows(self.a_hat, rows, self._a_hat0)
        self._has_prev[rows] = False

    def _acceleration(self, meas: Any, m: np.ndarray, h: np.ndarray,
                      dq: np.ndarray) -> np.ndarray:
        """:meth:`PFTC._acceleration` per copy (rad/s^2, (n, 7))."""
        if self.params.accel_source == "model":
            return solve(m, self._torque_delivered() - h)
        filtered = self._acc + self._gamma * ((dq - self._dq_prev) / self.dt - self._acc)
        # The difference straddling a heel-strike velocity jump is skipped (held).
        filtered = np.where((self._since() == 1)[:, None], self._acc, filtered)
        self._acc = np.where(self._has_prev[:, None], filtered, meas.ddq_ref)
        self._dq_prev = dq.copy()
        self._has_prev = np.ones(self.num_envs, dtype=bool)
        return self._acc

    def _integrate(self, tau_raw: np.ndarray) -> None:
        self._advance(tau_raw, self._since() < self._freeze_steps)

    def lyapunov(self) -> np.ndarray:  # type: ignore[override]
        """Back-stepping part of V per copy, (v1^2 + v2^2 + v3^2)/2 summed over joints,
        shape (n,)."""
        return 0.5 * np.sum(self.v1**2 + self.v2**2 + self.v3**2, axis=-1)


class AFTCVector(PFTCVector, AFTC):
    """The AFTC over the copies of a vector env (``make_vector("aftc", venv)``).

    Diagnostics are those of the AFTC with a leading axis of copies; per copy
    ``detection_time`` is NaN and ``isolated_joint`` None before a decision.
    """

    name = "aftc"
    Params: ClassVar[type[ParamsBase]] = AFTCParams
    params: AFTCParams
    fdi: FaultDetectorVector
    diagnostics_none_as_nan: ClassVar[tuple[str, ...]] = ("detection_time",)
    """Diagnostics whose NaN is the single AFTC's None (no detection yet)."""
    friction: FrictionIdentifierVector

    def _setup(self) -> None:
        AFTC._setup(self)
        p, n = self.params, self.num_envs
        self.observer = SuperTwistingObserver(self._l_tau, self.dt, p.observer_discretisation,
                                              copies=n)
        self.estimator = (SuperTwistingObserver(self._l_tau, self.dt,
                                                p.observer_discretisation, copies=n)
                          if self._separate else self.observer)
        self.fdi = FaultDetectorVector(n, self._copy_thresholds(), p.fdi_dwell_s,
                                       p.fdi_warmup_s, self.dt, p.fdi_filter_hz,
                                       p.fdi_isolation_s)
        self.friction = FrictionIdentifierVector(n, self.dt, p.friction_id_memory_s,
                                                 p.friction_id_delay_s, p.friction_id_prior,
                                                 p.friction_id_noise_nm)

    def _copy_thresholds(self) -> np.ndarray:
        """Each copy's threshold set, (n, 7); or (7,) when one set serves every copy.

        With ``fdi_condition="auto"`` on copies whose scenario cards differ
        (``env.scenarios``), each copy gets the set of its own card's condition and
        :attr:`fdi_noisy` becomes a bool per copy.
        """
        p = self.params
        cards = getattr(getattr(self._env, "unwrapped", self._env), "scenarios", None)
        if p.fdi_condition != "auto" or cards is None:
            return self.fdi.thresholds
        noisy = np.array([bool(is_noisy_card(c)) for c in cards])
        if (noisy == noisy[0]).all():
            self.fdi_noisy = bool(noisy[0])
            return p.vec("fdi_threshold_noisy" if noisy[0] else "fdi_threshold")
        self.fdi_noisy = noisy
        return np.where(noisy[:, None], p.vec("fdi_threshold_noisy"), p.vec("fdi_threshold"))

    def _reset_state(self) -> None:
        PFTCVector._reset_state(self)
        n = self.num_envs
        self.observer.reset()
        self.estimator.reset()
        self.fdi.reset()
        self.friction.reset()
        self._initialised = np.zeros(n, dtype=bool)
        self._m = np.tile(np.eye(N_JOINTS), (n, 1, 1))
        self._m_inv = self._m.copy()
        z = np.zeros((n, N_JOINTS))
        self._h, self._fault_raw, self._cancelled = z.copy(), z.copy(), z.copy()
        self._held, self._friction_hat = z.copy(), z.copy()
        self._blank = np.zeros(n, dtype=bool)

    def _reset_rows(self, rows: np.ndarray) -> None:
        PFTCVector._reset_rows(self, rows)
        self._initialised[rows] = False
        for o in self._observers():
            o.reset_rows(rows, np.zeros_like(o.x1), np.zeros_like(o.x2))
        self.fdi.reset_rows(rows)
        self.friction.reset_rows(rows)
        eye = np.eye(N_JOINTS)
        self._m, self._m_inv = with_rows(self._m, rows, eye), with_rows(self._m_inv, rows, eye)
        for name in ("_h", "_fault_raw", "_cancelled", "_held", "_friction_hat"):
            setattr(self, name, with_rows(getattr(self, name), rows, 0.0))
        self._blank = with_rows(self._blank, rows, False)

    def _control(self, meas: Any) -> np.ndarray:
        fresh = ~self._initialised
        if fresh.any():
            for o in self._observers():
                o.reset_rows(fresh, meas.q, meas.dq)
            self._initialised = np.ones(self.num_envs, dtype=bool)
        p = self.params
        since = self._since()
        after = since == 1
        if after.any():
            # First velocity reading after the impact: x1^, x2^ restart on it.
            for o in self._observers():
                o.restart_rows(after, meas.q, meas.dq)
        dq = self.observer.x2 if p.velocity_source == "observer" else meas.dq
        m, h = self._model(meas.q, dq, meas.stance)
        m_inv = inv(m)
        switched = since == 0
        if switched.any():
            self._on_switch_rows(switched, meas, m)
        self._m, self._h, self._m_inv = m, h, m_inv
        blank = since < self._blank_steps
        self._blank = blank
        if p.accel_source == "observer":
            acc = self.observer.acceleration
            if blank.any():
                # Blanked copies: the model with the held torque estimate.
                held_acc = matvec(m_inv, self._model_input(self.last_action) + self._held - h)
                acc = np.where(blank[:, None], held_acc, acc)
            acc = np.where((self.step_count == 0)[:, None], meas.ddq_ref, acc)
        else:
            acc = self._acceleration(meas, m, h, dq)
        tau_law = self._sliding_torque(meas, dq, acc, m, h)
        if not p.compensate:
            return tau_law
        return self._compensated_rows(tau_law, blank, m)

    def _compensated_rows(self, tau_law: np.ndarray, blank: np.ndarray,
                          m: np.ndarray) -> np.ndarray:
        """:meth:`AFTC._compensated` per copy: the held estimate on blanked copies."""
        self._cancelled = np.where(blank[:, None], self._held, self._torque_estimate(m))
        return tau_law - self._cancelled

    def diagnostics(self) -> dict[str, Any]:
        """:meth:`AFTC.diagnostics` of every copy: each value gains a leading axis of
        copies; ``detection_time`` (s, shape (n,)) is NaN before detection and
        ``isolated_joint`` (object array, shape (n,)) None before isolation."""
        out = AFTC.diagnostics(self)
        out["detection_time"] = np.array(self.fdi.detection_time, dtype=float)
        return out

    def _on_switch_rows(self, rows: np.ndarray, meas: Any, m_new: np.ndarray) -> None:
        """:meth:`AFTC._on_switch` for the copies ``rows`` whose stance flag changed."""
        for o in self._observers():
            o.restart_rows(rows, meas.q, z=self._switch_z(o, m_new))

    def _after_clip(self, meas: Any, tau_raw: np.ndarray,  # type: ignore[override]
                    tau_applied: np.ndarray) -> None:
        self._integrate(tau_raw)
        m = self._m
        blank = self._blank
        f = self._update_observer(meas.q, tau_applied)
        # Low-passed like the FDI residual (gain 1 on a copy's first step); held while
        # blanked.
        gamma = np.where(self.step_count > 0, self._held_gamma, 1.0)[:, None]
        held = self._held + gamma * (self._torque_estimate(m) - self._held)
        self._held = np.where(blank[:, None], self._held, held)
        self._fault_raw = self._update_estimator(meas.q, f)
        fault = self._fault_raw
        if self.params.friction_id:
            fr = self.friction
            fr.freeze_rows(~np.isnan(self.fdi.detection_time))
            fr.update(meas.dq, self._fault_raw,
                      valid=~blank & (self.step_count >= self._friction_start))
            self._friction_hat = fr.torque(meas.dq)
            fault = self._fault_raw - self._friction_hat
        self.fdi.update(fault, self.time_s, hold=blank)


class FaultDetectorVector(FaultDetector):
    """:class:`FaultDetector` over ``n`` copies, each with its own clock.

    Parameters
    ----------
    n : int
        Number of copies.
    thresholds : ndarray, shape (7,) or (n, 7)
        Detection thresholds (N m): one set for every copy, or one per copy.
    dwell_s, warmup_s, dt, filter_hz, isolation_s
        As for :class:`FaultDetector`, shared by the copies.

    Attributes
    ----------
    residual : ndarray, shape (n, 7)
        Filtered residual (N m).
    flags : ndarray of bool, shape (n, 7)
        Latched detection flags.
    detection_time : ndarray, shape (n,)
        Time (s) of each copy's first flag, NaN before it.
    isolated : ndarray of int, shape (n,)
        Isolated joint index per copy, -1 before isolation.
    """

    def __init__(self, n: int, thresholds: np.ndarray, dwell_s: float, warmup_s: float,
                 dt: float, filter_hz: float, isolation_s: float = 0.0) -> None:
        self.n = int(n)
        thr = np.asarray(thresholds, dtype=float)
        per_copy = thr.ndim == 2
        if per_copy and thr.shape != (self.n, N_JOINTS):
            raise ValueError(f"thresholds must have shape (7,) or ({self.n}, 7), got {thr.shape}")
        super().__init__(thr[0] if per_copy else thr, dwell_s, warmup_s, dt, filter_hz,
                         isolation_s)
        if per_copy:
            if np.any(thr <= 0.0):
                raise ValueError(f"fdi thresholds must be > 0 N m, got {thr}")
            self.thresholds = thr

    def reset(self) -> None:
        """Clear every copy's filter, flags and crossing times."""
        n = self.n
        self.residual = np.zeros((n, N_JOINTS))
        self.flags = np.zeros((n, N_JOINTS), dtype=bool)
        self.detection_time = np.full(n, np.nan)      # type: ignore[assignment]
        self.isolated = np.full(n, -1, dtype=np.intp)  # type: ignore[assignment]
        self._crossed = np.full((n, N_JOINTS), np.inf)
        self._started = np.zeros(n, dtype=bool)       # type: ignore[assignment]

    def reset_rows(self, rows: np.ndarray) -> None:
        """:meth:`reset` of the copies ``rows`` (bool, shape (n,))."""
        self.residual = with_rows(self.residual, rows, 0.0)
        self.flags = with_rows(self.flags, rows, False)
        self.detection_time = with_rows(self.detection_time, rows, np.nan)
        self.isolated = with_rows(self.isolated, rows, -1)
        self._crossed = with_rows(self._crossed, rows, np.inf)
        self._started = with_rows(self._started, rows, False)

    def update(self, fault_torque: np.ndarray, t: np.ndarray,  # type: ignore[override]
               hold: np.ndarray | bool = False) -> None:
        """:meth:`FaultDetector.update` of every copy.

        Parameters
        ----------
        fault_torque : ndarray, shape (n, 7)
            Fault-torque estimates (N m).
        t : ndarray, shape (n,)
            Each copy's time (s) since its reset.
        hold : ndarray of bool, shape (n,)
            Blanked copies (see :meth:`FaultDetector.update`).
        """
        hold = np.broadcast_to(np.asarray(hold, dtype=bool), (self.n,))
        skip = hold & self._started
        live = ~skip
        filtered = self.residual + self._gamma * (fault_torque - self.residual)
        res = np.where(self._started[:, None], filtered, fault_torque)
        self.residual = np.where(live[:, None], res, self.residual)
        self._started = self._started | live
        crossed = np.where(skip[:, None], np.inf, self._crossed)
        live = live & (t >= self.warmup_s)
        if not live.any():
            self._crossed = crossed
            return
        tc = t[:, None]
        above = np.abs(self.residual) > self.thresholds
        self._crossed = np.where(live[:, None], np.where(above, np.minimum(crossed, tc),
                                                         np.inf), crossed)
        new = (live[:, None] & above & ~self.flags
               & (tc - self._crossed >= self.dwell_s - 1e-9))
        rows = new.any(axis=1)
        if rows.any():
            first = rows & np.isnan(self.detection_time)
            if first.any():
                self.detection_time = np.where(first, t, self.detection_time)
                if self.isolation_s == 0.0:
                    for i in np.flatnonzero(first):
                        c = self._crossed[i]
                        self.isolated[i] = self._largest_ratio_of(
                            i, new[i] & (c == c[new[i]].min()))
            self.flags = self.flags | new
        late = (live & (self.isolated < 0) & ~np.isnan(self.detection_time)
                & (t - self.detection_time >= self.isolation_s - 1e-9))
        for i in np.flatnonzero(late):
            self.isolated[i] = self._largest_ratio_of(i, self.flags[i])

    def _largest_ratio_of(self, i: int, mask: np.ndarray) -> int:
        cand = np.flatnonzero(mask)
        thr = self.thresholds[i] if self.thresholds.ndim == 2 else self.thresholds
        ratio = np.abs(self.residual[i, cand]) / thr[cand]
        return int(cand[np.argmax(ratio)])

    @property
    def isolated_joint(self) -> np.ndarray:  # type: ignore[override]
        """Isolated joint name per copy (object array, None before isolation)."""
        names = np.array([*JOINT_NAMES, None], dtype=object)
        return names[np.where(self.isolated >= 0, self.isolated, N_JOINTS)]


class FrictionIdentifierVector(FrictionIdentifier):
    """:class:`FrictionIdentifier` over ``n`` copies, each with its own sample clock.

    Parameters
    ----------
    copies : int
        Number of copies.
    dt, memory_s, delay_s, prior, noise_nm
        As for :class:`FrictionIdentifier` (7 joints per copy).
    """

    def __init__(self, copies: int, dt: float, memory_s: float, delay_s: float,
                 prior: float, noise_nm: float) -> None:
        self.copies = int(copies)
        super().__init__(N_JOINTS, dt, memory_s, delay_s, prior, noise_nm)

    def reset(self) -> None:
        """Forget every copy's fit and delayed samples."""
        c, n, size = self.copies, self.n, self.delay + 1
        self.theta = np.zeros((c, n, 2))
        self._p00 = np.full((c, n), self._p0)
        self._p01 = np.zeros((c, n))
        self._p11 = np.full((c, n), self._p0)
        self.frozen = np.zeros(c, dtype=bool)  # type: ignore[assignment]
        self._dq = np.zeros((size, c, n))
        self._y = np.zeros((size, c, n))
        self._valid = np.zeros((size, c), dtype=bool)
        self._k = np.zeros(c, dtype=np.int64)  # type: ignore[assignment]
        self._cols = np.arange(c)

    def reset_rows(self, rows: np.ndarray) -> None:
        """:meth:`reset` of the copies ``rows`` (bool, shape (copies,))."""
        self.theta = with_rows(self.theta, rows, 0.0)
        self._p00 = with_rows(self._p00, rows, self._p0)
        self._p01 = with_rows(self._p01, rows, 0.0)
        self._p11 = with_rows(self._p11, rows, self._p0)
        self.frozen = with_rows(self.frozen, rows, False)
        self._dq[:, rows] = 0.0
        self._y[:, rows] = 0.0
        self._valid[:, rows] = False
        self._k = with_rows(self._k, rows, 0)

    def freeze_rows(self, rows: np.ndarray) -> None:
        """Stop fitting the copies ``rows`` (bool, shape (copies,))."""
        self.frozen = self.frozen | rows

    def update(self, dq: np.ndarray, z: np.ndarray,  # type: ignore[override]
               valid: np.ndarray | bool = True) -> None:
        """:meth:`FrictionIdentifier.update` of every copy not frozen.

        Parameters
        ----------
        dq, z : ndarray, shape (copies, 7)
            Velocities (rad/s) and unknown-torque estimates (N m).
        valid : ndarray of bool, shape (copies,)
            False for a copy's sample the fit must not use.
        """
        act = np.logical_not(self.frozen)
        if not act.any():
            return
        valid = np.broadcast_to(np.asarray(valid, dtype=bool), (self.copies,))
        if self.delay > 0:
            slot = self._k % (self.delay + 1)
            self._k = np.where(act, self._k + 1, self._k)
            cols = self._cols
            fit = act & (self._k > self.delay) & self._valid[slot, cols]
            if fit.any():
                self._fit_rows(fit, self._dq[slot, cols], self._y[slot, cols])
            s, c = slot[act], cols[act]
            self._dq[s, c] = dq[act]
            self._y[s, c] = z[act]
            self._valid[s, c] = valid[act]
        else:
            self._k = np.where(act, self._k + 1, self._k)
            fit = act & valid
            if fit.any():
                self._fit_rows(fit, np.asarray(dq, dtype=float), np.asarray(z, dtype=float))

    def _fit_rows(self, rows: np.ndarray, dq: np.ndarray, y: np.ndarray) -> None:
        """One RLS step of the copies ``rows`` (the others keep their fit)."""
        th = self.theta
        new = rls_step(th[..., 0], th[..., 1], self._p00, self._p01, self._p11, dq, y,
                       self.lam, self._p0)
        r = rows[:, None]
        t0, t1 = np.where(r, new[0], th[..., 0]), np.where(r, new[1], th[..., 1])
        self.theta = np.stack([t0, t1], axis=-1)
        self._p00 = np.where(r, new[2], self._p00)
        self._p01 = np.where(r, new[3], self._p01)
        self._p11 = np.where(r, new[4], self._p11)

    @property
    def cov(self) -> np.ndarray:
        """Covariance of theta per copy and joint, shape (copies, n, 2, 2)."""
        return np.stack([np.stack([self._p00, self._p01], -1),
                         np.stack([self._p01, self._p11], -1)], -2)


VECTOR_CONTROLLERS: dict[str, type[VectorController]] = {
    "ctc": CTCVector, "smc": SMCVector, "pftc": PFTCVector, "aftc": AFTCVector}
"""Controllers with a form over copies, by name."""
