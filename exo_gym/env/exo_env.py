"""``ExoFault-v0``: the 7-DOF sagittal exoskeleton walking a normal gait, with faults.

One control step (architecture.md section 1)::

    action (N m) -> clip to the torque limits -> actuator faults + torque noise
      -> MuJoCo (plant + interaction + disturbance torques) -> true state
      -> sensor faults + encoder noise -> observation
      -> info: ground truth (true state, delivered torque, ZMP, margin, cuff forces, ...)

:class:`ExoFaultEnv` is the one-copy case of the batched core
(:class:`exo_gym.env.core.PinnedCore`), which the vector env steps over ``n`` copies;
it translates the core's arrays into the single env's ``info``. :class:`ExoEnvBase`
holds what both grounds share (settings, wearer, reference, nominal model, cuffs,
rewards, spaces, rendering).
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.registration import EnvSpec

from exo_gym.env.config import EnvConfig, make_config
from exo_gym.env.core import (
    DOUBLE_SUPPORT_OBS,
    OBS_SIZE,
    OBSERVATION_STRUCTURE,
    PinnedCore,
    action_array,
    body_weight,
)
from exo_gym.env.interaction import CuffModel
from exo_gym.env.physics import PinnedPhysics
from exo_gym.env.rewards import RewardTerms
from exo_gym.env.support import SharedSupportDynamics
from exo_gym.faults import FaultEngine, Scenario, load_scenario
from exo_gym.faults.ranges import CUFF_INV_MASS_MAX, cuff_stability_number
from exo_gym.gait import GaitReference, WaistProfile
from exo_gym.joints import JOINT_NAMES, N_JOINTS, SIDES
from exo_gym.model.anthropometry import body_model
from exo_gym.model.builder import JointParams, compile_pair
from exo_gym.model.chain import NominalDynamics


def _check_cuff_stability(k: float, b: float, dt: float, k_card: bool, b_card: bool) -> None:
    """Refuse cuffs that the control period ``dt`` (s) cannot integrate stably.

    Parameters
    ----------
    k, b : float
        Effective cuff stiffness (N/m) and damping (N s/m).
    dt : float
        Control period (s): the cuff force is held over it.
    k_card, b_card : bool
        Whether the stiffness and damping come from the scenario card (``human:``)
        rather than the keyword arguments (named in the error).

    Raises
    ------
    ValueError
        If the cuff stability number of :mod:`exo_gym.faults.ranges` exceeds 1.
    """
    s = cuff_stability_number(k, b, dt)
    if s > 1.0:
        kn = "scenario human.cuff_stiffness" if k_card else "cuff_stiffness_n_m"
        bn = "scenario human.cuff_damping" if b_card else "cuff_damping_n_s_m"
        b_max = 1.0 / (dt * CUFF_INV_MASS_MAX) - 0.5 * k * dt
        raise ValueError(
            f"{kn}={k:g} N/m and {bn}={b:g} N s/m are not stable at control_hz={1 / dt:g}: "
            f"need control period * {CUFF_INV_MASS_MAX:g}/kg * (B + K * period / 2) <= 1, "
            f"got {s:.3g} (with this K, B <= {max(b_max, 0.0):.3g} N s/m); lower the cuff "
            "values, raise control_hz, or pass interaction=False")


def check_cuffs(cfg: EnvConfig, scenario: Scenario) -> tuple[float, float]:
    """The cuff stiffness (N/m) and damping (N s/m) of ``scenario`` under ``cfg``.

    The card's ``human:`` values take precedence over the keyword arguments; with
    interaction on, cuffs the control period cannot integrate stably are refused
    (``ValueError``, from :func:`_check_cuff_stability`).
    """
    hs = scenario.human
    k = hs.cuff_stiffness if hs.cuff_stiffness is not None else cfg.cuff_stiffness_n_m
    b = hs.cuff_damping if hs.cuff_damping is not None else cfg.cuff_damping_n_s_m
    if cfg.interaction:
        _check_cuff_stability(k, b, cfg.dt, hs.cuff_stiffness is not None,
                              hs.cuff_damping is not None)
    return k, b


def _first(value: Any) -> Any:
    """The first copy's value of a per-copy array, or the value shared by every copy."""
    return value[0] if type(value) is np.ndarray else value


