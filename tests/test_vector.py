"""ExoFaultVectorEnv: bit for bit n copies of ExoFault-v0 in a SyncVectorEnv, and its parts."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv
from gymnasium.vector.utils import batch_space

import exo_gym  # noqa: F401
from exo_gym import controllers
from exo_gym.env import kernels
from exo_gym.env.batch import OUTPUTS, PhysicsBatch
from exo_gym.env.core import model_index
from exo_gym.env.exo_env import OBSERVATION_STRUCTURE as S
from exo_gym.env.exo_env import ExoFaultEnv
from exo_gym.env.interaction import CuffModel
from exo_gym.env.rewards import SCALES, RewardTerms
from exo_gym.env.vector import ExoFaultVectorEnv, make_exo_vector_env
from exo_gym.env.zmp import zmp_cop, zmp_multibody
from exo_gym.faults import Scenario, list_scenarios, load_scenario
from exo_gym.joints import SIDES

KP = np.array([300.0, 400.0, 300.0, 150.0, 300.0, 150.0, 300.0])
KD = KP / 20


# ---------------------------------------------------------------------- equality
def _same_float(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Element-wise: the same bits (sign of zero included), any NaN equal to any NaN."""
    return ((a == b) & (np.signbit(a) == np.signbit(b))) | (np.isnan(a) & np.isnan(b))


def _same_object(x: Any, y: Any) -> bool:
    """One element of an object array: same type, same value (tuples, lists recursively)."""
    if type(x) is not type(y):
        return False
    if isinstance(x, tuple | list):
        return len(x) == len(y) and all(_same_object(u, v) for u, v in zip(x, y, strict=True))
    if isinstance(x, float | np.floating):
        return bool(_same_float(np.float64(x), np.float64(y)))
    if isinstance(x, np.ndarray):
        try:
            assert_same(x, y)
        except AssertionError:
            return False
        return True
    return bool(x == y)


def assert_same(a: Any, b: Any, path: str = "") -> None:
    """``a`` equals ``b`` bit for bit: same keys, dtypes, shapes; object arrays by element."""
    if isinstance(a, dict):
        assert isinstance(b, dict), (path, type(b))
        assert set(a) == set(b), (path, sorted(set(a) ^ set(b)))
        for k in a:
            assert_same(a[k], b[k], f"{path}/{k}")
        return
    if isinstance(a, tuple | list) and not isinstance(b, np.ndarray):
        assert _same_object(a, b), (path, a, b)
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype, (path, a.dtype, b.dtype)
    assert a.shape == b.shape, (path, a.shape, b.shape)
    if a.dtype == object:
        bad = [i for i, (x, y) in enumerate(zip(a.ravel(), b.ravel(), strict=True))
               if not _same_object(x, y)]
        assert not bad, (path, bad[:3], [(a.ravel()[i], b.ravel()[i]) for i in bad[:3]])
        return
    ok = _same_float(a, b) if a.dtype.kind in "fc" else a == b
    assert np.all(ok), (path, np.argwhere(~ok)[:3].tolist(), a[~ok][:3].tolist(),
                        b[~ok][:3].tolist())


def _row(x: Any, i: int) -> Any:
    """Row ``i`` of a batched ``info`` (``_key`` masks dropped)."""
    if isinstance(x, dict):
        return {k: _row(v, i) for k, v in x.items() if not k.startswith("_")}
    return x[i]


def assert_row_is_single(batched: dict[str, Any], i: int, single: dict[str, Any]) -> None:
    """Row ``i`` of a batched ``info`` is the single env's ``info``, value for value."""
    row = _row(batched, i)
    assert set(row) == set(single), sorted(set(row) ^ set(single))
    for k, v in single.items():
        if isinstance(v, dict):
            assert_row_is_single(batched[k], i, v)
        elif isinstance(v, tuple | list | str):
            assert _same_object(row[k], v), (k, row[k], v)
        else:
            v = np.asarray(v)
            assert_same(np.asarray(row[k]), v, k)
        assert batched[f"_{k}"][i], k


