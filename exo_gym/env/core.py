"""The one step of ``ExoFault-v0``, over ``n`` copies: :class:`PinnedCore`.

The single environment (:class:`exo_gym.env.exo_env.ExoFaultEnv`) is its one-copy
case and the vector environment (:class:`exo_gym.env.vector.ExoFaultVectorEnv`) its
``n``-copy case; both only translate its arrays into their own ``info`` layouts. One
control step, for the copies that step::

    torques (n, 7) -> clip to the limits -> actuator faults + torque noise (FaultBank)
      -> cuff torques (kernels.cuff_torques) + disturbance
      -> MuJoCo: every copy's plant (one MjData for one copy, MuJoCo's batch API for many)
      -> readings (kernels.read_plants): joint state, both ZMPs, support, CoM, clearance
      -> stance switch with the impact map (per copy, at the reference's heel strikes)
      -> sensor faults + encoder noise -> observation (kernels.observe) -> rewards

State lives in arrays of shape (n, ...); each copy's rare and stateful parts (its
random generator, plant models and impact map, wearer) in an :class:`EnvCopy`. The
reference, its phase, stance and double support are evaluated once per distinct time,
not once per copy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import repeat
from typing import Any

import mujoco
import numpy as np
from gymnasium.utils import seeding

from exo_gym.env import kernels as kn
from exo_gym.env.batch import OUTPUTS, PhysicsBatch
from exo_gym.env.closed_chain import support_cop
from exo_gym.env.config import EnvConfig
from exo_gym.env.interaction import CuffModel
from exo_gym.env.physics import PinnedPhysics
from exo_gym.env.rewards import SCALES, RewardTerms
from exo_gym.env.stance_events import LIFT_LOAD_FRACTION, StanceEvents
from exo_gym.env.support import share_table
from exo_gym.faults import Scenario, sample_uncertainty
from exo_gym.faults.bank import FaultBank
from exo_gym.faults.engine import NO_FAULT_TYPES
from exo_gym.gait import GaitReference, HumanIntent
from exo_gym.gait.pattern import Lengths
from exo_gym.joints import JOINT_NAMES, N_JOINTS, SIDES
from exo_gym.model.anthropometry import BodyModel
from exo_gym.model.builder import JointParams, compile_pair
from exo_gym.model.chain import Chain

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

_Q_REF, _DQ_REF = OBSERVATION_STRUCTURE["q_ref"], OBSERVATION_STRUCTURE["dq_ref"]
# The kernels write q, dq, q_ref, dq_ref, ddq_ref, phase (sin, cos), stance in this order.
assert OBS_SIZE == 38 and _Q_REF == slice(14, 21) and _DQ_REF == slice(21, 28)
DOUBLE_SUPPORT_OBS = slice(OBS_SIZE, OBS_SIZE + 1)
"""With ``heel_strike="event"``: the observation's last entry, 1.0 in double support
(both feet on the ground, the chain closed) and 0.0 in single support."""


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


_BAD_WARNINGS = np.array([int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC,
                                            mujoco.mjtWarning.mjWARN_BADQVEL,
                                            mujoco.mjtWarning.mjWARN_BADQPOS)], dtype=np.int64)
# The last step's ZMP quantities (reported again by a step that diverges): info name and
# column of the readings.
_LAST = (("zmp", kn.R_ZMP), ("zmp_cop", kn.R_COP), ("zmp_margin", kn.R_MARGIN),
         ("support_lo", kn.R_LO), ("support_hi", kn.R_HI), ("grf_z_n", kn.R_GRF))


def model_index(chain: Chain) -> np.ndarray:
    """The :data:`exo_gym.env.kernels.N_INDEX` indices of one stance model."""
    sid = chain.site_id
    st, sw = ("r", "l") if chain.stance == "right" else ("l", "r")
    idx = [chain.root_body, int(chain.model.body_rootid[chain.root_body]),
           sid[f"heel_{st}"], sid[f"toe_{st}"], sid[f"heel_{sw}"], sid[f"toe_{sw}"],
           sid["heel_r"], sid["toe_r"], sid["heel_l"], sid["toe_l"],
           *chain.qadr.tolist(), *chain.dadr.tolist()]
    return np.array(idx, dtype=np.int64)


class _Views:
    """One stance model's arrays as :func:`exo_gym.env.kernels.read_plants` reads them,
    over the rows of a :class:`PhysicsBatch` or over one ``MjData`` (one row)."""

    def __init__(self, chain: Chain, arrays: dict[str, np.ndarray],
                 clock: Any = None) -> None:
        self.chain = chain
        self._clock = clock
        self.index = model_index(chain)
        self.qadr, self.dadr = chain.qadr, chain.dadr
        a = arrays
        self.qpos, self.qvel, self.ctrl, self.qfrc = a["qpos"], a["qvel"], a["ctrl"], a["qfrc"]
        self.warnings = a["warnings"]
        self.arrays = a
        self.lead_body = chain.body_id["foot_l" if chain.stance == "right" else "foot_r"]
        self.args = (a["qpos"], a["qvel"], a["warnings"], _BAD_WARNINGS, a["xipos"], a["cvel"],
                     a["cacc"], a["subtree_com"], a["site_xpos"], a["cfrc_int"])

    @classmethod
    def of_data(cls, chain: Chain, data: mujoco.MjData) -> _Views:
        """Views of one ``MjData`` as a batch of one row (its buffers never move)."""
        d = data
        return cls(chain, {"qpos": d.qpos[None], "qvel": d.qvel[None], "ctrl": d.ctrl[None],
                           "qfrc": d.qfrc_applied[None], "warnings": d.warning.number[None],
                           "xipos": d.xipos[None], "cvel": d.cvel[None], "cacc": d.cacc[None],
                           "subtree_com": d.subtree_com[None], "site_xpos": d.site_xpos[None],
                           "cfrc_int": d.cfrc_int[None], "cfrc_ext": d.cfrc_ext[None]},
                   lambda: np.array([d.time]))

    @classmethod
    def of_batch(cls, chain: Chain, batch: PhysicsBatch) -> _Views:
        """Views of a :class:`PhysicsBatch`'s state rows and outputs."""
        st, off = batch.state, batch.offset
        return cls(chain, {"qpos": st[:, off["qpos"]], "qvel": st[:, off["qvel"]],
                           "ctrl": st[:, off["ctrl"]], "qfrc": st[:, off["qfrc_applied"]],
                           "warnings": batch.warnings, **batch.out},
                   lambda: st[:, off["time"]][:, 0].copy())

    def time(self) -> np.ndarray:
        """Each row's simulation time (s), shape (rows,)."""
        return self._clock()

    def read(self, rows: np.ndarray, mass: np.ndarray, inertia_y: np.ndarray,
             double: np.ndarray, out: np.ndarray, healthy: np.ndarray) -> None:
        """:func:`exo_gym.env.kernels.read_plants` of ``rows`` into ``out``/``healthy``."""
        kn.read_plants(rows, *self.args, mass, inertia_y, self.index, double, out, healthy)

    def close_readings(self, row: int, min_load_n: float, out: np.ndarray) -> float:
        """A closed chain's readings into ``out`` (one row of ``read_plants``'s layout):
        both feet's centre of pressure and vertical load, and the support interval
        (both feet while each carries ``min_load_n`` N or more, else the loaded one)
        with its margin. Returns the stance (trailing) foot's load (N)."""
        a, idx = self.arrays, self.index
        trail = a["cfrc_int"][row, idx[kn.I_ROOT]]
        wrench = trail + a["cfrc_ext"][row, self.lead_body]
        out[kn.R_COP] = support_cop(wrench, a["subtree_com"][row, idx[kn.I_ROOT_COP]])
        out[kn.R_GRF] = wrench[5]
        trail_fz, lead_fz = float(trail[5]), float(wrench[5] - trail[5])
        if min(trail_fz, lead_fz) < min_load_n:
            heel, toe = ((kn.I_HEEL, kn.I_TOE) if trail_fz >= lead_fz
                         else (kn.I_SW_HEEL, kn.I_SW_TOE))
            x = a["site_xpos"][row]
            out[kn.R_LO], out[kn.R_HI] = x[idx[heel], 0], x[idx[toe], 0]
            z = out[kn.R_ZMP]
            out[kn.R_MARGIN] = (min(z - out[kn.R_LO], out[kn.R_HI] - z) if math.isfinite(z)
                                else -np.inf)
        return trail_fz