class ExoEnvBase(gym.Env):
    """What both grounds' single environments share: settings, wearer, reference,
    nominal model, cuffs, rewards, spaces, rendering.

    Keyword arguments are those of :class:`exo_gym.env.config.EnvConfig` (validated;
    unknown ones raise). Subclasses set :attr:`physics` (the plant, with ``model``,
    ``data``, ``chain`` and ``stance``) and step it.
    """

    # Gymnasium declares metadata on the instance; here it is one shared constant.
    metadata: ClassVar[dict[str, Any]] = {  # type: ignore[misc]
        "render_modes": ["rgb_array"], "render_fps": 30}
    physics: Any

    def __init__(self, **kwargs: Any) -> None:
        self._spec: EnvSpec | None = None
        cfg: EnvConfig = make_config(**kwargs)
        self.config = cfg
        self.scenario: Scenario = load_scenario(cfg.scenario)
        self.render_mode = cfg.render_mode
        self.dt = cfg.dt
        self.duration = float(cfg.duration if cfg.duration is not None
                              else self.scenario.duration)
        self.n_steps = round(self.duration / self.dt)
        self.body = body_model(cfg.subject)
        jp = JointParams()
        if cfg.torque_limits is not None:
            # One limit per joint: the plant's actuators, the action space, the fault
            # engine and info all use limit i for joint i (left and right may differ).
            jp = JointParams(torque_limit_nm=dict(zip(JOINT_NAMES, cfg.torque_limits,
                                                      strict=True)))
        self.joint_params = jp
        self.torque_limits = jp.torque_limits()
        self._timestep = 1.0 / cfg.physics_hz
        self.nominal = self._new_nominal(
            compile_pair(self.body, joints=jp, friction=False, timestep_s=self._timestep))
        waist = cfg.waist_profile
        if waist is not None and not isinstance(waist, WaistProfile):
            waist = WaistProfile(tuple(float(v) for v in waist))
        self.reference = GaitReference(self.body, stride_time_s=cfg.stride_time, waist=waist)
        k, b = check_cuffs(cfg, self.scenario)
        self.cuffs = CuffModel(self.body.thigh_m, self.body.shank_m, k, b)
        self.rewards = RewardTerms(cfg.w_tracking, cfg.w_zmp, cfg.w_effort, cfg.w_interaction,
                                   self.torque_limits)
        self.observation_structure = dict(OBSERVATION_STRUCTURE)
        n_obs = OBS_SIZE
        if cfg.heel_strike == "event":
            self.observation_structure["double_support"] = DOUBLE_SUPPORT_OBS
            n_obs += 1
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_obs,), np.float64)
        self.action_space = gym.spaces.Box(-self.torque_limits, self.torque_limits,
                                           dtype=np.float64)
        self._renderers: dict[str, mujoco.Renderer] = {}

    def _new_nominal(self, models: dict[str, mujoco.MjModel]) -> NominalDynamics:
        """The controllers' nominal model from the nominal-parameter ``models``: with
        ``heel_strike="event"`` the shared-support model, which the core sets in double
        support."""
        if self.config.heel_strike == "event":
            return SharedSupportDynamics(models, self.torque_limits, self.body.heel_m,
                                         self.body.toe_m)
        return NominalDynamics(models, self.torque_limits)

    # ------------------------------------------------------------ Gymnasium conventions
    @property
    def model(self) -> mujoco.MjModel:
        """The plant's ``MjModel`` (as ``env.unwrapped.model`` of Gymnasium's MuJoCo envs).

        The pinned plant is two models, one rooted at each foot: this is the one of the
        current stance (it changes at each stance switch and, with plant uncertainty,
        at reset). The contact ground has one model.
        """
        return self.physics.model

    @property
    def data(self) -> mujoco.MjData:
        """The plant's ``MjData``, of :attr:`model` (the current stance's): the data
        MuJoCo steps."""
        return self.physics.data

    @property
    def spec(self) -> EnvSpec | None:
        """The ``EnvSpec`` of ``gym.make``, with ``max_episode_steps`` this env's own.

        ``gym.make`` assigns the spec after construction; an unset ``max_episode_steps``
        becomes the episode length in control steps (``duration * control_hz``, the
        chosen ``duration`` or the scenario's). The env truncates there itself, so no
        ``TimeLimit`` wrapper is needed; one given to ``gym.make`` keeps its own value.
        """
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self.n_steps)
        self._spec = value

    @property
    def body_weight_n(self) -> float:
        """Weight (N) of the simulated body (wearer and exoskeleton) of this episode's
        plant: its total mass times gravity; ``info["grf_z_n"]`` is in its units."""
        return body_weight(self.physics.model)

    # ------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """RGB image (H, W, 3) uint8 from a side camera following the pelvis."""
        if self.render_mode != "rgb_array":
            return None
        st = self.physics.stance
        r = self._renderers.get(st)
        if r is None:
            r = mujoco.Renderer(self.physics.model, self.config.render_height,
                                self.config.render_width)
            self._renderers[st] = r
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        pelvis = self.physics.data.xpos[self.physics.chain.body_id["pelvis"]]
        cam.lookat[:] = (pelvis[0], 0.0, 0.8)
        cam.distance = 3.0
        cam.azimuth = 90.0
        cam.elevation = -5.0
        r.update_scene(self.physics.data, camera=cam)
        return r.render().copy()

    def close(self) -> None:
        """Release renderers."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


class ExoFaultEnv(ExoEnvBase):
    """Pinned-stance exoskeleton gait-tracking environment with injected faults.

    Keyword arguments are those of :class:`exo_gym.env.config.EnvConfig` (validated;
    unknown ones raise). Observation: flat float64 vector, see
    :attr:`observation_structure`. Action: joint torques (N m), canonical order of
    :data:`exo_gym.joints.JOINT_NAMES`, bounded by the torque limits.

    Attributes
    ----------
    core : PinnedCore
        The batched core this env is the one-copy case of.
    """

    def __init__(self, **kwargs: Any) -> None:
        if kwargs.get("ground", "pinned") == "contact":
            raise ValueError("ground='contact' is ExoFaultContactEnv: use "
                             "gym.make('ExoFaultContact-v0') or gym.make('ExoFault-v0', "
                             "ground='contact')")
        super().__init__(**kwargs)
        self.fault_engine = FaultEngine(self.scenario, self.dt, self.torque_limits)
        self.core = PinnedCore(self.config, [self.scenario], self.body, self.joint_params,
                               self.reference, self.cuffs, self.rewards, batched=False,
                               faults=self.fault_engine.bank, nominal=self.nominal)
        self._copy = self.core.copies[0]
        self._reward_keys = tuple(f"reward_{k}" for k in self.rewards.names)

    @property
    def physics(self) -> PinnedPhysics:  # type: ignore[override]
        """The plant: its two stance models, their ``MjData`` and the impact map."""
        return self._copy.physics

    @property
    def perturbation(self) -> Any:
        """This episode's drawn plant perturbation (:mod:`exo_gym.faults.uncertainty`)."""
        return self._copy.perturbation

    @property
    def time(self) -> float:
        """Elapsed time in the episode (s)."""
        return int(self.core.k[0]) * self.dt

    # ------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode on the reference gait at heel strike of the right foot.

        Parameters
        ----------
        seed : int, optional
            Seeds every random stream of the episode (faults, noise, uncertainty,
            wearer variability, initial state).
        options : dict, optional
            Unused; accepted for the Gymnasium API.

        Returns
        -------
        observation : ndarray, shape (39,)
        info : dict
        """
        model = self.physics.chains["right"].model
        super().reset(seed=seed)
        self._copy.np_random = self.np_random  # the env's generator draws the episode
        self.core.reset(0, None)
        if self.physics.chains["right"].model is not model:
            self._renderers.clear()
        return self.core.obs[0].copy(), self.core.reset_values(0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply joint torques for one control period.

        Parameters
        ----------
        action : array_like, shape (7,)
            Commanded joint torques (N m), real numbers (int or float dtype); exactly
            shape (7,): (1, 7) and (7, 1) are refused, as are bool, complex, object and
            string dtypes (``ValueError`` saying what was given). Values beyond the
            limits are clipped (and flagged in ``info["saturated"]``), before any
            arithmetic on them, so that a huge value cannot overflow; NaN or inf raises
            ``ValueError`` naming the joint.
        """
        a = action_array(action, (N_JOINTS,), "action")
        r = self.core.step(a[None], single=True)
        v = r.values
        lo, hi = float(v["support_lo"][0]), float(v["support_hi"][0])
        info: dict[str, Any] = {
            "time": float(v["time"][0]), "phase": float(_first(v["phase"])),
            "q_true": v["q_true"][0], "dq_true": v["dq_true"][0],
            "q_ref": v["q_ref"][0], "dq_ref": v["dq_ref"][0],
            "torque_command": v["torque_command"][0],
            "torque_delivered": v["torque_delivered"][0], "saturated": v["saturated"][0],
            "com": v["com"][0], "cuff_force_n": v["cuff_force_n"][0],
            "stance": SIDES[v["stance"][0]], "stance_switched": bool(v["stance_switched"][0]),
            "landing": v["landing"][0], "swing_clearance_m": float(v["swing_clearance_m"][0]),
            "fell": bool(v["fell"][0]), "diverged": bool(v["diverged"][0]),
            "fault": v["fault"],
            "zmp": float(v["zmp"][0]), "zmp_cop": float(v["zmp_cop"][0]), "support": (lo, hi),
            "zmp_margin": float(v["zmp_margin"][0]),
            "double_support": bool(_first(v["double_support"])),
            "grf_z_n": float(v["grf_z_n"][0]),
        }
        for key in self._reward_keys:
            info[key] = float(v[key][0])
        return (r.obs[0], float(r.reward[0]), bool(r.terminated[0]), bool(r.truncated[0]),
                info)
