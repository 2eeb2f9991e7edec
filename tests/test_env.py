"""ExoFault-v0: API, validation, determinism, tracking, ZMP consistency, divergence."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import exo_gym
from exo_gym.env.exo_env import OBSERVATION_STRUCTURE as S

QUIET = {"friction": False, "interaction": False}


def ctc_action(env: gym.Env, obs: np.ndarray, wn: float = 30.0) -> np.ndarray:
    """Computed-torque PD from the observation and the nominal model only."""
    u = env.unwrapped
    q, dq = obs[S["q"]], obs[S["dq"]]
    e, de = q - obs[S["q_ref"]], dq - obs[S["dq_ref"]]
    stance = "right" if obs[S["stance"]][0] > 0.5 else "left"
    M, h = u.nominal.dynamics(q, dq, stance)
    return M @ (obs[S["ddq_ref"]] - 2 * wn * de - wn**2 * e) + h


def run_ctc(env: gym.Env, seed: int = 0) -> dict[str, np.ndarray]:
    obs, info = env.reset(seed=seed)
    out: dict[str, list] = {"err": [], "zmp": [], "cop": [], "margin": [], "fell": [],
                            "clear": [], "switch": [], "obs": []}
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(ctc_action(env, obs))
        out["err"].append(info["q_true"] - info["q_ref"])
        out["zmp"].append(info["zmp"])
        out["cop"].append(info["zmp_cop"])
        out["margin"].append(info["zmp_margin"])
        out["fell"].append(info["fell"])
        out["clear"].append(info["swing_clearance_m"])
        out["switch"].append(info["stance_switched"])
        out["obs"].append(obs)
        done = term or trunc
    return {k: np.asarray(v) for k, v in out.items()}


def test_registered_and_contract_names() -> None:
    env = gym.make("ExoFault-v0")
    u = env.unwrapped
    assert list(u.nominal.joint_names) == list(exo_gym.JOINT_NAMES)
    for k in ("q", "dq", "q_ref", "dq_ref", "ddq_ref", "phase", "stance"):
        assert k in u.observation_structure
    obs, info = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    obs, r, te, tr, info = env.step(np.zeros(7))
    for k in ("q_true", "dq_true", "torque_command", "torque_delivered", "zmp", "zmp_cop",
              "support", "zmp_margin", "com", "cuff_force_n", "stance", "fell", "fault"):
        assert k in info
    terms = [v for k, v in info.items() if k.startswith("reward_")]
    assert len(terms) >= 4 and sum(terms) == pytest.approx(r)
    assert u.dt == pytest.approx(1e-3)


def test_gymnasium_and_sb3_check_env() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make("ExoFault-v0", duration=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)
        sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
        sb3.check_env(gym.make("ExoFault-v0", duration=0.2).unwrapped, warn=False)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"bogus": 1}, "bogus"),
    ({"stride_time": 5.0}, r"stride_time must be a number in \[1, 1.6\]"),
    ({"control_hz": 1000.0, "physics_hz": 1500.0}, "whole number"),
    ({"ground": "ice"}, "ground"),
    ({"friction": "yes"}, "friction"),
    ({"subject": {"mass_kg": 500.0}}, "mass_kg"),
    ({"duration": -1.0}, "duration"),
])
def test_bad_kwargs_are_named(kwargs: dict, match: str) -> None:
    with pytest.raises((TypeError, ValueError), match=match):
        gym.make("ExoFault-v0", **kwargs)


def test_non_finite_action_names_the_joint() -> None:
    env = gym.make("ExoFault-v0")
    env.reset(seed=0)
    a = np.zeros(7)
    a[2] = np.nan
    with pytest.raises(ValueError, match="knee_r"):
        env.step(a)


def test_clipping_is_reported() -> None:
    env = gym.make("ExoFault-v0", **QUIET)
    env.reset(seed=0)
    a = np.zeros(7)
    a[1] = 1e4
    _, _, _, _, info = env.step(a)
    assert info["saturated"][1] and not info["saturated"][0]
    assert info["torque_command"][1] == pytest.approx(env.unwrapped.torque_limits[1])


def test_divergence_ends_episode_with_flag() -> None:
    env = gym.make("ExoFault-v0")
    env.reset(seed=0)
    env.unwrapped.physics.data.qvel[0] = np.inf
    obs, r, term, trunc, info = env.step(np.zeros(7))
    assert term and info["diverged"] and np.isfinite(obs).all()


def test_same_seed_same_bits() -> None:
    def episode(seed: int) -> np.ndarray:
        env = gym.make("ExoFault-v0", scenario="paper", duration=1.5)
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        rng = np.random.default_rng(0)
        done = False
        while not done:
            a = ctc_action(env, obs) + rng.normal(0, 1, 7)
            obs, r, te, tr, info = env.step(a)
            rows.append(np.concatenate([obs, info["torque_delivered"], [r, info["zmp"]]]))
            done = te or tr
        return np.concatenate([np.ravel(x) for x in rows])

    a, b, c = episode(7), episode(7), episode(8)
    assert np.array_equal(a, b, equal_nan=True)
    assert not np.array_equal(a[: c.size], c[: a.size])


def _frozen(x: object) -> object:
    """A deep copy of obs/info values (arrays copied), to compare later."""
    if isinstance(x, np.ndarray):
        return x.copy()
    if isinstance(x, dict):
        return {k: _frozen(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return type(x)(_frozen(v) for v in x)
    return x


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b or (a != a and b != b)


@pytest.mark.parametrize("scenario", ["nominal", "paper"])
def test_returned_obs_and_info_are_not_reused_buffers(scenario: str) -> None:
    """What a step returns stays as it was after later steps (stance switches included)."""
    env = gym.make("ExoFault-v0", scenario=scenario, duration=0.8)
    obs, info = env.reset(seed=3)
    kept = [(obs, info, _frozen(obs), _frozen(info))]
    done = False
    while not done:
        obs, _, te, tr, info = env.step(ctc_action(env, obs))
        kept.append((obs, info, _frozen(obs), _frozen(info)))
        done = te or tr
    assert any(i["stance_switched"] for _, i, _, _ in kept)
    for obs, info, obs0, info0 in kept:
        assert _same(obs, obs0) and _same(info, info0)


@pytest.mark.parametrize("stance", ["right", "left"])
def test_bound_zmp_readers_equal_the_reference_formulas_bit_for_bit(stance: str) -> None:
    """info's zmp and zmp_cop are exactly zmp_multibody and zmp_cop of the data MuJoCo
    stepped (the env's own MjData)."""
    from exo_gym.env import zmp

    env = gym.make("ExoFault-v0", scenario="paper").unwrapped
    obs, _ = env.reset(seed=1)
    ph = env.physics
    # Single support: the one-foot readers (both feet's are tested in test_closed_chain).
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(700):
        obs, _, _, _, info = env.step(ctc_action(env, obs) + rng.normal(0, 5, 7))
        if (ph.stance != stance or info["stance_switched"] or info["double_support"]
                or np.any(info["landing"])):  # a landing step reads the closed chain
            continue
        mb, cop = info["zmp"], info["zmp_cop"]
        ref_mb, ref_cop = zmp.zmp_multibody(ph.chain, ph.data), zmp.zmp_cop(ph.chain, ph.data)[0]
        assert np.float64(mb).tobytes() == np.float64(ref_mb).tobytes()
        assert np.float64(cop).tobytes() == np.float64(ref_cop).tobytes()
        checked += 1
    assert checked > 50


def test_ctc_tracks_reference_without_fall() -> None:
    env = gym.make("ExoFault-v0", duration=10.0, **QUIET)
    out = run_ctc(env)
    assert len(out["err"]) == 10000 and not out["fell"].any()
    rms_deg = np.rad2deg(np.sqrt(np.mean(out["err"] ** 2)))
    assert rms_deg < 0.1
    # Ten seconds at 1.1 s per stride: a stance switch at every heel strike.
    assert out["switch"].sum() == int(10.0 / 1.1 * 2)
    # Multi-body ZMP and centre of pressure agree over the gait.
    assert np.sqrt(np.mean((out["zmp"] - out["cop"]) ** 2)) < 5e-3


def test_margin_negative_terminates_as_fall() -> None:
    env = gym.make("ExoFault-v0", **QUIET)
    obs, _ = env.reset(seed=0)
    fell_at = None
    for k in range(2000):
        a = np.zeros(7)
        a[3] = 200.0  # stance ankle pushes hard: ZMP leaves the foot
        obs, r, term, trunc, info = env.step(a)
        if term:
            fell_at = k
            break
    assert fell_at is not None and info["fell"]
    assert info["zmp_margin"] < 0
    env2 = gym.make("ExoFault-v0", terminate_on_fall=False, duration=0.3, **QUIET)
    env2.reset(seed=0)
    for _ in range(300):
        a = np.zeros(7)
        a[3] = 200.0
        *_, term, trunc, info = env2.step(a)
        assert not term


def test_rgb_array_render_follows_the_walker() -> None:
    env = gym.make("ExoFault-v0", render_mode="rgb_array", render_width=96, render_height=64)
    env.reset(seed=0)
    first = env.render()
    for _ in range(300):
        env.step(np.zeros(7))
    later = env.render()
    env.close()
    assert first.shape == (64, 96, 3) and first.dtype == np.uint8
    assert first.std() > 0 and not np.array_equal(first, later)


@pytest.mark.parametrize("stance", ["right", "left"])
def test_env_plant_accelerations_match_the_nominal_model(stance: str) -> None:
    """Friction and interaction off: the plant's qacc is M^-1 (tau - h) of env.nominal."""
    import mujoco

    from exo_gym.joints import range_rad

    # The open chain of single support (the closed chain: tests/test_closed_chain.py).
    env = gym.make("ExoFault-v0", heel_strike="clock", **QUIET).unwrapped
    env.reset(seed=0)
    ph = env.physics
    if ph.stance != stance:
        ph.switch_stance()
    lo, hi = range_rad()
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, dq = rng.uniform(lo + 0.05, hi - 0.05), rng.uniform(-2, 2, 7)
        tau = rng.uniform(-100, 100, 7)
        ph.chain.set_state(ph.data, q, dq)
        ph.data.ctrl[:] = tau
        mujoco.mj_forward(ph.model, ph.data)
        M, h = env.nominal.dynamics(q, dq, stance)
        expected = np.linalg.solve(M, tau - h)
        got = ph.data.qacc[ph.chain.dadr]
        assert np.abs(got - expected).max() <= 0.01 * np.abs(expected).max()