_Plant = tuple[dict[str, mujoco.MjModel], dict[str, mujoco.MjModel] | None]
"""A copy's stance models and their floating twins (None without a clock switch)."""


class EnvCopy:
    """One copy's own parts: scenario, episode length, random generator, plant, wearer.

    Parameters
    ----------
    config : EnvConfig
        The env's settings.
    scenario : Scenario
        This copy's card.
    body : BodyModel
        The nominal wearer-plus-exoskeleton body.
    joint_params : JointParams
        Joint damping, friction, armature and torque limits.
    reference : GaitReference
        The gait reference (shared by the copies).

    Attributes
    ----------
    physics : PinnedPhysics
        The copy's plant (its two stance models, their ``MjData`` and the impact map);
        replaced at a reset that draws a perturbed plant.
    n_steps : int
        Episode length (control steps).
    intent : HumanIntent or None
        The wearer's intended gait of the episode (None before the first reset).
    """

    def __init__(self, config: EnvConfig, scenario: Scenario, body: BodyModel,
                 joint_params: JointParams, reference: GaitReference) -> None:
        self.config = config
        self.scenario = scenario
        self.duration = float(config.duration if config.duration is not None
                              else scenario.duration)
        self.n_steps = round(self.duration / config.dt)
        self.body = body
        self._jp = joint_params
        self.reference = reference
        self._cache: _Plant | None = None
        models, floating = self.plant_models(None)
        self.physics = PinnedPhysics(models, config.n_substeps, floating)
        self.perturbation: Any = None
        self.intent: HumanIntent | None = None
        self._np_random: np.random.Generator | None = None

    @property
    def np_random(self) -> np.random.Generator:
        """The copy's episode generator (as ``gymnasium.Env.np_random``)."""
        if self._np_random is None:
            self._np_random, _ = seeding.np_random()
        return self._np_random

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self._np_random = value

    @property
    def body_weight_n(self) -> float:
        """Weight (N) of this episode's simulated body (:func:`body_weight`)."""
        return body_weight(self.physics.model)

    def plant_models(self, perturbation: Any) -> _Plant:
        """The pinned plant pair for ``perturbation`` (None: nominal) and its floating-root
        twin for the clock switch's impact map (None with ``heel_strike="event"``); the
        nominal pair is compiled once."""
        if perturbation is None or perturbation.is_identity:
            if self._cache is None:
                self._cache = self._compile(self.body, self._jp)
            return self._cache
        jp = self._jp
        return self._compile(perturbation.apply(self.body), JointParams(
            damping_nms=jp.damping_nms, frictionloss_nm=jp.frictionloss_nm,
            armature_kgm2=jp.armature_kgm2, torque_limit_nm=jp.torque_limit_nm,
            friction_scale=tuple(float(v) for v in perturbation.friction_array)))

    def _compile(self, body: Any, jp: JointParams) -> _Plant:
        cfg = self.config
        fr, ts = cfg.friction, 1.0 / cfg.physics_hz
        if cfg.heel_strike == "event":
            # Double support closes the chain at the landed foot; no floating twin needed.
            return compile_pair(body, joints=jp, friction=fr, timestep_s=ts, anchor=True), None
        return (compile_pair(body, joints=jp, friction=fr, timestep_s=ts),
                compile_pair(body, joints=jp, friction=fr, timestep_s=ts, floating=True))

    def reset(self, seed: int | None) -> tuple[np.random.Generator, np.ndarray, np.ndarray, bool]:
        """Start an episode: draw its plant, wearer and initial state (the env's streams).

        Parameters
        ----------
        seed : int or None
            Reseeds the copy's generator (as ``gymnasium.Env.reset``); None continues it.

        Returns
        -------
        rng_fault : numpy.random.Generator
            The fault engine's episode generator.
        q0, dq0 : ndarray, shape (7,)
            Initial joint positions (rad) and velocities (rad/s).
        new_plant : bool
            True when the plant was rebuilt (another perturbation was drawn).
        """
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
        seeds = self.np_random.integers(0, 2**63 - 1, size=4)
        rng_fault, rng_unc, rng_human, rng_init = (np.random.default_rng(int(s)) for s in seeds)
        pert = sample_uncertainty(self.scenario.uncertainty, rng_unc)
        models, floating = self.plant_models(pert)
        new_plant = models["right"] is not self.physics.chains["right"].model
        if new_plant:
            self.physics = PinnedPhysics(models, self.config.n_substeps, floating)
        self.perturbation = pert
        hs = self.scenario.human
        self.intent = HumanIntent(self.reference, rng_human, stride_time_cv=hs.stride_time_cv,
                                  amplitude_cv=hs.amplitude_cv)
        q0, dq0, _ = self.reference.evaluate(0.0)
        q0 = q0 + rng_init.uniform(-1.0, 1.0, N_JOINTS) * self.config.reset_noise_scale
        if self.config.heel_strike == "event":
            # Phase 0 is the right heel strike: both feet down, the left one trailing.
            self.physics.reset(q0, dq0, "left", 0.0)
            self.physics.touch_down()
            dq0 = self.physics.dq().copy()
        else:
            self.physics.reset(q0, dq0, "right", 0.0)
        return rng_fault, q0, dq0, new_plant