# ---------------------------------------------------------------------- runs
def pd_action(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """PD on the observed tracking error plus Gaussian torque noise (N m), one row per copy."""
    e = obs[:, S["q_ref"]] - obs[:, S["q"]]
    de = obs[:, S["dq_ref"]] - obs[:, S["dq"]]
    return KP * e + KD * de + rng.normal(0.0, 2.0, (obs.shape[0], 7))


_NOMINAL: list[Any] = []


def ctc_action(obs: np.ndarray, rng: np.random.Generator, wn: float = 30.0) -> np.ndarray:
    """Computed-torque PD (nominal model) plus torque noise: walks on past 2 s, where the
    plain PD falls."""
    if not _NOMINAL:
        _NOMINAL.append(ExoFaultEnv().nominal)
    out = np.empty((obs.shape[0], 7))
    for i, o in enumerate(obs):
        q, dq = o[S["q"]], o[S["dq"]]
        e, de = q - o[S["q_ref"]], dq - o[S["dq_ref"]]
        M, h = _NOMINAL[0].dynamics(q, dq, "right" if o[S["stance"]][0] > 0.5 else "left")
        out[i] = M @ (o[S["ddq_ref"]] - 2 * wn * de - wn**2 * e) + h
    return out + rng.normal(0.0, 2.0, out.shape)


Shaper = Callable[[int, np.ndarray, np.ndarray], np.ndarray]


def compare_with_sync(n: int, steps: int, seed: int = 5, shape: Shaper | None = None,
                      policy: Callable[..., np.ndarray] | str = pd_action,
                      **kwargs: Any) -> dict[str, Any]:
    """Step ExoFaultVectorEnv and SyncVectorEnv of ExoFaultEnv side by side, all equal.

    ``shape(step, actions, resetting)`` may rewrite the policy's actions. Returns what the
    run covered: per step the resetting mask, stances, flags, fault activity.
    """
    vec = ExoFaultVectorEnv(n, **kwargs)
    if isinstance(policy, str):  # a controller over the copies, reset with each copy
        ctl = controllers.make_vector(policy, vec)

        def policy(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
            action, _ = ctl.predict(obs, episode_start=resetting)
            return action + rng.normal(0.0, 2.0, action.shape)
    scenarios = kwargs.get("scenario", "nominal")
    per_copy = scenarios if isinstance(scenarios, list) else [scenarios] * n
    ref = SyncVectorEnv([lambda sc=sc: ExoFaultEnv(**{**kwargs, "scenario": sc})
                         for sc in per_copy])
    obs, info = vec.reset(seed=seed)
    obs_r, info_r = ref.reset(seed=seed)
    assert_same(obs, obs_r, "reset/obs")
    assert_same(info, info_r, "reset/info")
    rng = np.random.default_rng(0)
    resetting = np.zeros(n, dtype=bool)
    log: dict[str, list] = {"resetting": [], "stance": [], "term": [], "trunc": [],
                            "fault": [], "switched": []}
    for step in range(steps):
        a = policy(obs, rng)
        if shape is not None:
            a = shape(step, a, resetting)
        out, out_r = vec.step(a), ref.step(a.copy())
        for x, y, name in zip(out, out_r, ("obs", "reward", "term", "trunc", "info"),
                              strict=True):
            assert_same(x, y, f"step {step}/{name}")
        obs, _, term, trunc, info = out
        log["resetting"].append(resetting.copy())
        log["stance"].append(info["stance"].copy())
        log["term"].append(term.copy())
        log["trunc"].append(trunc.copy())
        log["fault"].append(info["fault"]["active"].any(axis=1))
        log["switched"].append(info["stance_switched"].copy())
        resetting = term | trunc
    vec.close()
    return {k: np.array(v) for k, v in log.items()}


# ---------------------------------------------------------------------- 1. equality
def _wearer_variability() -> Scenario:
    """A wearer whose intent is not the reference (stride and amplitude vary), with
    encoder and torque noise: the per-copy intent path of the cuff forces."""
    return Scenario.from_dict({
        "name": "wearer_variability", "duration": 10.0, "faults": [],
        "noise": {"torque": 0.1, "encoder_std": 0.001},
        "uncertainty": {"mass": 0.0, "inertia": 0.0, "com": 0.0, "friction": 0.0},
        "human": {"stride_time_cv": 0.05, "amplitude_cv": 0.05}})


@pytest.mark.parametrize(("kwargs", "steps"), [
    ({"scenario": "nominal", "duration": 0.35}, 800),
    ({"scenario": "tune_uncertainty", "duration": 0.3}, 700),
    ({"scenario": "disturbance_band", "duration": 0.3}, 700),
    ({"scenario": "wearer_variability", "duration": 0.3}, 700),
    ({"scenario": "nominal", "duration": 0.3, "control_hz": 500.0, "interaction": False,
      "friction": False, "reset_noise_scale": 0.02, "torque_limits": (60.0,) * 7}, 400),
], ids=["nominal", "tune_uncertainty", "disturbance_band", "wearer_variability", "options"])
def test_vector_equals_sync_vector_env_with_autoreset(kwargs: dict, steps: int) -> None:
    """Three copies give SyncVectorEnv's obs, rewards, flags and info bit for bit across
    several next-step autoresets (per-reset plants, disturbance torques, the wearer's own
    intent, other rates and options included)."""
    if kwargs["scenario"] == "wearer_variability":
        kwargs = {**kwargs, "scenario": _wearer_variability()}
    log = compare_with_sync(3, steps, **kwargs)
    # Every copy's episode ended at least twice, each followed by a reset step.
    assert ((log["term"] | log["trunc"]).sum(axis=0) >= 2).all()
    assert log["resetting"].any(axis=1).sum() >= 2


def test_vector_equals_sync_vector_env_past_fault_onset() -> None:
    """tune_paper (state-dependent actuator faults at 2.5 s, torque noise, perturbed
    plants): equal bit for bit through stance switches, 100 steps of active faults, the
    autoreset that clears them and 100 steps of the next episode."""
    log = compare_with_sync(3, 2700, policy="ctc", scenario="tune_paper", duration=2.6,
                            terminate_on_fall=False)
    assert not log["term"].any() and log["trunc"][2599].all()
    assert not log["fault"][:2500].any()
    assert log["fault"][2500:2600].all() and not log["fault"][2600:].any()
    assert log["switched"].sum() >= 3 * 4
    assert {"left", "right"} <= set(np.concatenate(log["stance"]).tolist())


_SLOW_OPTIONS = [{"interaction": False}, {"friction": False}, {"terminate_on_fall": False},
                 {"reset_noise_scale": 0.02}, {"physics_hz": 5000.0}, {"stride_time": 1.4},
                 {"fall_tolerance_s": 0.0}, {"cuff_stiffness_n_m": 9000.0}]


@pytest.mark.slow
@pytest.mark.parametrize("name", list_scenarios())
def test_every_scenario_equals_sync_past_its_faults(name: str) -> None:
    """Every shipped scenario: bit equal to SyncVectorEnv 200 steps past its last fault
    onset and 100 steps into the next episode."""
    onset = max([f.schedule.onset for f in load_scenario(name).faults], default=0.0)
    duration = onset + 0.2 if onset > 0 else 0.7
    log = compare_with_sync(3, round(duration * 1000) + 100, policy=ctc_action,
                            scenario=name, duration=duration)
    assert (log["term"] | log["trunc"]).any(axis=0).all()
    if onset > 0:
        assert log["fault"].any()


@pytest.mark.slow
@pytest.mark.parametrize("options", _SLOW_OPTIONS, ids=lambda o: next(iter(o)))
def test_options_equal_sync(options: dict) -> None:
    """Environment options one at a time: bit equal to SyncVectorEnv over a stance switch
    and an autoreset."""
    log = compare_with_sync(3, 800, scenario="nominal", duration=0.7, **options)
    assert log["switched"].any() and log["resetting"].any()


# ---------------------------------------------------------------------- 2. desync
def test_desynchronised_autoreset_and_mixed_stances_equal_sync() -> None:
    """Copy 1 unpowered falls and restarts early: copies reset at different steps (NaN
    actions of resetting copies ignored) and stand on different feet, still bit equal."""
    fell = [False]

    def shape(step: int, a: np.ndarray, resetting: np.ndarray) -> np.ndarray:
        if resetting[1]:
            fell[0] = True
        if not fell[0]:
            a[1] = 0.0
        a[resetting] = np.nan  # the action of a copy being reset is ignored
        return a

    log = compare_with_sync(3, 700, shape=shape, scenario="nominal", duration=0.6)
    term, trunc, res = log["term"], log["trunc"], log["resetting"]
    assert fell[0] and term[:, 1].any() and not term[:, [0, 2]].any()
    first_end = int(np.flatnonzero(term[:, 1])[0])
    assert first_end < 590 and not trunc[first_end].any()
    # Some copies reset while the others step, both ways round.
    mixed = res.any(axis=1) & ~res.all(axis=1)
    assert res[mixed][:, 1].any() and res[mixed][:, 0].any()
    # Both stance banks in use at the same step.
    both = [{"left", "right"} <= set(s.tolist()) for s in log["stance"]]
    assert sum(both) > 10


# ---------------------------------------------------------------------- 3. seeds
def _short(name: str, duration: float, **extra: Any) -> Scenario:
    """A card of ``name`` cut to ``duration`` s (faults moved into it)."""
    d = load_scenario(name).to_dict()
    for f in d.get("faults", []):
        f["onset"] = min(float(f["onset"]), duration / 2)
    return Scenario.from_dict({**d, "name": f"{name}_short", "duration": duration, **extra})


def test_copies_with_their_own_scenarios_equal_sync() -> None:
    """One scenario per copy (faults, noise, uncertainty, a wearer's own intent, two
    durations): the same bits as single envs of those scenarios, past each copy's own
    end and autoreset."""
    scenarios = [_short("nominal", 0.3), _short("paper", 0.4), _short("knee_loe50", 0.3),
                 _short("tune_uncertainty", 0.4), _wearer_variability(), "nominal"]
    scenarios[4] = Scenario.from_dict({**scenarios[4].to_dict(), "duration": 0.35})
    scenarios[5] = _short("nominal", 0.4)
    log = compare_with_sync(6, 900, seed=2, scenario=scenarios)
    ends = np.argmax(log["trunc"], axis=0)
    assert len(set(ends.tolist())) > 1  # the copies end at different steps
    assert log["fault"].any()


def test_per_copy_scenarios_are_exposed_and_checked() -> None:
    vec = ExoFaultVectorEnv(2, scenario=["nominal", "paper"], duration=0.1)
    assert [s.name for s in vec.scenarios] == ["nominal", "paper"]
    assert vec.scenario is None
    vec.close()
    same = ExoFaultVectorEnv(2, scenario=["paper", "paper"], duration=0.1)
    assert same.scenario is not None and same.scenario.name == "paper"
    same.close()
    with pytest.raises(ValueError, match="scenario must be one scenario or a list of num_envs=3"):
        ExoFaultVectorEnv(3, scenario=["nominal", "paper"])
    stiff = Scenario.from_dict({**load_scenario("nominal").to_dict(), "name": "stiff",
                                "human": {"cuff_stiffness": 9000.0}})
    with pytest.raises(ValueError, match="cuff stiffness and damping"):
        ExoFaultVectorEnv(2, scenario=["nominal", stiff])


def test_reset_seed_s_seeds_copy_i_with_s_plus_i_and_lists_of_seeds() -> None:
    """reset(seed=s) makes copy i the single env reset with seed s + i; a list of seeds
    gives each copy its own (the plants of tune_uncertainty differ per seed)."""
    kw = {"scenario": "tune_uncertainty", "duration": 1.0}
    vec = ExoFaultVectorEnv(3, **kw)
    singles = [ExoFaultEnv(**kw) for _ in range(3)]
    rng = np.random.default_rng(1)
    for seed, per_copy in ((10, [10, 11, 12]), ([7, 3, 11], [7, 3, 11])):
        obs, info = vec.reset(seed=seed)
        for i, env in enumerate(singles):
            obs_i, info_i = env.reset(seed=per_copy[i])
            assert_same(obs[i], obs_i)
            assert_row_is_single(info, i, info_i)
        for _ in range(40):
            a = pd_action(obs, rng)
            obs, rew, term, trunc, info = vec.step(a)
            for i, env in enumerate(singles):
                o, r, te, tr, inf = env.step(a[i])
                assert_same(obs[i], o)
                assert_same(rew[i], np.float64(r))
                assert term[i] == te and trunc[i] == tr
                assert_row_is_single(info, i, inf)
    # Different seeds, different plants: the copies are not all the same.
    assert not np.array_equal(obs[0], obs[1])


def test_reset_mask_resets_only_the_masked_copies() -> None:
    """options={"reset_mask": m} resets the masked copies alone, as SyncVectorEnv does: the
    others keep their state, and a masked copy due for autoreset is not reset again."""
    kw = {"scenario": "disturbance_band", "duration": 0.06}
    vec = ExoFaultVectorEnv(3, **kw)
    ref = SyncVectorEnv([lambda: ExoFaultEnv(**kw) for _ in range(3)])
    obs, _ = vec.reset(seed=2)
    ref.reset(seed=2)
    rng = np.random.default_rng(2)
    mask = np.array([False, True, False])
    for phase in range(2):
        for k in range(60):
            a = pd_action(obs, rng)
            out, out_r = vec.step(a), ref.step(a)
            for x, y in zip(out, out_r, strict=True):
                assert_same(x, y)
            obs, info = out[0], out[4]
            if phase == 1 and k == 0:
                # Copies 0 and 2 autoreset; copy 1, reset by the mask, stepped.
                assert info["time"].tolist() == [0.0, vec.dt, 0.0]
        if phase == 0:
            assert out[3].all()  # every episode just ended: autoreset due next step
            before = obs.copy()
            obs, info = vec.reset(seed=40, options={"reset_mask": mask.copy()})
            obs_r, info_r = ref.reset(seed=40, options={"reset_mask": mask.copy()})
            assert_same(obs, obs_r)
            assert_same(info, info_r)
            assert np.array_equal(info["_time"], mask) and info["time"][1] == 0.0
            assert_same(obs[~mask], before[~mask])
            assert_same(obs[1], ExoFaultEnv(**kw).reset(seed=41)[0])
    assert out[3].tolist() == [False, True, False]
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.zeros(3, dtype=bool)})
    with pytest.raises(TypeError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.ones(3, dtype=int)})


