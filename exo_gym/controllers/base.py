"""Base classes of exo_gym's model-based controllers (the stable-baselines3 policy shape).

A controller reads only the flat observation (through
``env.unwrapped.observation_structure``), the nominal model
``env.unwrapped.nominal`` (``dynamics``, ``torque_limits``) and the control period
``env.unwrapped.dt``. Ground truth (``info``) reaches a controller only through
:meth:`Controller.observe_info`, which the benchmark harness calls after every
``env.step``; only a policy with ``uses_ground_truth = True`` (an oracle) acts on it.

Every control law is written once, over ``n`` copies: its state arrays have shape
(n, 7) and one step maps the (n, n_obs) observations to (n, 7) torques; what depends on
a copy's clock (a stance switch, blanking, warm-up, a detection) is decided per copy.
:class:`Controller` is the law's one-copy case, for one env; :class:`VectorController`
its ``n``-copy case, for the ``n`` copies of ``gym.make_vec("ExoFault-v0",
num_envs=n)`` (a class over copies is ``class LawVector(VectorController, Law)``). Row
``i`` of the copies has the bits of the one-copy controller that saw copy ``i``'s
observations since its reset.

Call sequence per episode::

    obs, info = env.reset(seed=s); policy.reset(seed=s)
    while not done:
        action, _ = policy.predict(obs)
        obs, r, term, trunc, info = env.step(action)
        policy.observe_info(info)          # no-op except for oracles
        record(policy.diagnostics())

Over copies (gymnasium's next-step autoreset: the step after a copy's episode ended
resets it, ignores its action and returns its first observation), ``episode_start``
resets the marked copies before their observation is used, as for a stable-baselines3
recurrent policy::

    obs, info = venv.reset(seed=s); policy.reset()
    starts = np.zeros(n, bool)
    while ...:
        action, _ = policy.predict(obs, episode_start=starts)
        obs, r, term, trunc, info = venv.step(action)
        starts = ended                     # copies whose step was a reset
        ended = term | trunc

Times reported by a controller (``detection_time``) count control periods from the
first ``predict`` after ``reset``, so they equal env time when both are reset together.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from exo_gym.controllers import kernels
from exo_gym.controllers.params import ParamsBase
from exo_gym.joints import JOINT_NAMES, N_JOINTS

OBS_KEYS: tuple[str, ...] = ("q", "dq", "q_ref", "dq_ref", "ddq_ref", "stance")


@dataclass(frozen=True)
class Measurement:
    """One observation split into named parts (canonical joint order).

    Attributes
    ----------
    q, dq : ndarray, shape (7,)
        Measured joint angles (rad) and encoder finite-difference velocities (rad/s).
    q_ref, dq_ref, ddq_ref : ndarray, shape (7,)
        Reference angles (rad), velocities (rad/s), accelerations (rad/s^2).
    stance : str
        ``"right"`` or ``"left"``.
    """

    q: np.ndarray
    dq: np.ndarray
    q_ref: np.ndarray
    dq_ref: np.ndarray
    ddq_ref: np.ndarray
    stance: str


class MeasurementBatch:
    """The observations of ``n`` copies split into named parts (canonical joint order).

    The arrays are the controller's own, overwritten by each step
    (:func:`exo_gym.controllers.kernels.observe`).

    Attributes
    ----------
    q, dq, q_ref, dq_ref, ddq_ref : ndarray, shape (n, 7)
        As in :class:`Measurement`, one row per copy (rad, rad/s, rad/s^2).
    right : ndarray of bool, shape (n,)
        True where the right foot is the stance foot.
    """

    __slots__ = ("ddq_ref", "dq", "dq_ref", "parts", "q", "q_ref", "right")

    def __init__(self, n: int) -> None:
        self.parts = np.zeros((5, n, N_JOINTS))
        self.q, self.dq, self.q_ref, self.dq_ref, self.ddq_ref = self.parts
        self.right = np.zeros(n, dtype=bool)

    @property
    def stance(self) -> np.ndarray:
        """``"right"`` or ``"left"`` per copy, shape (n,)."""
        return np.where(self.right, "right", "left")


class Controller:
    """A control law over ``n`` copies, and its one-copy interface for one env.

    Subclasses set ``name`` and ``Params`` and implement :meth:`_setup`,
    :meth:`_initial_state`, :meth:`_control` and :meth:`_diagnostics`, all over (n, 7)
    arrays. This class's public methods are those of one env: ``predict`` maps an
    (n_obs,) observation to (7,) torques; :class:`VectorController` gives the ``n``
    copies' interface.

    Parameters
    ----------
    env : gymnasium.Env
        The environment (wrapped or not); only ``unwrapped.nominal``, ``unwrapped.dt``
        and ``unwrapped.observation_structure`` are read.
    params : ParamsBase
        The controller's validated parameter set.
    """

    name: ClassVar[str] = "base"
    uses_ground_truth: ClassVar[bool] = False
    Params: ClassVar[type[ParamsBase]] = ParamsBase

    def __init__(self, env: Any, params: ParamsBase) -> None:
        if not isinstance(params, self.Params):
            raise TypeError(f"{self.name} expects {self.Params.__name__}, "
                            f"got {type(params).__name__}")
        self.num_envs = self._copies(env)
        base = getattr(env, "unwrapped", env)
        self._env = base
        self.params = params
        self.nominal = base.nominal
        self.dt = float(base.dt)
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"env.unwrapped.dt must be a positive period in s, got {self.dt}")
        self.torque_limits = np.asarray(self.nominal.torque_limits, dtype=float).reshape(N_JOINTS)
        names = tuple(getattr(self.nominal, "joint_names", JOINT_NAMES))
        if names != JOINT_NAMES:
            raise ValueError(f"nominal.joint_names must be {JOINT_NAMES}, got {names}")
        structure = base.observation_structure
        missing = [k for k in OBS_KEYS if k not in structure]
        if missing:
            raise ValueError(f"observation_structure lacks {missing}")
        self._slices = {k: structure[k] for k in OBS_KEYS}
        sl = structure["stance"]
        self._stance_index = int(sl.start if isinstance(sl, slice) else sl)
        ds = structure.get("double_support")
        self._double_index = -1 if ds is None else int(ds.start if isinstance(ds, slice)
                                                       else ds)
        parts = [range(999)[structure[k]] for k in OBS_KEYS[:-1]]
        if any(len(r) != N_JOINTS or r.step != 1 for r in parts):
            raise ValueError(f"observation_structure must give 7 contiguous values for each "
                             f"of {OBS_KEYS[:-1]}")
        self._starts = np.array([r.start for r in parts], dtype=np.int64)
        n = self.num_envs
        self._meas = MeasurementBatch(n)
        self._action = np.zeros((n, N_JOINTS))
        self._steps = np.zeros(n, dtype=np.int64)
        self._stance_prev = np.full(n, -1, dtype=np.int8)
        self._double_prev = np.full(n, -1, dtype=np.int8)
        self._switch_step = np.full(n, -1, dtype=np.int64)
        self._since = np.full(n, kernels.NEVER, dtype=np.int64)
        self._low = kernels.NEVER           # the smallest of _since this step
        self._first = True                  # a copy takes its first step after a reset
        self._setup()
        self.reset()

    def _copies(self, env: Any) -> int:
        """Number of copies the controller runs for ``env``: 1."""
        return 1

    # ------------------------------------------------------------------ public API
    @classmethod
    def search_space(cls) -> dict:
        """Tuning bounds of this controller's parameters (see ``ParamsBase.search_space``)."""
        return cls.Params.search_space()

    def reset(self, seed: int | None = None) -> None:
        """Clear every internal state (integrators, estimates, flags, clock).

        Parameters
        ----------
        seed : int, optional
            Accepted for the common policy interface; these controllers are deterministic.
        """
        self._reset_copies(None)

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Joint torque for one observation (stable-baselines3 signature).

        Parameters
        ----------
        obs : ndarray, shape (n_obs,) or (1, n_obs)
            Flat observation.
        state : Any
            Passed through unchanged (``None``).
        episode_start : bool or array of bool, optional
            If true, :meth:`reset` is called first (SB3 sets it on the first step).
        deterministic : bool
            Ignored: the control laws are deterministic.

        Returns
        -------
        action : ndarray, shape (7,) (or (1, 7) for a batched observation), float64
            Joint torque (N m), already clipped to ``+-torque_limits``.
        state : Any
            ``state`` unchanged.
        """
        if episode_start is not None and bool(np.any(episode_start)):
            self.reset()
        arr = np.asarray(obs, dtype=float)
        batched = arr.ndim == 2
        if batched and arr.shape[0] != 1:
            raise ValueError(f"obs batch must hold one observation, got shape {arr.shape}")
        action = self._act(arr.reshape(1, -1)).copy()
        return (action if batched else action[0]), state

    def observe_info(self, info: dict) -> None:
        """Ground truth after ``env.step``: ignored by every non-oracle controller."""

    def diagnostics(self) -> dict[str, Any]:
        """Internal signals of the last step (copies; see the law's ``_diagnostics``).

        ``detection_time`` is a float (s) or None before a detection, and
        ``isolated_joint`` a joint name or None.
        """
        out = {k: v[0] for k, v in self._diagnostics().items()}
        if "detection_time" in out:
            t = float(out["detection_time"])
            out["detection_time"] = None if np.isnan(t) else t
        return out

    @property
    def last_action(self) -> np.ndarray:
        """The last applied (clipped) torque (N m), shape (7,)."""
        return self._action[0].copy()

    @property
    def step_count(self) -> int:
        """Control periods since reset."""
        return int(self._steps[0])

    @property
    def time_s(self) -> float:
        """Time of the current step (s) since reset."""
        return self.step_count * self.dt

    @property
    def steps_since_switch(self) -> int | None:
        """Control periods since the stance flag last changed or the double-support flag
        last rose (0 on the step it changes; None if neither has since reset).

        At a stance switch the env changes the model (the other foot becomes the root)
        and passes the joint velocities through the heel-strike impact map. The flag
        changes on the first observation after the switch; that observation's velocity
        (a backward difference of encoder angles) is still the pre-impact one, the next
        one (``steps_since_switch == 1``) is the first after the jump. With the
        event-driven stance (``heel_strike="event"``) the impact is at the landing, where
        the double-support flag rises and the model becomes the closed chain's, and the
        toe-off re-roots the model at the other foot: both count as switches.
        """
        since = int(self._steps_since()[0])
        return None if since < 0 else since

    def parse(self, obs: np.ndarray) -> Measurement:
        """Split a flat observation (n_obs,) into a :class:`Measurement`."""
        s = self._slices
        stance = "right" if obs[self._stance_index] > 0.5 else "left"
        return Measurement(q=obs[s["q"]], dq=obs[s["dq"]], q_ref=obs[s["q_ref"]],
                           dq_ref=obs[s["dq_ref"]], ddq_ref=obs[s["ddq_ref"]], stance=stance)

    # ------------------------------------------------------------------ the core
    def _act(self, obs: np.ndarray) -> np.ndarray:
        """One step of every copy: (n, n_obs) observations to the (n, 7) applied torques
        (the controller's own array, overwritten by the next step)."""
        meas = self._meas
        self._low, self._first = kernels.observe(
            obs, self._starts, self._stance_index, self._double_index, meas.parts, meas.right,
            self._stance_prev, self._double_prev, self._switch_step, self._steps, self._since)
        tau = self._control(meas)
        kernels.clip(tau, self.torque_limits, self._action)
        self._after_clip(meas, tau, self._action)
        kernels.tick(self._steps)
        return self._action

    def _reset_copies(self, rows: np.ndarray | None) -> None:
        """Clear the state of the copies ``rows`` (bool, shape (n,); None: all)."""
        sel = slice(None) if rows is None else rows
        self._action[sel] = 0.0
        self._steps[sel] = 0
        self._stance_prev[sel] = -1
        self._double_prev[sel] = -1
        self._switch_step[sel] = -1
        self._since[sel] = kernels.NEVER
        for key, value in self._initial_state().items():
            if rows is None or not hasattr(self, key):
                setattr(self, key, value)
            else:
                getattr(self, key)[rows] = value[rows]
        self._reset_parts(rows)

    def _model(self, meas: MeasurementBatch,
               dq: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Nominal M^ (kg m^2, (n, 7, 7)) and h^ (N m, (n, 7)) at the measured angles and
        ``dq`` (default the measured velocities, rad/s), each copy's stance foot pinned:
        one ``nominal.dynamics`` call for one copy, one ``dynamics_many`` for several."""
        dq = meas.dq if dq is None else dq
        if self.num_envs == 1:
            m, h = self.nominal.dynamics(meas.q[0], dq[0],
                                         "right" if meas.right[0] else "left")
            return m[None], h[None]
        return self.nominal.dynamics_many(meas.q, dq, meas.stance)

    def _steps_since(self) -> np.ndarray:
        """:attr:`steps_since_switch` of every copy, shape (n,); -1 where none."""
        return np.where(self._switch_step >= 0, self._steps - self._switch_step, -1)

    def _time(self) -> np.ndarray:
        """Each copy's time (s) since its reset, shape (n,)."""
        return self._steps * self.dt

    def _setup(self) -> None:
        """Precompute constant arrays from ``self.params`` (once, at construction)."""

    def _initial_state(self) -> dict[str, np.ndarray]:
        """The law's state after a reset: attribute name -> fresh (n, ...) array."""
        return {}

    def _reset_parts(self, rows: np.ndarray | None) -> None:
        """Reset the law's parts (observers, detector...) for the copies ``rows``."""

    def _control(self, meas: MeasurementBatch) -> np.ndarray:
        """Unclipped torques (N m, (n, 7)) for the copies' measurements."""
        raise NotImplementedError

    def _after_clip(self, meas: MeasurementBatch, tau_raw: np.ndarray,
                    tau_applied: np.ndarray) -> None:
        """Hook after clipping (integrator updates that need the applied torque)."""

    def _diagnostics(self) -> dict[str, np.ndarray]:
        """Internal signals of the last step, each a fresh array with a leading axis of
        copies (``detection_time`` NaN before a detection)."""
        return {}


class VectorController(Controller):
    """A control law over the copies of a vector env (mixed in before the law's class).

    Parameters
    ----------
    env : gymnasium.vector.VectorEnv
        The vector env (``gym.make_vec("ExoFault-v0", num_envs=n)``); ``num_envs``,
        ``unwrapped.nominal``, ``.dt`` and ``.observation_structure`` are read.
    params : ParamsBase
        The controller's validated parameter set.
    """

    diagnostics_none_as_nan: ClassVar[tuple[str, ...]] = ()
    """Diagnostics whose NaN is the single controller's None."""

    def _copies(self, env: Any) -> int:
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
        return int(n)

    def reset(self, seed: int | None = None, mask: Any = None) -> None:
        """Clear the internal state of every copy, or of the copies in ``mask``.

        Parameters
        ----------
        seed : int, optional
            Accepted for the common policy interface; these controllers are deterministic.
        mask : array of bool, shape (n,), optional
            The copies to reset (default all).
        """
        if mask is None:
            self._reset_copies(None)
            return
        rows = self._mask(mask, "mask")
        if rows.any():
            self._reset_copies(rows)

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
            self.reset(mask=self._mask(episode_start, "episode_start"))
        return self._act(arr).copy(), state

    def diagnostics(self) -> dict[str, Any]:
        """Internal signals of the last step, each with a leading axis of copies
        (``detection_time`` NaN and ``isolated_joint`` None before a decision)."""
        return self._diagnostics()

    @property
    def last_action(self) -> np.ndarray:  # type: ignore[override]
        """The last applied (clipped) torques (N m), shape (n, 7)."""
        return self._action.copy()

    @property
    def step_count(self) -> np.ndarray:  # type: ignore[override]
        """Control periods since each copy's reset, shape (n,)."""
        return self._steps.copy()

    @property
    def time_s(self) -> np.ndarray:  # type: ignore[override]
        """Time of the current step (s) since each copy's reset, shape (n,)."""
        return self._time()

    @property
    def steps_since_switch(self) -> np.ndarray:  # type: ignore[override]
        """Control periods since each copy's stance flag last changed, shape (n,); -1
        where it has not changed since reset (the single controllers' None)."""
        return self._steps_since()

    def _mask(self, value: Any, name: str) -> np.ndarray:
        rows = np.asarray(value, dtype=bool).reshape(-1)
        if rows.shape != (self.num_envs,):
            raise ValueError(f"{name} must hold {self.num_envs} bools (one per copy), got "
                             f"shape {np.shape(value)}")
        return rows
