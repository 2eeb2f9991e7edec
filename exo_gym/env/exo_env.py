"""``ExoFault-v0``: the 7-DOF sagittal exoskeleton walking a normal gait, with faults.

One control step (architecture.md section 1)::

    action (N m) -> clip to the torque limits -> actuator faults + torque noise
      -> MuJoCo (plant + interaction + disturbance torques) -> true state
      -> sensor faults + encoder noise -> observation
      -> info: ground truth (true state, delivered torque, ZMP, margin, cuff forces, ...)

The environment only steps and reports: the physics lives in
:mod:`exo_gym.env.physics`, the reference in :mod:`exo_gym.gait`, the faults in
:mod:`exo_gym.faults`, rewards in :mod:`exo_gym.env.rewards`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.registration import EnvSpec

from exo_gym.env.config import EnvConfig, make_config
from exo_gym.env.interaction import CuffModel
from exo_gym.env.physics import PinnedPhysics
from exo_gym.env.rewards import RewardTerms
from exo_gym.env.zmp import support_margin
from exo_gym.faults import FaultEngine, Scenario, load_scenario, sample_uncertainty
from exo_gym.faults.ranges import CUFF_INV_MASS_MAX, cuff_stability_number
from exo_gym.gait import GaitReference, HumanIntent, WaistProfile
from exo_gym.joints import JOINT_NAMES, N_JOINTS
from exo_gym.model.anthropometry import body_model
from exo_gym.model.builder import JointParams, compile_pair
from exo_gym.model.chain import NominalDynamics

OBS_LAYOUT: tuple[tuple[str, int], ...] = (
    ("q", N_JOINTS), ("dq", N_JOINTS), ("q_ref", N_JOINTS), ("dq_ref", N_JOINTS),
    ("ddq_ref", N_JOINTS), ("phase", 2), ("stance", 1),
)


def _structure() -> dict[str, slice]:
    out, i = {}, 0
    for name, n in OBS_LAYOUT:
        out[name] = slice(i, i + n)
        i += n
    return out


OBSERVATION_STRUCTURE: dict[str, slice] = _structure()
OBS_SIZE: int = sum(n for _, n in OBS_LAYOUT)

_S = OBSERVATION_STRUCTURE
_OBS_Q, _OBS_DQ, _OBS_Q_REF, _OBS_DQ_REF = _S["q"], _S["dq"], _S["q_ref"], _S["dq_ref"]
# q_ref, dq_ref, ddq_ref are adjacent, in the order GaitReference.evaluate_stacked gives.
_OBS_REF = slice(_S["q_ref"].start, _S["ddq_ref"].stop)
assert _OBS_REF.stop - _OBS_REF.start == 3 * N_JOINTS
_OBS_INFO_REF = slice(_S["q_ref"].start, _S["dq_ref"].stop)
_OBS_SIN, _OBS_COS, _OBS_STANCE = _S["phase"].start, _S["phase"].start + 1, _S["stance"].start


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


def action_array(action: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``action`` as a float64 array of exactly ``shape``, or a ValueError.

    Parameters
    ----------
    action : array_like
        Joint torques (N m).
    shape : tuple of int
        The shape required: ``(7,)`` for one env, ``(n, 7)`` for ``n`` copies.
    name : str
        What to call it in the error (``"action"``, ``"actions"``).

    Returns
    -------
    ndarray of float64, shape ``shape``
        A view of ``action`` when it is already float64, else a converted copy.

    Raises
    ------
    ValueError
        For another shape, or a dtype that is not a real number (bool, complex,
        object, strings); the message says what was given.
    """
    a = np.asarray(action)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be real numbers (int or float dtype, torques in N m), "
                         f"got dtype {a.dtype} from {type(action).__name__}")
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape} (torques in N m), got {a.shape}")
    return a if a.dtype == np.float64 else a.astype(np.float64)