# ---------------------------------------------------------------------- 4. num_envs
@pytest.mark.parametrize("small", [1, 2])
def test_copies_are_independent_of_num_envs(small: int) -> None:
    """The first copies run the same bits in a vector env of ``small`` copies and beside
    further copies that fall, reset and switch stance at other times (of 4)."""
    kw = {"scenario": "tune_loe", "duration": 0.7}
    few, four = ExoFaultVectorEnv(small, **kw), ExoFaultVectorEnv(4, **kw)
    obs1, info1 = few.reset(seed=9)
    obs4, info4 = four.reset(seed=9)
    rows = slice(0, small)
    assert_same(obs1, obs4[rows])
    for i in range(small):
        assert_same(_row(info1, i), _row(info4, i))
    rng = np.random.default_rng(3)
    others_reset = False
    for _ in range(800):
        a = pd_action(obs4, rng)
        a[2] = 0.0  # copy 2, unpowered, falls and restarts
        out1, out4 = few.step(a[rows]), four.step(a)
        for x, y in zip(out1[:4], out4[:4], strict=True):
            assert_same(x, y[rows])
        for i in range(small):
            assert_same(_row(out1[4], i), _row(out4[4], i))
        obs4 = out4[0]
        others_reset |= bool(out4[2][2])
    assert others_reset


