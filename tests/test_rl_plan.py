"""The training programme (exo_gym.rl.plan): composition, commands, estimate, the plateau
stop inside a run, and (slow) a whole tiny plan from training to the recipe's files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml

from exo_gym.rl.plan import (
    EVAL_EPISODES,
    EVAL_EVERY_ENV_STEPS,
    PLATEAU,
    PROGRAMME,
    SEEDS,
    Recipe,
    estimate,
    plan_runs,
    run_plan,
    train_command,
)

pytest.importorskip("stable_baselines3")

BASELINES = Path(__file__).resolve().parents[1] / "baselines"
TINY = ["--set", "env_kwargs.duration=0.05", "--set", "n_envs=9", "--set", "n_steps=4",
        "--set", "batch_size=12", "--set", "n_epochs=1", "--eval-episodes", "1"]


def test_programme_and_the_fault_aware_pair() -> None:
    names = [r.name for r in PROGRAMME]
    assert len(set(names)) == len(names) == 6 and SEEDS == (0, 1, 2)
    assert len(plan_runs()) == 18
    assert {r.algo for r in PROGRAMME} == {"ppo", "sac"}
    by = {r.name: r for r in PROGRAMME}
    pure, aware = by["ppo_pure_vec"], by["ppo_fault_aware_vec"]
    hp = yaml.safe_load((BASELINES / "hyperparams" / "ppo.yml").read_text(encoding="utf-8"))
    a, b = dict(hp[pure.key]), dict(hp[aware.key])
    assert b.pop("fault_features") is True and "fault_features" not in a
    assert a == b  # the pair differs in the features only
    for r in PROGRAMME:  # every recipe trains on the vector env, never a committed name
        entry = yaml.safe_load((BASELINES / "hyperparams" / f"{r.algo}.yml").read_text(
            encoding="utf-8"))[r.key]
        assert entry["vec_env"] is True and not (BASELINES / "agents" / r.name /
                                                 "agent.json").exists()


def test_commands_convert_env_steps_and_apply_the_study(tmp_path: Path) -> None:
    base = tmp_path / "baselines"
    shutil.copytree(BASELINES / "hyperparams", base / "hyperparams",
                    ignore=shutil.ignore_patterns("study"))
    run = plan_runs([PROGRAMME[0]], [1], tmp_path / "runs", tmp_path / "agents")[0]
    cmd = train_command(run, 5_000_000, PLATEAU, base)
    arg = {cmd[i]: cmd[i + 1] for i in range(2, len(cmd) - 1) if cmd[i].startswith("--")}
    assert arg["--n-timesteps"] == "500000"  # 5 M env steps at 10 env steps per action
    assert arg["--eval-freq"] == str(EVAL_EVERY_ENV_STEPS // 10)
    assert arg["--eval-episodes"] == str(EVAL_EPISODES) and arg["--seed"] == "1"
    assert arg["--plateau-min-env-steps"] == str(PLATEAU.min_env_steps)
    assert "--set" not in cmd
    (base / "hyperparams" / "study").mkdir()
    (base / "hyperparams" / "study" / "ppo.yml").write_text(yaml.safe_dump(
        {"tuned": {"learning_rate": 1e-4, "policy_kwargs.net_arch": {"pi": [8], "vf": [8]}}}))
    cmd = train_command(run, 5_000_000, None, base)
    sets = [cmd[i + 1] for i, c in enumerate(cmd) if c == "--set"]
    assert sets == ["learning_rate=0.0001", 'policy_kwargs.net_arch={"pi": [8], "vf": [8]}']
    assert "--plateau" not in cmd


def test_estimate_from_measurements(tmp_path: Path) -> None:
    runs = plan_runs([PROGRAMME[0]], [0, 1], tmp_path / "runs", tmp_path / "agents")
    m = {"ppo_pure_vec": {"agent_steps_per_s": 250.0, "eval_s_per_env_step": 1e-4,
                          "hold_k": 10.0}}
    rows = estimate(runs, 1_000_000, measured=m)
    # 1e5 agent steps at 250/s = 400 s; 5 evaluations of 9 episodes of 1e4 steps at 1e-4 s.
    assert [r["estimate_s"] for r in rows] == [400.0 + 5 * 9 * 10_000 * 1e-4] * 2
    assert rows[0]["env_steps_left"] == 1_000_000


class _StopAfter:
    """A stop rule that says 'plateau' at the second evaluation."""

    def plateaued(self, returns: list[float], env_steps: list[int]) -> bool:
        return len(returns) >= 2


def test_a_run_stops_at_a_plateau_and_stays_done(tmp_path: Path) -> None:
    from exo_gym.rl.training import train

    kw: dict[str, Any] = {"overrides": {"env_kwargs.duration": 0.05, "n_envs": 9,
                                        "n_steps": 4, "batch_size": 12, "n_epochs": 1},
                          "n_timesteps": 360, "checkpoint_freq": 36, "eval_freq": 36,
                          "n_eval_episodes": 1, "progress": False}
    hp = BASELINES / "hyperparams" / "ppo.yml"
    s = train("ppo", hp, "ExoFault-v0-vec-fault-aware", 0, tmp_path / "run",
              plateau=_StopAfter(), **kw)  # type: ignore[arg-type]
    assert s["stopped"] == "plateau" and s["num_timesteps"] < 360
    state = json.loads((tmp_path / "run" / "checkpoint" / "state.json").read_text())
    assert state["stopped"] == "plateau" and state["done"]
    again = train("ppo", hp, "ExoFault-v0-vec-fault-aware", 0, tmp_path / "run", **kw)
    assert again["stopped"] == "plateau" and again["num_timesteps"] == s["num_timesteps"]
    cfg = yaml.safe_load((tmp_path / "run" / "config.yml").read_text())
    features = cfg["ExoFault-v0-vec-fault-aware"]["fault_features"]["params"]
    assert features["observer_lipschitz"] is not None  # the full AFTC set is recorded


@pytest.mark.slow
def test_a_tiny_plan_trains_exports_and_writes_the_recipe(tmp_path: Path) -> None:
    from exo_gym.rl.policy import load_policy

    recipe = Recipe("tiny_pure", "ppo", "ExoFault-v0-vec", "a tiny test recipe")
    runs = plan_runs([recipe], [0, 1], tmp_path / "runs", tmp_path / "agents")
    ledger = run_plan(runs, 720, jobs=1, plateau=None, runs_dir=tmp_path / "runs",
                      agents_dir=tmp_path / "agents", extra=TINY)
    assert all(e["returncode"] == 0 and e["done"] for e in ledger["runs"].values())
    d = tmp_path / "agents" / "tiny_pure"
    for name in ("learning_curves.png", "learning_curves.csv", "README.md",
                 "seed0/agent.json", "seed1/agent.json"):
        assert (d / name).is_file(), name
    import gymnasium as gym

    env = gym.make("ExoFault-v0", scenario="nominal", duration=0.05)
    policy = load_policy(d / "seed1", env)
    assert policy.training_budget["env_steps"] >= 720
    env.close()
    # Again: nothing left to do, the ledger keeps its runs.
    again = run_plan(runs, 720, jobs=1, plateau=None, runs_dir=tmp_path / "runs",
                     agents_dir=tmp_path / "agents", extra=TINY)
    assert set(again["runs"]) == {"tiny_pure/seed0", "tiny_pure/seed1"}


def test_vector_evaluation_runs_each_copys_first_episode() -> None:
    import numpy as np

    from exo_gym.faults import load_suite
    from exo_gym.rl.callbacks import run_episodes, run_episodes_vec
    from exo_gym.rl.vec_env import make_sb3_vec_env
    from exo_gym.rl.wrappers import TuneSuiteEnv, make_agent_env

    suite = load_suite("tune")
    names = ["tune_bias", "tune_bias", "tune_paper"]
    cards = [suite.scenarios[suite.scenario_names.index(n)] for n in names]
    seeds = [100001, 100001, 100002]
    venv = make_sb3_vec_env("ExoFault-v0", 3, seed=None, agent_hz=100, scenario=cards,
                            duration=0.3)

    def still(obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), 7), dtype=np.float32) + 0.05

    rows = run_episodes_vec(still, venv, seeds)
    venv.close()
    assert len(rows) == 3 and rows[0] == rows[1]  # the same episode, the same numbers
    assert all(0.0 < r["episode_time_s"] <= 0.3 + 1e-9 for r in rows)
    env = make_agent_env(TuneSuiteEnv("tune", {"duration": 0.3}), 100)
    single = run_episodes(lambda o: still(o[None])[0], env,
                          list(zip(names, seeds, strict=True)))
    env.close()
    for a, b in zip(rows, single, strict=True):  # the one-env path, up to float32 rewards
        assert a["episode_time_s"] == b["episode_time_s"] and a["fell"] == b["fell"]
        assert a["return"] == pytest.approx(b["return"], rel=1e-3)
    with pytest.raises(ValueError, match="one seed per copy"):
        run_episodes_vec(still, make_sb3_vec_env("ExoFault-v0", 2, duration=0.05), [1])