class ExoFaultEnv(gym.Env):
    """Pinned-stance exoskeleton gait-tracking environment with injected faults.

    Keyword arguments are those of :class:`exo_gym.env.config.EnvConfig` (validated;
    unknown ones raise). Observation: flat float64 vector, see
    :attr:`observation_structure`. Action: joint torques (N m), canonical order of
    :data:`exo_gym.joints.JOINT_NAMES`, bounded by the torque limits.
    """

    # Gymnasium declares metadata on the instance; here it is one shared constant.
    metadata: ClassVar[dict[str, Any]] = {  # type: ignore[misc]
        "render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, **kwargs: Any) -> None:
        self._spec: EnvSpec | None = None
        cfg: EnvConfig = make_config(**kwargs)
        if cfg.ground == "contact" and type(self) is ExoFaultEnv:
            raise ValueError("ground='contact' is ExoFaultContactEnv: use "
                             "gym.make('ExoFaultContact-v0') or gym.make('ExoFault-v0', "
                             "ground='contact')")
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
        self._joint_params = jp
        self.torque_limits = jp.torque_limits()
        timestep = 1.0 / cfg.physics_hz
        self._timestep = timestep
        self.nominal = self._new_nominal(
            compile_pair(self.body, joints=jp, friction=False, timestep_s=timestep))
        waist = cfg.waist_profile
        if waist is not None and not isinstance(waist, WaistProfile):
            waist = WaistProfile(tuple(float(v) for v in waist))
        self.reference = GaitReference(self.body, stride_time_s=cfg.stride_time, waist=waist)
        self.fault_engine = FaultEngine(self.scenario, self.dt, self.torque_limits)
        self._plant_cache: tuple[dict[str, mujoco.MjModel], dict[str, mujoco.MjModel]] | None = None
        self.physics = self._new_physics(*self._plant_models(None))
        hs = self.scenario.human
        k = hs.cuff_stiffness if hs.cuff_stiffness is not None else cfg.cuff_stiffness_n_m
        b = hs.cuff_damping if hs.cuff_damping is not None else cfg.cuff_damping_n_s_m
        if cfg.interaction:
            _check_cuff_stability(k, b, cfg.dt, hs.cuff_stiffness is not None,
                                  hs.cuff_damping is not None)
        self.cuffs = CuffModel(self.body.thigh_m, self.body.shank_m, k, b)
        self.rewards = RewardTerms(cfg.w_tracking, cfg.w_zmp, cfg.w_effort, cfg.w_interaction,
                                   self.torque_limits)
        self.observation_structure = dict(OBSERVATION_STRUCTURE)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float64)
        self.action_space = gym.spaces.Box(-self.torque_limits, self.torque_limits,
                                           dtype=np.float64)
        self._obs = np.zeros(OBS_SIZE)
        self._renderers: dict[str, mujoco.Renderer] = {}
        self._k = 0
        self._q_meas_prev = np.zeros(N_JOINTS)
        self._neg_margin_s = 0.0
        self._zero = np.zeros(N_JOINTS)
        self._intent: HumanIntent | None = None
        self._fell = False
        self._last_zmp: dict[str, Any] = dict(self._NO_ZMP)
        self._neg_lim = -self.torque_limits
        self._reward_keys = {k: f"reward_{k}" for k in self.rewards.names}
        self._zero_rewards = {f"reward_{k}": 0.0 for k in self.rewards.names}
        self._obs_t = math.nan
        self._obs_phase = 0.0

    # ------------------------------------------------------------ construction
    def _plant_models(self, perturbation: Any) -> tuple[dict[str, mujoco.MjModel],
                                                         dict[str, mujoco.MjModel]]:
        """Pinned plant pair and its floating-root twin (for the impact map)."""
        if perturbation is None or perturbation.is_identity:
            if self._plant_cache is None:
                self._plant_cache = self._compile(self.body, self._joint_params)
            return self._plant_cache
        body = perturbation.apply(self.body)
        jp = JointParams(
            damping_nms=self._joint_params.damping_nms,
            frictionloss_nm=self._joint_params.frictionloss_nm,
            armature_kgm2=self._joint_params.armature_kgm2,
            torque_limit_nm=self._joint_params.torque_limit_nm,
            friction_scale=tuple(float(v) for v in perturbation.friction_array),
        )
        return self._compile(body, jp)

    def _compile(self, body: Any, jp: JointParams) -> tuple[dict[str, mujoco.MjModel],
                                                            dict[str, mujoco.MjModel]]:
        fr, ts = self.config.friction, self._timestep
        return (compile_pair(body, joints=jp, friction=fr, timestep_s=ts),
                compile_pair(body, joints=jp, friction=fr, timestep_s=ts, floating=True))

    def _new_nominal(self, models: dict[str, mujoco.MjModel]) -> NominalDynamics:
        """The controllers' nominal model from the nominal-parameter ``models``."""
        return NominalDynamics(models, self.torque_limits)

    def _new_physics(self, models: dict[str, mujoco.MjModel],
                     floating: dict[str, mujoco.MjModel]) -> PinnedPhysics:
        """The plant object for compiled ``models`` (and their floating-root twins)."""
        return PinnedPhysics(models, self.config.n_substeps, floating)

    def _update_stance(self, t: float) -> bool:
        """Switch stance at the reference's heel strikes; True if it switched at ``t`` (s)."""
        if self.reference.stance(t) != self.physics.stance:
            self.physics.switch_stance()
            return True
        return False

    def _update_fall(self, margin: float) -> None:
        """A fall: the ZMP margin (m) negative for longer than ``fall_tolerance_s``."""
        self._neg_margin_s = self._neg_margin_s + self.dt if margin < 0.0 else 0.0
        if self._neg_margin_s > self.config.fall_tolerance_s:
            self._fell = True

    @property
    def time(self) -> float:
        """Elapsed time in the episode (s)."""
        return self._k * self.dt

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
        """The plant's ``MjData``, of :attr:`model` (the current stance's)."""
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
        observation : ndarray, shape (38,)
        info : dict
        """
        super().reset(seed=seed)
        seeds = self.np_random.integers(0, 2**63 - 1, size=4)
        rng_fault, rng_unc, rng_human, rng_init = (np.random.default_rng(int(s)) for s in seeds)
        pert = sample_uncertainty(self.scenario.uncertainty, rng_unc)
        models, floating = self._plant_models(pert)
        if models["right"] is not self.physics.chains["right"].model:
            self.physics = self._new_physics(models, floating)
            self._renderers.clear()
        self.perturbation = pert
        self.fault_engine.reset(rng_fault)
        hs = self.scenario.human
        self._intent = HumanIntent(self.reference, rng_human, stride_time_cv=hs.stride_time_cv,
                                   amplitude_cv=hs.amplitude_cv)
        q0, dq0, _ = self.reference.evaluate(0.0)
        q0 = q0 + rng_init.uniform(-1.0, 1.0, N_JOINTS) * self.config.reset_noise_scale
        self.physics.reset(q0, dq0, "right", 0.0)
        self.cuffs.reset()
        self._k = 0
        self._neg_margin_s = 0.0
        self._fell = False
        self._last_zmp = dict(self._NO_ZMP)
        q_meas = self.fault_engine.sensor(0.0, q0)
        # Seed the encoder difference so the first velocity reading is the true one.
        self._q_meas_prev = q_meas - dq0 * self.dt
        self._write_obs(q_meas, 0.0)
        info = self._info(np.zeros(N_JOINTS), np.zeros(N_JOINTS), np.zeros(N_JOINTS, bool),
                          switched=False, diverged=False, reward_terms={})
        return self._obs.copy(), info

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
        lim = self.torque_limits
        # np.clip, without its dispatch overhead; it passes NaN through, clips inf.
        tau_cmd = np.minimum(np.maximum(a, self._neg_lim), lim)
        saturated = tau_cmd != a
        # The clipped torques are bounded: one dot product screens them for NaN; an
        # infinite command is one that saturated.
        if not math.isfinite(tau_cmd.dot(tau_cmd)) or (saturated.any()
                                                       and not np.isfinite(a).all()):
            bad = [JOINT_NAMES[i] for i in np.flatnonzero(~np.isfinite(a))]
            raise ValueError(f"action is not finite for joint(s) {bad}: {a}")
        dt = self.dt
        t = self._k * dt
        ph = self.physics
        engine = self.fault_engine
        q, dq = ph.q(), ph.dq()
        tau_del = engine.actuator(t, tau_cmd, q, dq)
        extra = engine.disturbance(t)
        if self.config.interaction:
            intent = self._intent
            assert intent is not None
            if intent.exact:  # the wearer intends the reference: reuse this step's
                q_h, dq_h = self._ref_now[0], self._ref_now[1]
            else:
                q_h, dq_h, _ = intent.evaluate(t)
            extra += self.cuffs.compute(q, dq, q_h, dq_h)
        ok = ph.step(tau_del, extra)
        self._k += 1
        t_new = self._k * dt
        if not ok:
            info = self._info(tau_cmd, tau_del, saturated, switched=False, diverged=True,
                              reward_terms={})
            info.update(self._last_zmp)
            return self._obs.copy(), 0.0, True, False, info
        zmp_mb, zmp_cop = ph.zmp()
        self._last_zmp = self._zmp_info(zmp_mb, zmp_cop, t)
        switched = self._update_stance(t_new)
        q_true = ph.q()
        q_meas = engine.sensor(t_new, q_true)
        self._write_obs(q_meas, t_new)
        margin = self._last_zmp["zmp_margin"]
        self._update_fall(margin)
        terms = self.rewards.compute(q_true - self._obs[_OBS_Q_REF], margin, tau_cmd,
                                     self.cuffs.force_n)
        reward = float(sum(terms.values()))
        terminated = bool(self._fell and self.config.terminate_on_fall)
        truncated = bool(self._k >= self.n_steps and not terminated)
        info = self._info(tau_cmd, tau_del, saturated, switched=switched, diverged=False,
                          reward_terms=terms)
        return self._obs.copy(), reward, terminated, truncated, info

    # ------------------------------------------------------------ helpers
    def _write_obs(self, q_meas: np.ndarray, t: float) -> None:
        o, ref = self._obs, self.reference
        v = ref.evaluate_stacked(t)
        self._ref_now = (v[:N_JOINTS], v[N_JOINTS:2 * N_JOINTS], v[2 * N_JOINTS:])
        o[_OBS_Q] = q_meas
        dq = o[_OBS_DQ]
        np.subtract(q_meas, self._q_meas_prev, out=dq)
        dq /= self.dt
        self._q_meas_prev = q_meas
        o[_OBS_REF] = v
        phase = ref.phase(t)
        self._obs_t, self._obs_phase = t, phase
        o[_OBS_SIN] = math.sin(2 * math.pi * phase)
        o[_OBS_COS] = math.cos(2 * math.pi * phase)
        o[_OBS_STANCE] = 1.0 if self.physics.stance == "right" else 0.0

    def _zmp_info(self, zmp_mb: float, zmp_cop: float, t: float) -> dict[str, Any]:
        double = self.reference.double_support(t)
        support = self.physics.support(double)
        # No ZMP exists when the ground would have to pull (vertical reaction <= 0):
        # the foot lifts off, which is a loss of balance like a ZMP outside the support.
        margin = support_margin(zmp_mb, support) if math.isfinite(zmp_mb) else -math.inf
        return {"zmp": zmp_mb, "zmp_cop": zmp_cop, "support": support,
                "zmp_margin": margin, "double_support": double,
                "grf_z_n": self.physics.vertical_reaction()}

    _NO_ZMP: ClassVar[dict[str, Any]] = {"zmp": np.nan, "zmp_cop": np.nan,
                                         "support": (np.nan, np.nan), "zmp_margin": np.nan,
                                         "double_support": True, "grf_z_n": np.nan}

    @property
    def body_weight_n(self) -> float:
        """Weight (N) of the simulated body (wearer and exoskeleton) of this episode's
        plant: its total mass times gravity; ``info["grf_z_n"]`` is in its units."""
        m = self.physics.model
        # fsum: the same bits whichever foot the model is rooted at (its body order).
        return math.fsum(m.body_mass.tolist()) * -float(m.opt.gravity[2])

    def _info(self, tau_cmd: np.ndarray, tau_del: np.ndarray, saturated: np.ndarray, *,
              switched: bool, diverged: bool, reward_terms: dict[str, float]) -> dict[str, Any]:
        """The step's ``info``: new arrays only (nothing in it is reused by a later step).

        ``tau_cmd``, ``tau_del`` and ``saturated`` are stored as they are: the callers
        pass arrays made for this step alone.
        """
        ph = self.physics
        t = self._k * self.dt
        # The phase of the observation just written, unless the step ended before it.
        phase = self._obs_phase if t == self._obs_t else self.reference.phase(t)
        # q_ref and dq_ref are adjacent in the observation: one copy, two views of it.
        ref = self._obs[_OBS_INFO_REF].copy()
        info: dict[str, Any] = {
            "time": t,
            "phase": phase,
            "q_true": ph.q(),
            "dq_true": ph.dq(),
            "q_ref": ref[:N_JOINTS],
            "dq_ref": ref[N_JOINTS:],
            "torque_command": tau_cmd,
            "torque_delivered": tau_del,
            "saturated": saturated,
            "com": ph.com(),
            "cuff_force_n": self.cuffs.force_n.copy(),
            "stance": ph.stance,
            "stance_switched": switched,
            "landing": ph.landing.copy() if switched else np.zeros(4),
            "swing_clearance_m": ph.swing_clearance(),
            "fell": self._fell,
            "diverged": diverged,
            "fault": self.fault_engine.info(),
        }
        info.update(self._last_zmp)
        if reward_terms:
            keys = self._reward_keys
            for k, v in reward_terms.items():
                info[keys[k] if k in keys else f"reward_{k}"] = v
        else:
            info.update(self._zero_rewards)
        return info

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