def test_one_copy_equals_sync_vector_env_of_one() -> None:
    """num_envs=1 is SyncVectorEnv of one ExoFaultEnv bit for bit (autoreset included)."""
    log = compare_with_sync(1, 120, scenario="nominal", duration=0.05)
    assert log["trunc"].sum() == 2


# ---------------------------------------------------------------------- 5. errors
@pytest.mark.parametrize("num_envs", [0, -1, 2.5, True, 65537])
def test_bad_num_envs_is_named(num_envs: Any) -> None:
    """num_envs that is not an integer in [1, 65536] raises ValueError naming it."""
    with pytest.raises(ValueError, match="num_envs"):
        ExoFaultVectorEnv(num_envs)
    with pytest.raises(ValueError, match="num_envs"):
        make_exo_vector_env(num_envs)


def test_bad_actions_raise_and_leave_no_trace() -> None:
    """A wrong shape raises; a NaN names the env and the joint; neither moves the state."""
    vec, twin = ExoFaultVectorEnv(3), ExoFaultVectorEnv(3)
    vec.reset(seed=0)
    twin.reset(seed=0)
    for shape in [(3, 6), (2, 7), (7,), (21,)]:
        with pytest.raises(ValueError, match="shape"):
            vec.step(np.zeros(shape))
    a = np.zeros((3, 7))
    a[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"env 1.*knee_r"):
        vec.step(a)
    a[1, 2] = np.inf
    a[2, 5] = -np.inf
    with pytest.raises(ValueError, match=r"env 1.*knee_r"):
        vec.step(a)
    good = np.full((3, 7), 5.0)
    for x, y in zip(vec.step(good), twin.step(good), strict=True):
        assert_same(x, y)


