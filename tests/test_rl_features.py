"""Tests of exo_gym.rl.features: the AFTC's fault estimate and FDI flags in the observation.

What the design predicts:

* the features are the AFTC's own ``fault_torque_hat`` (scaled by the limits) and
  ``fault_detected`` when it is fed the torque it applied itself;
* with an exact model (no friction, no cuff forces, no noise) the estimate of a constant
  actuator bias converges to the bias on its joint and stays near 0 elsewhere;
* training (one env and over copies) and evaluation (the agent policy) run the same
  sequence, so the observation the network sees is the same bits in all three.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import exo_gym  # noqa: F401  (registers ExoFault-v0)
from exo_gym import controllers
from exo_gym.joints import JOINT_NAMES
from exo_gym.rl.config import AgentSpec, parse_entry
from exo_gym.rl.features import (
    FEATURE_NAMES,
    N_FEATURES,
    FaultFeatures,
    feature_space,
    resolve_params,
)

pytest.importorskip("stable_baselines3")

BIAS_NM, ONSET_S, KNEE_L = 12.0, 0.1, JOINT_NAMES.index("knee_l")


def _card(duration: float, bias: float = BIAS_NM, onset: float = ONSET_S) -> dict[str, Any]:
    return {"name": "feature_bias", "duration": duration,
            "faults": [{"channel": "actuator", "type": "bias", "joint": "knee_l",
                        "onset": onset, "profile": "abrupt", "end": None,
                        "params": {"bias": bias}}],
            "noise": {"torque": 0.0, "encoder_std": 0.0},
            "uncertainty": {"mass": 0.0, "inertia": 0.0, "com": 0.0, "friction": 0.0},
            "human": {"stride_time_cv": 0.0, "amplitude_cv": 0.0}}


def test_estimate_converges_to_a_constant_actuator_bias() -> None:
    env = gym.make("ExoFault-v0", scenario=_card(0.5), friction=False, interaction=False)
    driver = controllers.make("pftc", env)  # no observer of its own: only the features
    # Thresholds stated here (half the bias), not the shipped set's calibrated ones: the
    # test is of the features, whatever set the AFTC ships with.
    ff = FaultFeatures(env, resolve_params({"friction_id": False,
                                            "fdi_threshold": 0.5 * BIAS_NM}))
    obs, _ = env.reset(seed=0)
    driver.reset()
    ff.reset()
    assert np.array_equal(ff.values(), np.zeros((1, N_FEATURES)))  # fresh: no estimate
    rows = []
    for _ in range(500):
        tau, _ = driver.predict(obs)
        ff.update(obs[None], tau[None])
        obs, _, terminated, truncated, _ = env.step(tau)
        rows.append(ff.values()[0])
        assert not terminated
    f = np.array(rows)
    lim = env.unwrapped.torque_limits
    late = f[-150:, :7].mean(axis=0) * lim  # 0.35 to 0.5 s: 0.25 s after the onset
    assert abs(late[KNEE_L] - BIAS_NM) < 0.5
    assert np.all(np.abs(np.delete(late, KNEE_L)) < 1.0)
    assert f[-1, 7 + KNEE_L] == 1.0 and f[-1, 7:].sum() == 1.0  # flagged, and only it
    before = f[int(ONSET_S / env.unwrapped.dt) - 5, :7] * lim
    assert abs(before[KNEE_L]) < 1.0
    env.close()


def test_features_equal_the_aftcs_own_estimate_when_it_applies_the_torque() -> None:
    env = gym.make("ExoFault-v0", scenario=_card(0.3))
    params = resolve_params(None)
    aftc = controllers.make("aftc", env, params_path=False, **params)
    ff = FaultFeatures(env, params)
    obs, _ = env.reset(seed=3)
    aftc.reset()
    ff.reset()
    lim = env.unwrapped.torque_limits
    for _ in range(300):
        tau, _ = aftc.predict(obs)
        ff.update(obs[None], tau[None])
        obs, *_ = env.step(tau)
        d = aftc.diagnostics()
        v = ff.values()[0]
        assert np.array_equal(v[:7], d["fault_torque_hat"] / lim)
        assert np.array_equal(v[7:], d["fault_detected"].astype(float))
    env.close()


class _Net:
    """A fixed deterministic 'network' that records what it is shown."""

    def __init__(self, n_obs: int) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_obs,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (7,), np.float32)
        self.w = np.random.default_rng(1).standard_normal((7, n_obs)) * 0.05
        self.seen: list[np.ndarray] = []

    def predict(self, x: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        x = np.asarray(x, dtype=np.float64)
        rows = x.reshape(-1, x.shape[-1])
        self.seen.extend(r.copy() for r in rows)
        a = np.tanh(rows @ self.w.T).astype(np.float32)
        return (a if x.ndim == 2 else a[0]), None


def _spec(params: dict[str, Any]) -> AgentSpec:
    run = parse_entry("ppo", "k", {"n_timesteps": 1, "agent_hz": 100,
                                   "fault_features": {"params": params}})
    return run.spec


def _training_episode(venv: Any, n_steps: int = 30) -> list[np.ndarray]:
    """Copy 0's observations through its first episode (its terminal one last), with the
    actions of a :class:`_Net` on every copy."""
    net = _Net(int(venv.observation_space.shape[0]))
    obs = venv.reset()
    seen = [obs[0].copy()]
    for _ in range(n_steps):
        act, _ = net.predict(obs)
        obs, _, done, infos = venv.step(act)
        if done[0]:
            seen.append(infos[0]["terminal_observation"])
            return seen
        seen.append(obs[0].copy())
    raise AssertionError("the first episode did not end")


def _same(inputs: list[np.ndarray], episode: list[np.ndarray]) -> None:
    """The network's inputs at evaluation are the training observations (the terminal one
    is not acted on)."""
    assert len(inputs) == len(episode) - 1
    for a, b in zip(inputs, episode, strict=False):
        assert a.tobytes() == b.tobytes()


CARD = _card(0.25, bias=25.0, onset=0.05)
N_OBS, SEED = 39 + N_FEATURES, 5


def test_one_env_training_and_evaluation_see_the_same_bits() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    from exo_gym.rl.policy import AgentPolicy
    from exo_gym.rl.wrappers import make_agent_env

    params = resolve_params(None)
    ref = DummyVecEnv([lambda: make_agent_env(gym.make("ExoFault-v0", scenario=CARD), 100,
                                              fault_features=params)])
    ref.seed(SEED)
    assert ref.observation_space.shape == (N_OBS,)
    episode = _training_episode(ref)
    ref.close()
    env = gym.make("ExoFault-v0", scenario=CARD)
    net = _Net(N_OBS)
    policy = AgentPolicy(net, _spec(params), env, None)
    obs, _ = env.reset(seed=SEED)
    policy.reset()
    done = False
    while not done:
        tau, _ = policy.predict(obs)
        obs, _, term, trunc, _ = env.step(tau)
        done = term or trunc
    env.close()
    _same(net.seen, episode)


def test_vector_training_and_evaluation_see_the_same_bits() -> None:
    from exo_gym.rl.policy import AgentPolicyVector
    from exo_gym.rl.vec_env import make_sb3_vec_env

    params, n = resolve_params(None), 2
    fast = make_sb3_vec_env("ExoFault-v0", n, seed=SEED, agent_hz=100,
                            fault_features=params, scenario=CARD)
    assert fast.observation_space.shape == (N_OBS,)
    episode = _training_episode(fast)
    fast.close()
    venv = gym.make_vec("ExoFault-v0", num_envs=n, scenario=CARD)
    net = _Net(N_OBS)
    policy = AgentPolicyVector(net, _spec(params), venv, None)
    obs, _ = venv.reset(seed=[SEED + i for i in range(n)])
    for _ in range(10 * (len(episode) - 1)):  # copy 0's first episode, in env steps
        tau, _ = policy.predict(obs)
        obs, *_ = venv.step(tau)
    venv.close()
    _same(net.seen[0::n], episode)  # each due step asks copy 0, then copy 1


def test_features_over_copies_are_the_one_env_features_row_by_row() -> None:
    # Each one-env observer runs on its own env (an observer reads its env's nominal
    # model, which follows that env's stance), stepped with the same torques; the
    # driver is the AFTC over copies plus a perturbation, so that the observers see
    # another torque than their own law's and the body does not fall.
    params, n = resolve_params(None), 3
    card = _card(0.6, bias=25.0, onset=0.05)
    venv = gym.make_vec("ExoFault-v0", num_envs=n, scenario=card)
    envs = [gym.make("ExoFault-v0", scenario=card) for _ in range(n)]
    driver = controllers.make_vector("aftc", venv, params_path=False, **params)
    many = FaultFeatures(venv, params, vector=True)
    ones = [FaultFeatures(e, params) for e in envs]
    seeds = [SEED + i for i in range(n)]
    obs, _ = venv.reset(seed=seeds)
    single = [e.reset(seed=s)[0] for e, s in zip(envs, seeds, strict=True)]
    many.reset()
    for f in ones:
        f.reset()
    rng = np.random.default_rng(2)
    for _ in range(550):  # past the FDI's warm-up (0.3 s), within the 0.6 s episode
        base, _ = driver.predict(obs)
        tau = base + rng.uniform(-2.0, 2.0, (n, 7))
        many.update(obs, tau)
        for i, f in enumerate(ones):
            assert obs[i].tobytes() == single[i].tobytes()
            f.update(single[i][None], tau[i:i + 1])
            assert many.values()[i].tobytes() == f.values()[0].tobytes()
        obs, _, term, trunc, _ = venv.step(tau)
        single = [e.step(tau[i])[0] for i, e in enumerate(envs)]
        assert not (term | trunc).any()
    assert many.values()[:, 7:].any()  # the bias was flagged: the FDI's masks ran
    venv.close()
    for e in envs:
        e.close()


def test_feature_space_names_and_bad_options() -> None:
    base = gym.spaces.Box(-np.inf, np.inf, (39,), np.float64)
    space = feature_space(base)
    assert space.shape == (39 + N_FEATURES,) and len(FEATURE_NAMES) == N_FEATURES
    assert np.all(space.low[-7:] == 0.0) and np.all(space.high[-7:] == 1.0)
    with pytest.raises(ValueError, match="fault_features must be"):
        parse_entry("ppo", "k", {"n_timesteps": 1, "fault_features": "yes"})
    assert parse_entry("ppo", "k", {"n_timesteps": 1}).spec.fault_features is None
    assert parse_entry("ppo", "k", {"n_timesteps": 1,
                                    "fault_features": True}).spec.fault_features == {}


def test_one_training_env_keeps_an_observer_per_scenario_env_and_condition() -> None:
    from exo_gym.rl.features import FaultFeatureObservation
    from exo_gym.rl.wrappers import TuneSuiteEnv

    tune = TuneSuiteEnv("tune", {"duration": 0.05})
    env = FaultFeatureObservation(tune, resolve_params(None))
    seen = {}
    for name in ("tune_bias", "tune_noise_only", "tune_bias"):
        obs, _ = env.reset(options={"scenario": name, "episode_seed": 100000})
        assert obs.shape == (39 + N_FEATURES,)
        observer = env.features.observer
        assert observer.nominal is tune.nominal  # the nominal model of the env it steps
        assert observer.fdi_noisy == (name == "tune_noise_only")
        seen.setdefault(name, observer)
        assert seen[name] is observer  # built once, kept
        env.step(np.zeros(7))
    env.close()


def test_a_residual_controller_follows_the_scenario_env_it_steps() -> None:
    from exo_gym.rl.wrappers import ResidualController, TuneSuiteEnv

    tune = TuneSuiteEnv("tune", {"duration": 0.05})
    env = ResidualController(tune, 0.1, "aftc")
    for name in ("tune_bias", "tune_noise_only"):
        env.reset(options={"scenario": name, "episode_seed": 100000})
        assert env.controller.nominal is tune.nominal
        assert env.controller.fdi_noisy == (name == "tune_noise_only")
        env.step(np.zeros(7))
    env.close()


def test_bad_torques_are_refused() -> None:
    env = gym.make("ExoFault-v0", scenario="nominal", duration=0.05)
    ff = FaultFeatures(env, resolve_params(None))
    obs, _ = env.reset(seed=0)
    ff.reset()
    with pytest.raises(ValueError, match="tau must be 1 x 7"):
        ff.update(obs[None], np.zeros((1, 6)))
    with pytest.raises(ValueError, match="finite"):
        ff.update(obs[None], np.full((1, 7), np.nan))
    env.close()


def test_vector_training_env_equals_one_env_training_envs_with_the_features() -> None:
    """make_sb3_vec_env with the features is, bit for bit, a DummyVecEnv of one-env
    training envs with them: observations (features included), rewards, dones and
    terminal observations, through an episode's end."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from exo_gym.rl.vec_env import make_sb3_vec_env
    from exo_gym.rl.wrappers import make_agent_env

    params, n = resolve_params(None), 2
    fast = make_sb3_vec_env("ExoFault-v0", n, seed=SEED, agent_hz=100,
                            fault_features=params, scenario=CARD)
    ref = DummyVecEnv([lambda: make_agent_env(gym.make("ExoFault-v0", scenario=CARD), 100,
                                              fault_features=params) for _ in range(n)])
    ref.seed(SEED)
    net = _Net(N_OBS)
    oa, ob = fast.reset(), ref.reset()
    ends = 0
    for _ in range(30):  # past the first episodes' ends (at most 25 agent steps)
        assert oa.tobytes() == ob.tobytes()
        act, _ = net.predict(oa)
        oa, ra, da, ia = fast.step(act)
        ob, rb, db, ib = ref.step(act)
        assert ra.tobytes() == rb.tobytes() and np.array_equal(da, db)
        for i in np.flatnonzero(da):
            ends += 1
            assert (ia[i]["terminal_observation"].tobytes()
                    == ib[i]["terminal_observation"].tobytes())
    assert ends >= n
    fast.close()
    ref.close()
