"""Base class of exo_gym's model-based controllers (the stable-baselines3 policy shape).

A controller reads only the flat observation (through
``env.unwrapped.observation_structure``), the nominal model
``env.unwrapped.nominal`` (``dynamics``, ``torque_limits``) and the control period
``env.unwrapped.dt``. Ground truth (``info``) reaches a controller only through
:meth:`Controller.observe_info`, which the benchmark harness calls after every
``env.step``; only a policy with ``uses_ground_truth = True`` (an oracle) acts on it.

Call sequence per episode::

    obs, info = env.reset(seed=s); policy.reset(seed=s)
    while not done:
        action, _ = policy.predict(obs)
        obs, r, term, trunc, info = env.step(action)
        policy.observe_info(info)          # no-op except for oracles
        record(policy.diagnostics())

Times reported by a controller (``detection_time``) count control periods from the
first ``predict`` after ``reset``, so they equal env time when both are reset together.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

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


class Controller:
    """Common machinery: env interface, observation parsing, clipping, SB3 signature.

    Subclasses set ``name`` and ``Params`` and implement :meth:`_setup`,
    :meth:`_reset_state`, :meth:`_control` and :meth:`diagnostics`.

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
        self.last_action = np.zeros(N_JOINTS)
        self.step_count = 0
        self._setup()
        self.reset()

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
        self.last_action = np.zeros(N_JOINTS)
        self.step_count = 0
        self._stance_prev: str | None = None
        self._switch_step: int | None = None
        self._reset_state()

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
        if batched:
            if arr.shape[0] != 1:
                raise ValueError(f"obs batch must hold one observation, got shape {arr.shape}")
            arr = arr[0]
        meas = self.parse(arr)
        if self._stance_prev is not None and meas.stance != self._stance_prev:
            self._switch_step = self.step_count
        self._stance_prev = meas.stance
        tau = self._control(meas)
        # np.minimum/np.maximum: same result as np.clip, several times faster on 7 values.
        self.last_action = np.minimum(np.maximum(tau, -self.torque_limits), self.torque_limits)
        self._after_clip(meas, tau, self.last_action)
        self.step_count += 1
        action = self.last_action.copy()
        return (action[None, :] if batched else action), state

    def observe_info(self, info: dict) -> None:
        """Ground truth after ``env.step``: ignored by every non-oracle controller."""

    def diagnostics(self) -> dict[str, Any]:
        """Internal signals of the last step (copies)."""
        return {}

    # ------------------------------------------------------------------ helpers
    @property
    def time_s(self) -> float:
        """Time of the current step (s) since reset."""
        return self.step_count * self.dt

    @property
    def steps_since_switch(self) -> int | None:
        """Control periods since the stance flag last changed (0 on the step it changes;
        None if it has not changed since reset).

        At a stance switch the env changes the model (the other foot becomes the root)
        and passes the joint velocities through the heel-strike impact map. The flag
        changes on the first observation after the switch; that observation's velocity
        (a backward difference of encoder angles) is still the pre-impact one, the next
        one (``steps_since_switch == 1``) is the first after the jump.
        """
        return None if self._switch_step is None else self.step_count - self._switch_step

    def parse(self, obs: np.ndarray) -> Measurement:
        """Split a flat observation into a :class:`Measurement`."""
        s = self._slices
        stance = "right" if obs[self._stance_index] > 0.5 else "left"
        return Measurement(q=obs[s["q"]], dq=obs[s["dq"]], q_ref=obs[s["q_ref"]],
                           dq_ref=obs[s["dq_ref"]], ddq_ref=obs[s["ddq_ref"]], stance=stance)

    def _model(self, q: np.ndarray, dq: np.ndarray,
               stance: Any) -> tuple[np.ndarray, np.ndarray]:
        """Nominal M^ (kg m^2, (7, 7)) and h^ (N m, (7,)) at a state (rad, rad/s) with the
        ``stance`` foot pinned: ``nominal.dynamics``."""
        return self.nominal.dynamics(q, dq, stance)

    def _setup(self) -> None:
        """Precompute constant arrays from ``self.params`` (once, at construction)."""

    def _reset_state(self) -> None:
        """Clear the subclass's state."""

    def _control(self, meas: Measurement) -> np.ndarray:
        """Unclipped torque (N m, (7,)) for one measurement."""
        raise NotImplementedError

    def _after_clip(self, meas: Measurement, tau_raw: np.ndarray,
                    tau_applied: np.ndarray) -> None:
        """Hook after clipping (integrator updates that need the applied torque)."""