def test_contact_ground_and_rendering_are_not_batched() -> None:
    """ExoFaultVectorEnv refuses ground='contact' and render modes; the entry point gives
    a SyncVectorEnv of single envs for them."""
    with pytest.raises(ValueError, match="ground"):
        ExoFaultVectorEnv(2, ground="contact")
    with pytest.raises(ValueError, match="render_mode"):
        ExoFaultVectorEnv(2, render_mode="rgb_array")
    env = make_exo_vector_env(2, ground="contact", duration=0.01)
    assert isinstance(env, SyncVectorEnv) and env.num_envs == 2
    assert all(e.unwrapped.config.ground == "contact" for e in env.envs)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2, 38) and np.isfinite(obs).all()
    env.close()
    pinned = make_exo_vector_env(2, render_mode="rgb_array", duration=0.01)
    assert isinstance(pinned, SyncVectorEnv)
    pinned.close()


# ---------------------------------------------------------------------- 6. registry
def test_make_vec_gives_the_batched_env_with_batched_spaces() -> None:
    """gym.make_vec('ExoFault-v0') is an ExoFaultVectorEnv whose spaces are the batched
    spaces of gym.make('ExoFault-v0'); keyword arguments reach every copy."""
    vec = gym.make_vec("ExoFault-v0", num_envs=2, scenario="tune_loe", duration=0.5)
    assert isinstance(vec, ExoFaultVectorEnv) and vec.num_envs == 2
    single = gym.make("ExoFault-v0")
    assert vec.single_observation_space == single.observation_space
    assert vec.single_action_space == single.action_space
    assert vec.observation_space == batch_space(single.observation_space, 2)
    assert vec.action_space == batch_space(single.action_space, 2)
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert all(e.scenario.name == "tune_loe" and e.n_steps == 500 for e in vec.envs)
    obs, _ = vec.reset(seed=0)
    assert obs in vec.observation_space
    obs, rew, *_ = vec.step(vec.action_space.sample())
    assert obs in vec.observation_space and rew.shape == (2,) and rew.dtype == np.float64
    vec.close()


# ---------------------------------------------------------------------- 7. units
def _bits(x: Any) -> bytes:
    return np.asarray(x, dtype=np.float64).tobytes()


def _zmp_states() -> dict[str, list]:
    """(chain, MjData) pairs of a walking env in each stance, and a right-stance state
    the ground would have to pull (gravity and the reaction turned round), last."""
    env = ExoFaultEnv(scenario="nominal", duration=2.0)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(4)
    rows: dict[str, list] = {"right": [], "left": []}
    for k in range(1300):
        obs, *_ = env.step(pd_action(obs[None], rng)[0])
        if k % 37 == 0:
            ph = env.physics
            d = mujoco.MjData(ph.model)
            for f in ("qpos", "qvel", "xipos", "cvel", "cacc", "subtree_com", "site_xpos",
                      "cfrc_int"):
                getattr(d, f)[:] = getattr(ph.data, f)
            rows[ph.stance].append((ph.chain, d))
    chain, d0 = rows["right"][0]
    d = mujoco.MjData(chain.model)
    for f in ("qpos", "qvel", "xipos", "cvel", "subtree_com", "site_xpos"):
        getattr(d, f)[:] = getattr(d0, f)
    d.cacc[:] = -d0.cacc
    d.cfrc_int[:] = -d0.cfrc_int
    rows["right"].append((chain, d))
    assert all(len(pairs) > 5 for pairs in rows.values())
    return rows


