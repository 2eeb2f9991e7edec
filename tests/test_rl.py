"""Tests of exo_gym.rl and baselines/train.py: wrappers, configs, training, resume, harness.

The end-to-end tests train tiny agents (a few hundred agent steps on 0.5 s episodes),
then check what the theory of the wrappers predicts: the loaded policy reproduces the
training wrappers' trajectory bit for bit, residual corrections stay inside their bound,
a rerun never duplicates work, and the benchmark harness evaluates the agent.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from conftest import TINY_SUITE
from conftest import train_module as _train_module

import exo_gym  # noqa: F401  (registers ExoFault-v0)
from exo_gym.faults import load_suite
from exo_gym.rl import (
    ActionHold,
    TorqueMap,
    TuneSuiteEnv,
    check_disjoint,
    hold_steps,
    load_policy,
    make_agent_env,
    parse_entry,
    read_agent,
)
from exo_gym.rl.config import activation, algo_kwargs_to_objects
from exo_gym.rl.training import _cut_logs

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[1]
LIMITS = np.array([60.0, 120.0, 100.0, 80.0, 120.0, 100.0, 80.0])


# --------------------------------------------------------------------------- torque maps
def test_pure_torque_map_spans_the_limits_exactly() -> None:
    tm = TorqueMap(LIMITS)
    np.testing.assert_array_equal(tm(np.ones(7)), LIMITS)
    np.testing.assert_array_equal(tm(-np.ones(7)), -LIMITS)
    np.testing.assert_array_equal(tm(np.full(7, 3.0)), LIMITS)  # out-of-box actions clip
    np.testing.assert_array_equal(tm(np.zeros(7)), np.zeros(7))


def test_residual_torque_map_bounds_the_correction_and_the_total() -> None:
    rng = np.random.default_rng(0)
    tm = TorqueMap(LIMITS, residual_fraction=0.1)
    for _ in range(200):
        base = rng.uniform(-1.2, 1.2, 7) * LIMITS
        a = rng.uniform(-2.0, 2.0, 7)
        tau = tm(a, base)
        assert np.all(np.abs(tau) <= LIMITS)
        base_in = np.clip(base, -LIMITS, LIMITS)
        # Inside the limits, the torque departs from the base by at most 10 % of the limits.
        inside = np.abs(base + 0.1 * LIMITS * np.clip(a, -1, 1)) <= LIMITS
        np.testing.assert_allclose(tau[inside], (base + 0.1 * LIMITS * np.clip(a, -1, 1))[inside])
        assert np.all(np.abs(tau - base_in) <= 0.1 * LIMITS + 1e-12)
    with pytest.raises(ValueError, match="base controller"):
        tm(np.zeros(7))


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5])
def test_residual_fraction_range_is_enforced(bad: float) -> None:
    with pytest.raises(ValueError, match="residual_fraction"):
        TorqueMap(LIMITS, residual_fraction=bad)


def test_hold_steps() -> None:
    assert hold_steps(0.001, 100) == 10
    assert hold_steps(0.001, None) == 1
    assert hold_steps(0.001, 1000) == 1
    with pytest.raises(ValueError, match="agent_hz"):
        hold_steps(0.001, 300)
    with pytest.raises(ValueError, match="agent_hz"):
        hold_steps(0.001, 2000)


# --------------------------------------------------------------------------- action hold
class _CountEnv(gym.Env):
    """Reward = step index; terminates after ``end`` steps; records the actions it got."""

    def __init__(self, end: int) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float64)
        self.end, self.n, self.actions = end, 0, []

    def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
        self.n, self.actions = 0, []
        return np.zeros(1), {}

    def step(self, action: Any) -> Any:
        self.n += 1
        self.actions.append(float(np.asarray(action)[0]))
        return np.array([float(self.n)]), float(self.n), self.n >= self.end, False, {}


def test_action_hold_sums_rewards_and_stops_at_termination() -> None:
    inner = _CountEnv(end=7)
    env = ActionHold(inner, 5)
    env.reset()
    obs, r, term, _, info = env.step(np.array([0.5]))
    assert (r, term, info["hold_steps"], obs[0]) == (1 + 2 + 3 + 4 + 5, False, 5, 5.0)
    obs, r, term, _trunc, info = env.step(np.array([-0.5]))
    assert (r, term, info["hold_steps"], obs[0]) == (6 + 7, True, 2, 7.0)
    assert inner.actions == [0.5] * 5 + [-0.5] * 2
    with pytest.raises(ValueError, match="k"):
        ActionHold(inner, 0)


# --------------------------------------------------------------------------- suites
def test_tune_suite_is_disjoint_from_the_leaderboard() -> None:
    check_disjoint(load_suite("tune"))
    leaky = load_suite({"name": "leaky", "scenarios": ["tune_loe", "nominal"], "seeds": [100000]})
    with pytest.raises(ValueError, match="nominal"):
        check_disjoint(leaky)
    seeds = load_suite({"name": "leaky", "scenarios": ["tune_loe"], "seeds": [0, 100000]})
    with pytest.raises(ValueError, match="seeds"):
        check_disjoint(seeds)


def test_tune_suite_env_draws_only_suite_episodes_reproducibly() -> None:
    env = TuneSuiteEnv(TINY_SUITE, {"duration": 0.01})
    draws = []
    for seed in (3, None, None, None, 3, None, None, None):
        _, info = env.reset(seed=seed)
        draws.append((info["scenario"], info["episode_seed"]))
    assert draws[:4] == draws[4:]
    assert {d[0] for d in draws} <= set(TINY_SUITE["scenarios"])
    assert {d[1] for d in draws} <= set(TINY_SUITE["seeds"])
    _, info = env.reset(options={"scenario": "tune_loe", "episode_seed": 100001})
    assert (info["scenario"], env.scenario.name) == ("tune_loe", "tune_loe")
    with pytest.raises(ValueError, match="not in suite"):
        env.reset(options={"scenario": "nominal"})
    with pytest.raises(ValueError, match="leaderboard"):
        TuneSuiteEnv({"name": "bad", "scenarios": ["nominal"], "seeds": [100000]})
    env.close()


# --------------------------------------------------------------------------- configs
def test_shipped_hyperparameter_files_parse() -> None:
    import yaml

    for algo in ("ppo", "sac", "td3"):
        data = yaml.safe_load((ROOT / "baselines" / "hyperparams" / f"{algo}.yml").read_text())
        assert "ExoFault-v0" in data
        for key, entry in data.items():
            run = parse_entry(algo, key, entry)
            assert run.spec.algo == algo and run.n_timesteps > 0
            objs = algo_kwargs_to_objects(run.algo_kwargs, 7)
            act = objs.get("policy_kwargs", {}).get("activation_fn")
            assert act is None or isinstance(act, type)


def test_config_errors_name_the_key() -> None:
    base = {"n_timesteps": 10, "agent_hz": 100}
    with pytest.raises(ValueError, match="learning_rat"):
        parse_entry("ppo", "k", {**base, "learning_rat": 1e-3})
    with pytest.raises(ValueError, match="residual"):
        parse_entry("ppo", "k", {**base, "residual": {"fractoin": 0.1}})
    with pytest.raises(ValueError, match="n_timesteps"):
        parse_entry("ppo", "k", {"n_timesteps": 0})
    with pytest.raises(ValueError, match="algo"):
        parse_entry("dqn", "k", base)
    with pytest.raises(ValueError, match="activation_fn"):
        activation("sigmoidish")


def test_cut_logs_drops_rows_after_the_checkpoint(tmp_path: Path) -> None:
    mon = tmp_path / "monitor"
    mon.mkdir()
    (mon / "0.monitor.csv").write_text(
        '#{"t_start": 0}\nr,l,t,time,fell,scenario\n'
        "1.0,40,0.1,0.4,True,a\n2.0,50,0.2,0.5,True,a\n3.0,30,0.3,0.3,True,a\n")
    (tmp_path / "eval.csv").write_text("agent_steps,mean_return\n0,1.0\n64,2.0\n128,3.0\n")
    _cut_logs(tmp_path, 100, 1, 10)
    m = pd.read_csv(mon / "0.monitor.csv", skiprows=1)
    assert m["l"].tolist() == [40, 50]
    assert (mon / "0.monitor.csv").read_text().startswith('#{"t_start": 0}\n')
    assert pd.read_csv(tmp_path / "eval.csv")["agent_steps"].tolist() == [0, 64]


# --------------------------------------------------------------------------- end to end
def _tiny_run(tmp_path: Path, algo: str, key: str, extra: list[str], steps: int) -> Path:
    suite = tmp_path / "tiny_suite.yaml"
    suite.write_text(json.dumps(TINY_SUITE))
    agent = tmp_path / f"{algo}_agent"
    argv = ["--algo", algo, "--key", key, "--seed", "1", "--n-timesteps", str(steps),
            "--run-dir", str(tmp_path / f"{algo}_run"), "--agent-dir", str(agent),
            "--set", "env_kwargs.duration=0.5", "--set", f"suite={suite}",
            "--checkpoint-freq", str(steps // 2), "--eval-freq", str(steps // 2),
            "--eval-episodes", "1", "--no-progress", *extra]
    assert _train_module().main(argv) == 0
    return agent


def _rollouts_agree(agent: Path, scenario: str, seed: int) -> dict[str, Any]:
    """Wrapper rollout (training path) vs harness rollout of load_policy (evaluation path)."""
    from exo_gym.benchmark.runner import rollout

    spec, _, model_path, _ = read_agent(agent)
    kwargs = {"scenario": scenario, "duration": 0.5, "disable_env_checker": True}
    # The policy runs on the env it was built on: the nominal model's double-support
    # split is that env's (its core sets it at every step).
    env = gym.make("ExoFault-v0", **kwargs)
    policy = load_policy(model_path, env)
    wrapped = make_agent_env(gym.make("ExoFault-v0", **kwargs), spec.agent_hz,
                             spec.residual_fraction, spec.controller, spec.controller_params,
                             spec.fault_features)
    obs, _ = wrapped.reset(seed=seed)
    obs_seq, rewards = [], []
    while True:
        obs, r, term, trunc, _info = wrapped.step(policy.agent_action(obs))
        obs_seq.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    rec = rollout(policy, env, seed)
    k = policy.k
    h_obs, h_rew = rec.data["obs"], rec.data["reward"]
    n = rec.n_steps
    assert len(rewards) == -(-n // k)
    for i, (o, r) in enumerate(zip(obs_seq[:-1], rewards[:-1], strict=True)):
        # The env's entries (a fault-aware agent's observation has the features after).
        np.testing.assert_array_equal(o[:h_obs.shape[1]], h_obs[(i + 1) * k])
        total = 0.0
        for x in h_rew[i * k:(i + 1) * k]:
            total += float(x)
        assert total == r
    return {"policy": policy, "record": rec}


def test_tiny_ppo_residual_trains_loads_and_matches_the_harness(tmp_path: Path) -> None:
    from exo_gym.benchmark.episode import execute
    from exo_gym.benchmark.spec import PolicySpec

    agent = _tiny_run(tmp_path, "ppo", "ExoFault-v0-residual",
                      ["--set", "n_steps=128", "--set", "batch_size=64", "--set", "n_epochs=2"],
                      256)
    for f in ("policy.pt", "agent.json", "obs_norm.json", "config.yml", "training.json",
              "README.md", "learning_curve.csv", "learning_curve.png"):
        assert (agent / f).is_file(), f
    assert not (agent / "model.zip").exists()  # the exported agent is pickle-free
    training = json.loads((agent / "training.json").read_text())
    assert training["budget"]["agent_steps"] == 256
    assert training["budget"]["env_steps"] <= 256 * training["budget"]["hold_k"]
    assert "--n-timesteps 256" in (agent / "README.md").read_text()

    out = _rollouts_agree(agent, "tune_noise_only", 7)
    policy, rec = out["policy"], out["record"]
    assert policy.k == 10 and policy.uses_ground_truth is False
    corr = rec.data["diag.residual_torque_nm"]
    assert np.all(np.abs(corr) <= 0.1 * policy.torque_map.limits + 1e-9)
    assert policy.training_budget["agent_steps"] == 256

    result = execute(PolicySpec(f"sb3:{agent}"), "nominal", 0, {"duration": 0.5})
    assert result["meta"]["uses_ground_truth"] is False
    assert result["meta"]["n_steps"] >= 1 and result["metrics"]

    # Rerunning the same command continues nothing and duplicates nothing.
    run = tmp_path / "ppo_run"
    mon_before = (run / "monitor" / "0.monitor.csv").read_text()
    eval_before = (run / "eval.csv").read_text()
    _tiny_run(tmp_path, "ppo", "ExoFault-v0-residual",
              ["--set", "n_steps=128", "--set", "batch_size=64", "--set", "n_epochs=2"], 256)
    assert (run / "monitor" / "0.monitor.csv").read_text() == mon_before
    assert (run / "eval.csv").read_text() == eval_before
    # A different config in the same run directory is refused.
    with pytest.raises(ValueError, match="different run"):
        _tiny_run(tmp_path, "ppo", "ExoFault-v0-residual",
                  ["--set", "n_steps=64", "--set", "batch_size=64", "--set", "n_epochs=2"], 256)


def test_tiny_sac_pure_resumes_from_its_checkpoint(tmp_path: Path) -> None:
    extra = ["--set", "learning_starts=50", "--set", "batch_size=32", "--set", "buffer_size=1000"]
    _tiny_run(tmp_path, "sac", "ExoFault-v0", extra, 100)
    run = tmp_path / "sac_run"
    assert (run / "checkpoint" / "replay_buffer.pkl").is_file()
    agent = _tiny_run(tmp_path, "sac", "ExoFault-v0", extra, 200)
    state = json.loads((run / "checkpoint" / "state.json").read_text())
    assert state["num_timesteps"] == 200 and state["done"]
    ev = pd.read_csv(run / "eval.csv")
    assert ev["agent_steps"].is_unique and ev["agent_steps"].is_monotonic_increasing
    assert ev["agent_steps"].iloc[-1] == 200
    assert pd.read_csv(run / "monitor" / "0.monitor.csv", skiprows=1)["l"].sum() <= 200
    out = _rollouts_agree(agent, "tune_loe", 3)
    assert out["policy"].diagnostics() == {}
    with pytest.raises(ValueError, match="no parameters"):
        load_policy(agent, gym.make("ExoFault-v0", duration=0.1), deterministic=False)


def test_same_seed_same_agent(tmp_path: Path) -> None:
    import torch

    extra = ["--set", "n_steps=64", "--set", "batch_size=32", "--set", "n_epochs=1",
             "--no-export"]
    params = []
    for sub in ("a", "b"):
        d = tmp_path / sub
        d.mkdir()
        _tiny_run(d, "ppo", "ExoFault-v0", extra, 128)
        from stable_baselines3 import PPO

        model = PPO.load(d / "ppo_run" / "checkpoint" / "model.zip", device="cpu")
        params.append({k: v.clone() for k, v in model.policy.state_dict().items()})
    assert params[0].keys() == params[1].keys()
    for key in params[0]:
        assert torch.equal(params[0][key], params[1][key]), key
    ev = [pd.read_csv(tmp_path / s / "ppo_run" / "eval.csv") for s in ("a", "b")]
    pd.testing.assert_frame_equal(ev[0].drop(columns="wall_time_s"),
                                  ev[1].drop(columns="wall_time_s"))


def test_resumed_run_keeps_its_recorded_controller_params() -> None:
    from exo_gym.rl.training import resolve_config

    path = ROOT / "baselines" / "hyperparams" / "ppo.yml"
    fresh = resolve_config("ppo", path, "ExoFault-v0-residual")
    assert fresh.spec.controller_params is not None
    recorded = {**fresh.spec.controller_params, "xi1": 7.5}
    resumed = resolve_config("ppo", path, "ExoFault-v0-residual", stored_params=recorded)
    assert resumed.spec.controller_params is not None
    assert np.allclose(resumed.spec.controller_params["xi1"], 7.5)
    assert {k: v for k, v in resumed.spec.controller_params.items() if k != "xi1"} == {
        k: v for k, v in fresh.spec.controller_params.items() if k != "xi1"}


def test_tiny_ppo_on_the_vector_env_trains_resumes_and_exports(tmp_path: Path) -> None:
    """--vec-env: one suite scenario per copy, episode seeds from the suite, one Monitor."""
    import yaml

    extra = ["--vec-env", "--set", "n_envs=2", "--set", "n_steps=64", "--set", "batch_size=64",
             "--set", "n_epochs=1"]
    agent = _tiny_run(tmp_path, "ppo", "ExoFault-v0-residual", extra, 256)
    run = tmp_path / "ppo_run"
    entry = yaml.safe_load((run / "config.yml").read_text())["ExoFault-v0-residual"]
    assert entry["vec_env"] is True and entry["n_envs"] == 2
    mon = pd.read_csv(run / "monitor" / "0.monitor.csv", skiprows=1)
    assert set(mon["scenario"]) <= set(TINY_SUITE["scenarios"]) and len(mon) >= 2
    assert mon["l"].sum() <= 256
    state = json.loads((run / "checkpoint" / "state.json").read_text())
    assert state["num_timesteps"] == 256 and state["env_steps"] <= 2560
    _rollouts_agree(agent, "tune_loe", 4)
    before = (run / "monitor" / "0.monitor.csv").read_text()
    _tiny_run(tmp_path, "ppo", "ExoFault-v0-residual", extra, 256)  # budget spent: no work
    assert (run / "monitor" / "0.monitor.csv").read_text() == before
    other = tmp_path / "one_copy"
    other.mkdir()
    with pytest.raises(ValueError, match="n_envs must be at least the 2 scenarios"):
        _tiny_run(other, "ppo", "ExoFault-v0", ["--vec-env", "--set", "n_steps=64"], 64)
    assert not (other / "ppo_run").exists()  # refused before the run directory is made


def test_tiny_fault_aware_ppo_reloads_and_matches_the_harness(tmp_path: Path) -> None:
    """The fault features (the AFTC's estimate and flags) in training on the vector env,
    rebuilt by the loaded policy: the harness rollout repeats the training wrappers'."""
    extra = ["--set", "n_envs=2", "--set", "n_steps=16", "--set", "batch_size=32",
             "--set", "n_epochs=1"]
    agent = _tiny_run(tmp_path, "ppo", "ExoFault-v0-vec-fault-aware", extra, 64)
    spec, _, _, _ = read_agent(agent)
    assert spec.fault_features is not None and "fdi_threshold" in spec.fault_features
    out = _rollouts_agree(agent, "tune_bias", 4)
    assert out["policy"].features is not None