class _DataPlants:
    """One copy stepped on its own ``MjData`` (``mj_step``): the one-copy plant.

    ``env.unwrapped.data`` is then the data MuJoCo steps, as in Gymnasium's MuJoCo envs.
    """

    def __init__(self, copy: EnvCopy) -> None:
        self.copy = copy
        self.views: list[_Views] = []
        self._kept: dict[int, tuple[mujoco.MjModel, mujoco.MjData]] = {}
        self.bind(0)

    def bind(self, i: int) -> None:
        """Take the views of the copy's (possibly new) plant."""
        ph = self.copy.physics
        self.views = [_Views.of_data(ph.chains[s], ph.datas[s]) for s in SIDES]

    def joint_state(self, stance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions and velocities, (1, 7) each."""
        v = self.views[stance[0]]
        return v.qpos[0][v.qadr][None], v.qvel[0][v.dadr][None]

    def step(self, tau: np.ndarray, extra: np.ndarray, stance: np.ndarray,
             stepping: np.ndarray | None) -> None:
        """Advance one control period; None: no MuJoCo error is reported on one ``MjData``
        (a diverged state shows in the readings' health test)."""
        self.copy.physics.step(tau[0], extra[0])

    def read(self, stance: np.ndarray, mass: np.ndarray, inertia_y: np.ndarray,
             double: np.ndarray, out: np.ndarray, healthy: np.ndarray) -> None:
        """The readings of the copy's current stance model."""
        s = int(stance[0])
        self.views[s].read(_ROW0, mass[s], inertia_y[s], double, out, healthy)

    def switch(self, i: int) -> np.ndarray:
        """Pass stance to the other foot (impact map); the landing report (4,)."""
        ph = self.copy.physics
        ph.switch_stance()
        return ph.landing.copy()

    def touch(self, i: int) -> np.ndarray:
        """The swing foot lands where it is (closed chain); the landing report (4,)."""
        ph = self.copy.physics
        ph.touch_down()
        return ph.landing.copy()

    def lift(self, i: int) -> None:
        """Toe-off: the leading foot becomes the root."""
        self.copy.physics.lift_off()

    def enforce(self, i: int) -> None:
        """Project the closed chain's state onto the loop (positions and velocities only:
        the derived fields and warnings stay those of the step, as over copies, so the
        step's readings are the same bits on one ``MjData`` and in a batch)."""
        ph = self.copy.physics
        m, d = ph.model, ph.data
        keep = self._kept.get(id(m))
        if keep is None or keep[0] is not m:
            keep = self._kept[id(m)] = (m, mujoco.MjData(m))
        mujoco.mj_copyData(keep[1], m, d)
        ph.enforce()
        q, v = d.qpos.copy(), d.qvel.copy()
        mujoco.mj_copyData(d, m, keep[1])
        d.qpos[:] = q
        d.qvel[:] = v

    def close(self) -> None:
        """Nothing to free."""


_ROW0 = np.zeros(1, dtype=np.int64)


class _BatchPlants:
    """``n`` copies stepped by MuJoCo's batch API: one :class:`PhysicsBatch` per stance
    model (row ``i`` of a batch is live while copy ``i`` stands on that foot).

    Without model uncertainty the copies' plants are one model but for where the stance
    foot stands: a batch then runs one model with per-copy body positions.
    """

    def __init__(self, copies: Sequence[EnvCopy]) -> None:
        self.copies = copies
        shared = all(getattr(c.scenario.uncertainty, f) == 0.0 for c in copies
                     for f in ("mass", "inertia", "com", "friction"))
        ph0 = copies[0].physics
        # A closed chain's readings need the landing weld's wrench on the leading foot.
        outputs = OUTPUTS + (("cfrc_ext",) if ph0.closures is not None else ())
        self.batches = [PhysicsBatch([c.physics.chains[s].model for c in copies], shared,
                                     outputs)
                        for s in SIDES]
        self.views = [_Views.of_batch(ph0.chains[s], b)
                      for s, b in zip(SIDES, self.batches, strict=True)]
        self.n_sub = ph0.n_substeps

    def bind(self, i: int) -> None:
        """Make copy ``i``'s freshly reset plant the batch's row ``i``."""
        ph = self.copies[i].physics
        self.batches[SIDES.index(ph.stance)].load(i, ph.model, ph.data)

    def joint_state(self, stance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions and velocities of every copy, (n, 7) each."""
        right = stance == 0
        v = self.views
        if right.all() or not right.any():
            b = v[int(stance[0])]
            return b.qpos[:, b.qadr], b.qvel[:, b.dadr]
        m = right[:, None]
        return (np.where(m, v[0].qpos[:, v[0].qadr], v[1].qpos[:, v[1].qadr]),
                np.where(m, v[0].qvel[:, v[0].dadr], v[1].qvel[:, v[1].dadr]))

    def step(self, tau: np.ndarray, extra: np.ndarray, stance: np.ndarray,
             stepping: np.ndarray | None) -> np.ndarray | None:
        """Advance the stepping copies (all if None) one control period; MuJoCo's
        per-copy error flags (n,), None if no copy failed."""
        failed = np.zeros(len(self.copies), dtype=bool)
        for b, (batch, view) in enumerate(zip(self.batches, self.views, strict=True)):
            here = stance == b
            if stepping is not None:
                here &= stepping
            if not here.any():
                continue
            view.ctrl[:] = tau
            view.qfrc[:, view.dadr] = extra
            if here.all():
                failed |= batch.step(self.n_sub)
            else:
                failed |= batch.step(self.n_sub, np.flatnonzero(here))
        return failed if failed.any() else None

    def read(self, stance: np.ndarray, mass: np.ndarray, inertia_y: np.ndarray,
             double: np.ndarray, out: np.ndarray, healthy: np.ndarray) -> None:
        """The readings of every copy from the model it stands on."""
        for b, view in enumerate(self.views):
            rows = np.flatnonzero(stance == b)
            if rows.size:
                view.read(rows, mass[b], inertia_y[b], double, out, healthy)

    def switch(self, i: int) -> np.ndarray:
        """Pass copy ``i``'s stance to its other foot (impact map, on its own ``MjData``)."""
        ph = self.copies[i].physics
        self.batches[SIDES.index(ph.stance)].save(i, ph.model, ph.data)
        ph.switch_stance()
        self.batches[SIDES.index(ph.stance)].load(i, ph.model, ph.data)
        return ph.landing.copy()

    def touch(self, i: int) -> np.ndarray:
        """Copy ``i``'s swing foot lands where it is (on its own ``MjData``)."""
        ph = self.copies[i].physics
        b = self.batches[SIDES.index(ph.stance)]
        b.save(i, ph.model, ph.data)
        ph.touch_down()
        b.load(i, ph.model, ph.data)
        return ph.landing.copy()

    def lift(self, i: int) -> None:
        """Copy ``i``'s toe-off: its leading foot becomes the root."""
        ph = self.copies[i].physics
        self.batches[SIDES.index(ph.stance)].save(i, ph.model, ph.data)
        ph.lift_off()
        self.batches[SIDES.index(ph.stance)].load(i, ph.model, ph.data)

    def enforce(self, i: int) -> None:
        """Project copy ``i``'s closed chain onto the loop (positions and velocities only:
        its warnings and derived outputs stay those of the step)."""
        ph = self.copies[i].physics
        b = self.batches[SIDES.index(ph.stance)]
        b.save(i, ph.model, ph.data)
        ph.enforce()
        b.state[i, b.offset["qpos"]] = ph.data.qpos
        b.state[i, b.offset["qvel"]] = ph.data.qvel

    def close(self) -> None:
        """Free the batches."""
        for batch in self.batches:
            batch.close()


class StepArrays:
    """What one core step gives, per copy (arrays of shape (n, ...), new each step).

    Attributes
    ----------
    obs : ndarray, shape (n, 39), (n, 38) with ``heel_strike="clock"``
    reward : ndarray, shape (n,)
    terminated, truncated : ndarray of bool, shape (n,)
    values : dict
        The ``info`` entries of ``ExoFault-v0`` batched over copies (``time``, ``phase``,
        ``q_true`` ... ``grf_z_n``, ``reward_<term>``); ``fault`` is the fault bank's
        batched ground truth; ``stance`` holds 0 (right) or 1 (left).
    """

    __slots__ = ("obs", "reward", "terminated", "truncated", "values")

    def __init__(self, obs: np.ndarray, reward: np.ndarray, terminated: np.ndarray,
                 truncated: np.ndarray, values: dict[str, Any]) -> None:
        self.obs, self.reward = obs, reward
        self.terminated, self.truncated, self.values = terminated, truncated, values


class PinnedCore:
    """``n`` copies of the pinned-ground plant with their faults, stepped together.

    Parameters
    ----------
    config : EnvConfig
        Settings shared by the copies.
    scenarios : sequence of Scenario
        Each copy's card.
    body : BodyModel
        The nominal body.
    joint_params : JointParams
        Joint parameters (torque limits included).
    reference : GaitReference
        The gait reference.
    cuffs : CuffModel
        The cuffs (stiffness, damping, geometry).
    rewards : RewardTerms
        The reward weights.
    batched : bool
        Step the plants with MuJoCo's batch API (:class:`PhysicsBatch`) rather than
        one ``MjData`` (one copy only); both give the same bits.
    faults : FaultBank, optional
        The copies' fault bank (by default one built from their scenarios).
    nominal : SharedSupportDynamics, optional
        With ``heel_strike="event"``: the controllers' nominal model, whose double-support
        loads (``support`` of the first copy, ``supports`` of each) the core sets every
        step.
    """

    def __init__(self, config: EnvConfig, scenarios: Sequence[Scenario], body: BodyModel,
                 joint_params: JointParams, reference: GaitReference, cuffs: CuffModel,
                 rewards: RewardTerms, batched: bool, faults: FaultBank | None = None,
                 nominal: Any = None) -> None:
        n = self.n = len(scenarios)
        if not batched and n != 1:
            raise ValueError(f"an unbatched core has one copy, got {n}")
        self.config, self.dt, self.reference = config, config.dt, reference
        self.torque_limits = joint_params.torque_limits()
        self.copies = [EnvCopy(config, sc, body, joint_params, reference) for sc in scenarios]
        self.faults = faults if faults is not None else FaultBank(
            [c.scenario for c in self.copies], config.dt, self.torque_limits)
        self.plants: _DataPlants | _BatchPlants = (
            _BatchPlants(self.copies) if batched else _DataPlants(self.copies[0]))
        self.cuffs, self.rewards = cuffs, rewards
        self._legs = np.array(cuffs.legs, dtype=np.int64)
        steps = {c.n_steps for c in self.copies}
        self.n_steps: Any = (self.copies[0].n_steps if len(steps) == 1
                             else np.array([c.n_steps for c in self.copies]))
        nb = self.copies[0].physics.model.nbody - 1
        # Body masses and y inertias per stance model and copy (perturbed plants differ).
        self.mass = np.zeros((2, n, nb))
        self.inertia_y = np.zeros((2, n, nb))
        self.rows = np.arange(n, dtype=np.int64)
        self.k = np.zeros(n, dtype=np.int64)
        self.stance = np.zeros(n, dtype=np.int64)
        event = config.heel_strike == "event"
        self.obs = np.zeros((n, OBS_SIZE + (1 if event else 0)))
        # Per copy: the previous measurement (rad) and the time (s) the ZMP margin has
        # been negative (kernels.finish's layout).
        self.state = np.zeros((n, N_JOINTS + 1))
        self.q_prev, self.neg_margin = self.state[:, :N_JOINTS], self.state[:, N_JOINTS]
        self.fell = np.zeros(n, dtype=bool)
        self.force_n = np.zeros((n, 4))
        self.exact = np.ones(n, dtype=bool)
        self._all_exact = True
        # The last step's ZMP quantities, reported again by a step that diverges.
        self.last = np.full((n, kn.N_READ), np.nan)
        self.last_double = np.ones(n, dtype=bool)
        self._lim_n = np.tile(self.torque_limits, (n, 1))
        # info["fault"]["type"] of a passive bank: the shared, immutable tuple per copy.
        self._no_types = np.fromiter(repeat(NO_FAULT_TYPES, n), dtype=object, count=n)
        self._n_steps_n = np.broadcast_to(np.asarray(self.n_steps, dtype=np.int64), (n,)).copy()
        self._consts = np.concatenate((
            [config.fall_tolerance_s, float(config.terminate_on_fall)], rewards.weights, SCALES,
            rewards.inv_lim))
        self._reward_keys = tuple(f"reward_{k}" for k in rewards.names)
        self._double = {flag: np.full(n, flag) for flag in (False, True)}
        self._sincos = np.zeros((1, 2))  # (sin, cos) of 2 pi phase shared by synced copies
        self._passive = self.faults.is_passive
        self.events: StanceEvents | None = None
        self.nominal = nominal
        if config.heel_strike == "event":
            self.events = StanceEvents(n, reference, share_table(reference), Lengths(
                body.thigh_m, body.shank_m, body.ankle_height_m, body.heel_m, body.toe_m),
                config.dt)
            if nominal is not None:
                nominal.supports = self.events.supports
            self._weight_n = np.array([c.body_weight_n for c in self.copies])

    # ------------------------------------------------------------------ reset
    def reset(self, i: int, seed: int | None) -> None:
        """Start copy ``i``'s episode (``seed`` as in ``gymnasium.Env.reset``)."""
        copy = self.copies[i]
        rng_fault, q0, dq0, _ = copy.reset(seed)
        self.faults.reset(i, rng_fault)
        self.plants.bind(i)
        ph = copy.physics
        for s, side in enumerate(SIDES):
            c = ph.chains[side]
            self.mass[s, i] = c.body_mass
            self.inertia_y[s, i] = c.body_inertia_y
        self.k[i] = 0
        self.stance[i] = SIDES.index(ph.stance)
        self.neg_margin[i] = 0.0
        self.fell[i] = False
        self.force_n[i] = 0.0
        self.exact[i] = copy.intent is None or copy.intent.exact
        self._all_exact = bool(self.exact.all())
        self.last[i] = np.nan
        self.last_double[i] = True
        row = np.array([i], dtype=np.int64)
        t0 = np.zeros(self.n)
        q_all = np.zeros((self.n, N_JOINTS))
        q_all[i] = q0
        q_meas = self.faults.sensor(t0, q_all, row)[i]
        # Seed the encoder difference so the first velocity reading is the true one.
        self.q_prev[i] = q_meas - dq0 * self.dt
        ref = self.reference
        p = ref.phase(0.0)
        sincos = np.array([[math.sin(2 * math.pi * p), math.cos(2 * math.pi * p)]])
        meas = np.zeros((self.n, N_JOINTS))
        meas[i] = q_meas
        ev = self.events
        if ev is None:
            rows0 = ref.evaluate_stacked(0.0)[None]
        else:
            ev.reset(i)
            root = ph.chain.root_x()
            assert ph.closures is not None
            ev.landed(i, 0, float(ph.closures["left"].target(ph.data)[0]) - root, 0.0)
            self._weight_n[i] = copy.body_weight_n
            rows0 = ev.reference(i, 0.0, int(self.stance[i]))[0][None]
            self._publish_supports()
        kn.observe(row, meas, self.q_prev, self.dt, rows0, sincos, self.stance, self.obs)
        if ev is not None:
            self.obs[i, OBS_SIZE] = float(ev.closed[i])
        self.q_prev[i] = q_meas

    def reset_values(self, i: int) -> dict[str, Any]:
        """Copy ``i``'s reset ``info`` entries (``ExoFault-v0``'s, one copy's values)."""
        ph = self.copies[i].physics
        out = np.zeros((1, kn.N_READ))
        healthy = np.zeros(1, dtype=bool)
        s = SIDES.index(ph.stance)
        _Views.of_data(ph.chain, ph.data).read(_ROW0, self.mass[s, i:i + 1],
                                               self.inertia_y[s, i:i + 1], np.ones(1, bool),
                                               out, healthy)
        zero = np.zeros(N_JOINTS)
        ref = self.obs[i, _Q_REF.start:_DQ_REF.stop].copy()
        return {
            "time": 0.0, "phase": self.reference.phase(0.0),
            "q_true": out[0, kn.R_Q].copy(), "dq_true": out[0, kn.R_DQ].copy(),
            "q_ref": ref[:N_JOINTS], "dq_ref": ref[N_JOINTS:],
            "torque_command": zero, "torque_delivered": zero.copy(),
            "saturated": np.zeros(N_JOINTS, dtype=bool),
            "com": out[0, kn.R_COMX:kn.R_COMZ + 1].copy(), "cuff_force_n": np.zeros(4),
            "stance": ph.stance, "stance_switched": False, "landing": np.zeros(4),
            "swing_clearance_m": float(out[0, kn.R_CLEAR]), "fell": False, "diverged": False,
            "fault": self.faults.info_row(i),
            "zmp": np.nan, "zmp_cop": np.nan, "support": (np.nan, np.nan),
            "zmp_margin": np.nan, "double_support": True, "grf_z_n": np.nan,
            **{f"reward_{k}": 0.0 for k in self.rewards.names},
        }

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray, stepping: np.ndarray | None = None,
             single: bool = False) -> StepArrays:
        """Step the copies one control period.

        Parameters
        ----------
        actions : ndarray of float64, shape (n, 7)
            Commanded joint torques (N m); clipped to the limits before any arithmetic.
        stepping : ndarray of bool, shape (n,), optional
            The copies that step (None: all); the others keep their state.
        single : bool
            Word a non-finite action's error as the single env's (no copy index).

        Returns
        -------
        StepArrays

        Raises
        ------
        ValueError
            If a stepping copy's action is NaN or infinite (naming the copy and joints),
            before any state changes.
        """
        n = self.n
        rows = self.rows if stepping is None else np.flatnonzero(stepping)
        tau_cmd, saturated = clip_torques(actions, self.torque_limits, rows, single)
        k = self.k
        S = self.stance
        synced = stepping is None and (n == 1 or bool((k == k[0]).all()))
        tau_del, extra = self._actuate(k * self.dt, tau_cmd, rows, stepping, synced)
        failed = self.plants.step(tau_del, extra, S, stepping)
        k_new = k + 1 if stepping is None else k + stepping
        t_new = k_new * self.dt
        ev = self.events
        if ev is None:
            double, new_stance, phase, ref_rows, sincos = self._reference(k, k_new, synced)
        else:
            double = self._close_loops(stepping, failed)
        read = np.empty((n, kn.N_READ))
        ok = np.empty(n, dtype=bool)
        self.plants.read(S, self.mass, self.inertia_y,
                         self._double[double] if type(double) is bool else double, read, ok)
        if failed is not None:
            ok &= ~failed
        if ev is None:
            switched = (S != new_stance) & ok
            if stepping is not None:
                switched &= stepping
            landing = self._switch(switched, read) if switched.any() else np.zeros((n, 4))
        else:
            switched, landing = self._stance_events(ok if stepping is None else ok & stepping,
                                                    double, read)
            phase, ref_rows, sincos = self._event_reference(t_new)
        q_true = read[:, kn.R_Q]
        q_meas = q_true if self._passive else self.faults.sensor(t_new, q_true, rows)
        good = ok if stepping is None else ok & stepping
        all_good = bool(good.all())
        old_obs = self.obs if all_good else self.obs.copy()
        new_obs = np.empty_like(self.obs)
        if ev is not None:
            new_obs[:, OBS_SIZE] = ev.closed
        terms = np.empty((4, n))
        out = np.empty((3, n))
        kn.finish(ok, good, q_meas, q_true, self.dt, ref_rows, sincos, S, read, tau_cmd,
                  self.force_n, k_new, self._n_steps_n, self._consts, self.state, self.fell,
                  self.obs, new_obs, terms, out)
        if stepping is None:
            self.k = k_new
        else:
            self.k[stepping] = k_new[stepping]
        values = {
            "time": t_new, "phase": phase, "q_true": q_true, "dq_true": read[:, kn.R_DQ],
            "q_ref": new_obs[:, _Q_REF], "dq_ref": new_obs[:, _DQ_REF],
            "torque_command": tau_cmd, "torque_delivered": tau_del, "saturated": saturated,
            "com": read[:, kn.R_COMX:kn.R_COMZ + 1], "cuff_force_n": self.force_n.copy(),
            "stance": S.copy(), "stance_switched": switched, "landing": landing,
            "swing_clearance_m": read[:, kn.R_CLEAR], "fell": self.fell.copy(),
            "diverged": ~ok,
            "fault": self._fault_values(tau_cmd, tau_del, q_meas, q_true, single),
            "zmp": read[:, kn.R_ZMP], "zmp_cop": read[:, kn.R_COP],
            "support_lo": read[:, kn.R_LO], "support_hi": read[:, kn.R_HI],
            "zmp_margin": read[:, kn.R_MARGIN], "double_support": double,
            "grf_z_n": read[:, kn.R_GRF],
            **{key: terms[j] for j, key in enumerate(self._reward_keys)},
        }
        if all_good:
            self.last[:] = read
            self.last_double[:] = double
        else:
            self._diverged(~ok if stepping is None else ~ok & stepping, good, values, t_new,
                           old_obs)
        return StepArrays(self.obs.copy(), out[0], out[1] != 0.0, out[2] != 0.0, values)

    def _actuate(self, t: np.ndarray, tau_cmd: np.ndarray, rows: np.ndarray,
                 stepping: np.ndarray | None, synced: bool) -> tuple[np.ndarray, np.ndarray]:
        """Delivered torques and the further joint torques (disturbance, cuffs), (n, 7)."""
        interaction = self.config.interaction
        if interaction or not self._passive:
            q, dq = self.plants.joint_state(self.stance)
        if self._passive:
            # The passive engine clips to the same limits again: the same values.
            tau_del = tau_cmd.copy()
            extra = np.zeros((self.n, N_JOINTS))
        else:
            tau_del = self.faults.actuator(t, tau_cmd, q, dq, rows)
            extra = self.faults.disturbance(t, rows)
        if not interaction:
            return tau_del, extra
        obs = self.obs
        if synced and self._all_exact and self.events is None:
            # Every copy's wearer intends the reference at the same time: one row.
            q_h, dq_h = obs[:1, _Q_REF], obs[:1, _DQ_REF]
        else:
            q_h, dq_h = obs[:, _Q_REF], obs[:, _DQ_REF]
            if not self._all_exact:
                q_h, dq_h = q_h.copy(), dq_h.copy()
                for i in rows.tolist():
                    intent = self.copies[i].intent
                    if intent is not None and not intent.exact:
                        q_h[i], dq_h[i], _ = intent.evaluate(float(t[i]))
        kn.cuff_torques(q, dq, q_h, dq_h, self.cuffs.params, self._legs, rows, extra,
                        self.force_n)
        return tau_del, extra

    def _reference(self, k: np.ndarray, k_new: np.ndarray, synced: bool) -> tuple[Any, ...]:
        """Double support at the step's start, and stance, phase, reference rows (one or
        per copy) and (sin, cos) of 2 pi phase at its end, once per distinct time."""
        ref, dt, n = self.reference, self.dt, self.n
        if synced:
            k0 = int(k[0])
            tn = (k0 + 1) * dt
            p = ref.phase(tn)
            sincos = self._sincos
            sincos[0, 0], sincos[0, 1] = math.sin(2 * math.pi * p), math.cos(2 * math.pi * p)
            return (ref.double_support(k0 * dt), 0 if p < 0.5 else 1, p,
                    ref.evaluate_stacked(tn)[None], sincos)
        double: Any = np.zeros(n, dtype=bool)
        for kk, m in _groups(k):
            double[m] = ref.double_support(kk * dt)
        new_stance = np.zeros(n, dtype=np.int64)
        phase = np.zeros(n)
        ref_rows = np.empty((n, 3 * N_JOINTS))
        sincos = np.zeros((n, 2))
        for kk, m in _groups(k_new):
            tk = kk * dt
            new_stance[m] = SIDES.index(ref.stance(tk))
            p = ref.phase(tk)
            phase[m] = p
            ref_rows[m] = ref.evaluate_stacked(tk)
            sincos[m] = (math.sin(2 * math.pi * p), math.cos(2 * math.pi * p))
        return double, new_stance, phase, ref_rows, sincos

    def _switch(self, switched: np.ndarray, read: np.ndarray) -> np.ndarray:
        """Pass stance where ``switched``; the landing reports (n, 4), and the switched
        copies' joint state, CoM and clearance re-read from their new stance model."""
        landing = np.zeros((self.n, 4))
        if not switched.any():
            return landing
        for i in np.flatnonzero(switched).tolist():
            landing[i] = self.plants.switch(i)
            self._reread(i, read)
        return landing

    def _reread(self, i: int, read: np.ndarray) -> None:
        """Copy ``i``'s joint state, CoM and clearance re-read from its own ``MjData``
        (after a stance change or an impact), and its stance index updated."""
        ph = self.copies[i].physics
        s = SIDES.index(ph.stance)
        self.stance[i] = s
        row = np.empty((1, kn.N_READ))
        _Views.of_data(ph.chain, ph.data).read(
            _ROW0, self.mass[s, i:i + 1], self.inertia_y[s, i:i + 1], np.zeros(1, bool),
            row, np.empty(1, dtype=bool))
        for part in (kn.R_Q, kn.R_DQ, slice(kn.R_COMX, kn.R_CLEAR + 1)):
            read[i, part] = row[0, part]

    # ------------------------------------------------------------ heel_strike="event"
    def _close_loops(self, stepping: np.ndarray | None, failed: np.ndarray | None
                     ) -> np.ndarray:
        """Project the closed chains that stepped onto their loops; the double support of
        the step (the chains closed when it started), (n,)."""
        assert self.events is not None
        closed = self.events.closed.copy()
        todo = closed if stepping is None else closed & stepping
        if failed is not None:
            todo &= ~failed
        for i in np.flatnonzero(todo).tolist():
            self.plants.enforce(i)
        return closed

    def _stance_events(self, good: np.ndarray, closed: np.ndarray, read: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Both feet's readings of the closed chains, then this step's touchdowns and
        toe-offs; (lifted, landing reports (n, 4))."""
        ev = self.events
        assert ev is not None
        trail = read[:, kn.R_GRF].copy()
        views = self.plants.views
        one = len(self.copies) == 1
        for i in np.flatnonzero(closed).tolist():
            trail[i] = views[self.stance[i]].close_readings(
                0 if one else i, LIFT_LOAD_FRACTION * self._weight_n[i], read[i])
        touch, lift = ev.detect(good, read[:, kn.R_CLEAR], trail, self._weight_n)
        landing = np.zeros((self.n, 4))
        for i in np.flatnonzero(touch).tolist():
            landing[i] = self.plants.touch(i)
            self._reread(i, read)
            ph = self.copies[i].physics
            assert ph.closures is not None
            cl = ph.closures[ph.stance]
            ev.landed(i, 1 - int(self.stance[i]),
                      float(cl.target(ph.data)[0]) - ph.chain.root_x(), float(ph.data.time))
        for i in np.flatnonzero(lift).tolist():
            foot = int(self.stance[i])
            self.plants.lift(i)
            self._reread(i, read)
            ev.lifted(i, foot, self.copies[i].physics.chain.root_pitch())
        ev.clear_prev[good] = read[good, kn.R_CLEAR]
        return lift, landing

    def _event_reference(self, t_new: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each copy's accommodated reference at the end of the step: phase (n,), rows
        (n, 21), (sin, cos) of 2 pi phase (n, 2); the nominal model's supports set."""
        ev = self.events
        assert ev is not None
        rows, phase = ev.references(t_new, self.stance)
        sincos = np.column_stack((np.sin(2 * np.pi * phase), np.cos(2 * np.pi * phase)))
        self._publish_supports()
        return phase, rows, sincos

    def _publish_supports(self) -> None:
        """Hand the copies' double-support loads to the controllers' nominal model."""
        nominal = self.nominal
        if nominal is not None and self.events is not None:
            nominal.support = self.events.supports[0] if self.n == 1 else None

    def _diverged(self, bad: np.ndarray, good: np.ndarray, values: dict[str, Any],
                  t_new: np.ndarray, old_obs: np.ndarray) -> None:
        """A diverged copy reports its last step's ZMP quantities and reference, and zero
        reward terms; the copies that stepped well update the last ZMP quantities."""
        n = self.n
        for key in ("phase", "double_support"):
            if np.ndim(values[key]) == 0:
                values[key] = np.full(n, values[key])
        double = values["double_support"]
        for name, col in _LAST:
            values[name] = arr = values[name].copy()
            arr[bad] = self.last[bad, col]
            self.last[good, col] = arr[good]
        double[bad] = self.last_double[bad]
        self.last_double[good] = double[good]
        for i in np.flatnonzero(bad).tolist():
            values["phase"][i] = self.reference.phase(float(t_new[i]))
        for name, part in (("q_ref", _Q_REF), ("dq_ref", _DQ_REF)):
            values[name] = values[name].copy()
            values[name][bad] = old_obs[bad][:, part]

    def _fault_values(self, tau_cmd: np.ndarray, tau_del: np.ndarray, q_meas: np.ndarray,
                      q_true: np.ndarray, single: bool) -> dict[str, Any]:
        """The ``fault`` entry: batched, or one copy's as the single env reports it
        (``single``); for a passive bank what it would report, without asking it."""
        if not self._passive:
            return self.faults.info_row(0) if single else self.faults.info()
        if single:
            tau_cmd, tau_del, q_meas, q_true = tau_cmd[0], tau_del[0], q_meas[0], q_true[0]
        shape = tau_cmd.shape
        return {
            "active": np.zeros(shape, dtype=bool),
            "type": NO_FAULT_TYPES if single else self._no_types.copy(),
            "torque_added": tau_del - tau_cmd, "sensor_error": q_meas - q_true,
            "torque_noise": np.zeros(shape),
            "torque_limit": self.torque_limits.copy() if single else self._lim_n.copy(),
            "disturbance": np.zeros(shape),
            "active_actuator": np.zeros(shape, dtype=bool),
            "active_sensor": np.zeros(shape, dtype=bool),
        }

    def close(self) -> None:
        """Free the plants."""
        self.plants.close()


def body_weight(model: mujoco.MjModel) -> float:
    """Weight (N) of a plant's simulated body (wearer and exoskeleton): its total mass
    times gravity; ``info["grf_z_n"]`` is in its units."""
    # fsum: the same bits whichever foot the model is rooted at (its body order).
    return math.fsum(model.body_mass.tolist()) * -float(model.opt.gravity[2])


def clip_torques(actions: np.ndarray, lim: np.ndarray, rows: np.ndarray,
                 single: bool) -> tuple[np.ndarray, np.ndarray]:
    """Commanded torques clipped to ``[-lim, lim]`` and where they saturated, (n, 7) each.

    Parameters
    ----------
    actions : ndarray of float64, shape (n, 7)
        Commanded torques (N m).
    lim : ndarray, shape (7,)
        Torque limits (N m).
    rows : ndarray of int64
        The copies that step: a NaN or infinite command there raises.
    single : bool
        Word the error as the single env's (no copy index).

    Raises
    ------
    ValueError
        Naming the copy (unless ``single``) and the joints whose command is not finite.
    """
    tau = np.empty_like(actions)
    saturated = np.empty(actions.shape, dtype=bool)
    bad = kn.clip_torques(actions, lim, rows, tau, saturated)
    if bad >= 0:
        a = actions[bad]
        joints = [JOINT_NAMES[j] for j in np.flatnonzero(~np.isfinite(a))]
        if single:
            raise ValueError(f"action is not finite for joint(s) {joints}: {a}")
        raise ValueError(f"action of env {bad} is not finite for joint(s) {joints}: {a}")
    return tau, saturated


def _groups(k: np.ndarray) -> list[tuple[int, Any]]:
    """``(value, rows)`` for each distinct step count in ``k`` (rows a mask or a slice)."""
    k0 = int(k[0])
    if (k == k0).all():
        return [(k0, slice(None))]
    return [(int(v), k == v) for v in np.unique(k).tolist()]