def _read(pairs: list, double: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """read_plants of the stacked states of ``pairs`` (one chain), as the core reads."""
    chain = pairs[0][0]
    st = {f: np.stack([getattr(d, f) for _, d in pairs])
          for f in ("qpos", "qvel", "xipos", "cvel", "cacc", "subtree_com", "site_xpos",
                    "cfrc_int")}
    warn = np.stack([d.warning.number for _, d in pairs])
    n = len(pairs)
    out, healthy = np.empty((n, kernels.N_READ)), np.empty(n, dtype=bool)
    kernels.read_plants(np.arange(n), st["qpos"], st["qvel"], warn, _BAD, st["xipos"],
                        st["cvel"], st["cacc"], st["subtree_com"], st["site_xpos"],
                        st["cfrc_int"], np.tile(chain.body_mass, (n, 1)),
                        np.tile(chain.body_inertia_y, (n, 1)), model_index(chain),
                        np.full(n, double), out, healthy)
    return out, healthy


_BAD = np.array([int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC,
                                   mujoco.mjtWarning.mjWARN_BADQVEL,
                                   mujoco.mjtWarning.mjWARN_BADQPOS)])


def test_read_plants_gives_the_zmp_formulas_in_both_stances() -> None:
    """The core's readings give zmp_multibody's and zmp_cop's bits row by row, on states
    of a walking env in each stance and on a state with no upward ground force (NaN),
    and one row read alone gives the same bits as among many."""
    for side, pairs in _zmp_states().items():
        out, healthy = _read(pairs)
        zmp, cop = out[:, kernels.R_ZMP], out[:, kernels.R_COP]
        assert _bits(zmp) == _bits([zmp_multibody(c, d) for c, d in pairs]), side
        assert _bits(cop) == _bits([zmp_cop(c, d)[0] for c, d in pairs]), side
        assert healthy.all()
        if side == "right":
            assert np.isfinite(zmp[:-1]).all() and np.isfinite(cop[:-1]).all()
            assert np.isnan(zmp[-1]) and np.isnan(cop[-1])
            assert out[-1, kernels.R_MARGIN] == -np.inf
        else:
            assert np.isfinite(zmp).all() and np.isfinite(cop).all()
        for i, pair in enumerate(pairs):
            one, _ = _read([pair])
            assert _bits(one[0]) == _bits(out[i]), (side, i)


def test_read_plants_support_and_margin() -> None:
    """Single support spans the stance foot's heel to toe, double support both feet; the
    margin is the signed distance of the ZMP to the nearer edge."""
    pairs = _zmp_states()["right"][:-1]
    single, _ = _read(pairs)
    double, _ = _read(pairs, double=True)
    for (c, d), s, w in zip(pairs, single, double, strict=True):
        sid = c.site_id
        assert s[kernels.R_LO] == d.site_xpos[sid["heel_r"], 0]
        assert s[kernels.R_HI] == d.site_xpos[sid["toe_r"], 0]
        feet = d.site_xpos[[sid["heel_r"], sid["toe_r"], sid["heel_l"], sid["toe_l"]], 0]
        assert (w[kernels.R_LO], w[kernels.R_HI]) == (feet.min(), feet.max())
        z = s[kernels.R_ZMP]
        assert s[kernels.R_MARGIN] == min(z - s[kernels.R_LO], s[kernels.R_HI] - z)


def _cuff_rows(cuffs: CuffModel, q: np.ndarray, dq: np.ndarray, q_h: np.ndarray,
               dq_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = q.shape[0]
    tau, force = np.zeros((n, 7)), np.zeros((n, 4))
    kernels.cuff_torques(q, dq, np.atleast_2d(q_h), np.atleast_2d(dq_h), cuffs.params,
                         np.array(cuffs.legs), np.arange(n), tau, force)
    return tau, force


def test_cuff_kernel_over_rows_equals_compute_row_by_row() -> None:
    """The cuff kernel over n rows gives CuffModel.compute's torques and forces bit for
    bit; the wearer where the exoskeleton is gives no force; no cuff acts on the waist
    or the ankles; for small angles the hip sees the joint-space spring K r_t^2."""
    cuffs = CuffModel(0.43, 0.41, 4000.0, 60.0)
    rng = np.random.default_rng(6)
    n = 25
    q, q_h = rng.uniform(-1.2, 1.2, (n, 7)), rng.uniform(-1.2, 1.2, (n, 7))
    dq, dq_h = rng.normal(0, 3, (n, 7)), rng.normal(0, 3, (n, 7))
    q_h[0], dq_h[0] = q[0], dq[0]
    tau, force = _cuff_rows(cuffs, q, dq, q_h, dq_h)
    for i in range(n):
        t = cuffs.compute(q[i], dq[i], q_h[i], dq_h[i]).copy()
        assert _bits(tau[i]) == _bits(t), i
        assert _bits(force[i]) == _bits(cuffs.force_n), i
    assert not force[0].any() and (force[1:] > 0).all()
    assert (tau[:, [0, 3, 6]] == 0).all()
    # Small hip offset, knee straight, no motion: tau_hip ~ K (r_t^2 + (L + r_s)^2) dq.
    z = np.zeros((1, 7))
    qh = z.copy()
    qh[0, 1] = 1e-6
    t_small, _ = _cuff_rows(cuffs, z, z, qh, z)
    k_hip = cuffs.K * (cuffs.r_t**2 + (cuffs.L + cuffs.r_s) ** 2)
    assert t_small[0, 1] == pytest.approx(k_hip * 1e-6, rel=1e-5)


def test_cuff_kernel_with_one_shared_wearer_row_equals_repeated_rows() -> None:
    """One wearer row for every state (copies in lockstep) gives the bits of that row
    repeated."""
    cuffs = CuffModel(0.43, 0.41, 4000.0, 60.0)
    rng = np.random.default_rng(8)
    n = 17
    q, dq = rng.uniform(-1.2, 1.2, (n, 7)), rng.normal(0, 3, (n, 7))
    q_h, dq_h = rng.uniform(-1.2, 1.2, 7), rng.normal(0, 3, 7)
    tau, force = _cuff_rows(cuffs, q, dq, q_h, dq_h)
    tau_rows, force_rows = _cuff_rows(cuffs, q, dq, np.tile(q_h, (n, 1)), np.tile(dq_h, (n, 1)))
    assert _bits(tau) == _bits(tau_rows) and _bits(force) == _bits(force_rows)


def test_health_flags_the_bad_rows_only() -> None:
    """The readings' health test: a bad-state warning, a speed of 1e3 or more, or a NaN
    speed flags that row alone."""
    pairs = _zmp_states()["right"][:5]
    datas = [(c, copy_data(c, d)) for c, d in pairs]
    datas[1][1].qvel[2] = 1e3
    datas[2][1].qvel[0] = np.nan
    datas[3][1].warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number = 1
    datas[4][1].qvel[1] = -999.0
    _, healthy = _read(datas)
    assert healthy.tolist() == [True, False, False, False, True]


def copy_data(chain: Any, data: mujoco.MjData) -> mujoco.MjData:
    """A copy of ``data`` (of ``chain.model``)."""
    out = mujoco.MjData(chain.model)
    mujoco.mj_copyData(out, chain.model, data)
    return out


def test_reward_kernel_over_rows_equals_compute_and_the_formulas() -> None:
    """The reward kernel over n rows gives RewardTerms.compute's terms bit for bit, and
    the documented formulas (clipped ones and a -inf margin, a lift-off, included)."""
    lim = np.array([100.0, 120.0, 120.0, 80.0, 120.0, 120.0, 80.0])
    terms = RewardTerms(1.5, 0.7, 0.3, 0.25, lim)
    rng = np.random.default_rng(7)
    n = 30
    err = rng.normal(0, 0.05, (n, 7))
    margin = rng.uniform(-0.12, 0.12, n)
    margin[0], margin[1] = -np.inf, 0.2
    torque = rng.uniform(-1, 1, (n, 7)) * lim
    force = rng.uniform(0, 250, (n, 4))
    many = np.empty((4, n))
    kernels.reward_terms(np.arange(n), err, np.zeros((n, 38)), margin, torque, terms.inv_lim,
                         force, terms.weights, SCALES, many)
    for i in range(n):
        one = terms.compute(err[i], float(margin[i]), torque[i], force[i])
        assert _bits(many[:, i]) == _bits([one[k] for k in RewardTerms.names]), i
    want = (1.5 * np.exp(-np.mean(err**2, axis=1) / 0.05**2),
            0.7 * np.clip(margin / 0.05, -1, 1),
            -0.3 * np.mean((torque / lim) ** 2, axis=1),
            -0.25 * np.minimum(force.mean(axis=1) / 100.0, 1.0))
    np.testing.assert_allclose(many, np.array(want), rtol=1e-12)
    assert many[1, 0] == -0.7 and many[1, 1] == 0.7
    assert (many[3] == -0.25).any() and (many[3] > -0.25).any()


def _state(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, np.ndarray]:
    return {"qpos": data.qpos.copy(), "qvel": data.qvel.copy(),
            **{f: getattr(data, f).copy() for f in OUTPUTS}}


@pytest.mark.parametrize("shared", [False, True])
def test_physics_batch_equals_a_loop_of_mj_step(shared: bool) -> None:
    """PhysicsBatch steps give qpos, qvel and the bound outputs of mj_step bit for bit,
    on per-copy models (perturbed plants) or one shared model with per-copy root
    positions; a step of some ids leaves the others as they were."""
    if shared:
        envs = [ExoFaultEnv(scenario="nominal") for _ in range(3)]
        for i, e in enumerate(envs):
            e.reset(seed=i)
            e.physics.chain.set_root_x(0.1 * i + 0.123456789)
    else:
        envs = [ExoFaultEnv(scenario="tune_uncertainty") for _ in range(3)]
        for i, e in enumerate(envs):
            e.reset(seed=i)
        masses = [e.physics.model.body_mass.tobytes() for e in envs]
        assert len(set(masses)) == 3
    phs = [e.physics for e in envs]
    batch = PhysicsBatch([p.model for p in phs], shared)
    for i, p in enumerate(phs):
        batch.load(i, p.model, p.data)
    off = batch.offset
    rng = np.random.default_rng(8)
    for k in range(60):
        ids = None if k % 3 else np.array([0, 2])
        before = batch.state.copy()
        tau = rng.uniform(-30, 30, (3, 7))
        for i, p in enumerate(phs):
            batch.state[i, off["ctrl"]] = tau[i]
            p.data.ctrl[:] = tau[i]
        failed = batch.step(2, ids)
        assert not failed.any()
        for i, p in enumerate(phs):
            if ids is not None and i not in ids:
                # Not stepped: its state is what it was but for the new ctrl.
                now = batch.state[i].copy()
                now[off["ctrl"]] = before[i, off["ctrl"]]
                assert _bits(now) == _bits(before[i])
                continue
            mujoco.mj_step(p.model, p.data)
            mujoco.mj_step(p.model, p.data)
            want = _state(p.model, p.data)
            assert _bits(batch.state[i, off["qpos"]]) == _bits(want["qpos"]), (k, i)
            assert _bits(batch.state[i, off["qvel"]]) == _bits(want["qvel"]), (k, i)
            for f in OUTPUTS:
                assert _bits(batch.out[f][i]) == _bits(want[f]), (k, i, f)
    # The copies moved, and apart from one another.
    assert not np.array_equal(batch.state[0, off["qpos"]], batch.state[1, off["qpos"]])
    batch.close()


# ---------------------------------------------------------------------- 8. divergence
@pytest.mark.parametrize("bad", [1e6, np.nan])
def test_divergence_of_one_copy_ends_it_alone(bad: float) -> None:
    """A copy whose state blows up reports diverged and terminated (no exception), as
    the single env does, while the other copies step on, bit equal to SyncVectorEnv.

    Within the torque limits MuJoCo does not diverge, so the state is written: a huge
    (1e6 rad/s, past the 1e3 bound) or NaN velocity in copy 1's row of the right-stance
    bank (``vec.core.plants.views[0].qvel``), and the same in the single env's MjData.
    """
    kw = {"scenario": "nominal", "duration": 1.0}
    vec = ExoFaultVectorEnv(3, **kw)
    ref = SyncVectorEnv([lambda: ExoFaultEnv(**kw) for _ in range(3)])
    obs, _ = vec.reset(seed=1)
    ref.reset(seed=1)
    rng = np.random.default_rng(9)
    diverged_at = None
    for step in range(60):
        if step == 20:
            side = SIDES.index(vec.envs[1].physics.stance)
            vec.core.plants.views[side].qvel[1] = bad
            ref.envs[1].unwrapped.physics.data.qvel[:] = bad
        a = pd_action(obs, rng)
        out, out_r = vec.step(a), ref.step(a)
        for x, y, name in zip(out, out_r, ("obs", "reward", "term", "trunc", "info"),
                              strict=True):
            assert_same(x, y, f"step {step}/{name}")
        obs, rew, term, trunc, info = out
        assert np.isfinite(obs).all()
        if step == 20:
            diverged_at = step
            assert info["diverged"].tolist() == [False, True, False]
            assert term.tolist() == [False, True, False] and rew[1] == 0.0
        elif step == 21:
            # Copy 1 autoreset, the others stepped on.
            assert info["time"][1] == 0.0 and (info["time"][[0, 2]] == 22 * vec.dt).all()
            assert not info["diverged"].any()
        else:
            assert not info["diverged"].any() and not term.any()
    assert diverged_at == 20



def test_a_batch_is_freed_once_by_a_finalizer() -> None:
    """A batch is freed by a weakref finalizer (run at interpreter exit before modules
    are torn down, unlike ``__del__``), once: by close() or by the object's end."""
    m = ExoFaultEnv(duration=0.05).physics.model
    b = PhysicsBatch([m, m])
    assert not hasattr(PhysicsBatch, "__del__")
    assert b._free.alive and b._free.atexit
    b.close()
    assert not b._free.alive and b.state.shape[0] == 0 and b.out == {}
    b.close()  # a second close does nothing
    with pytest.raises(RuntimeError, match="closed"):
        b.step(1)
    c = PhysicsBatch([m])
    free = c._free
    del c
    assert not free.alive
