"""The Optuna study (exo_gym.rl.study) with a budget of seconds: it runs, resumes from its
storage, and writes a best set that is a valid hyperparameter entry."""

from __future__ import annotations

from pathlib import Path

import optuna
import pytest
import yaml

from exo_gym.rl.config import parse_entry, read_hyperparams
from exo_gym.rl.study import SPACES, run_study

pytest.importorskip("stable_baselines3")

HP = Path(__file__).resolve().parents[1] / "baselines" / "hyperparams" / "ppo.yml"
TINY = {"env_kwargs.duration": 0.05, "n_envs": 9, "n_steps": 4, "batch_size": 12,
        "n_epochs": 1}


def test_tiny_study_runs_resumes_and_writes_an_entry(tmp_path: Path) -> None:
    out = tmp_path / "study" / "ppo.yml"
    kw = {"n_reports": 2, "n_eval_episodes": 1, "fixed": TINY, "storage_dir": tmp_path / "db",
          "progress": False}
    record = run_study("ppo", HP, "ExoFault-v0-vec", out, 2, 720, **kw)
    assert record["trials_complete"] + record["trials_pruned"] == 2
    again = run_study("ppo", HP, "ExoFault-v0-vec", out, 3, 720, **kw)  # resumes: one more
    assert again["trials_complete"] + again["trials_pruned"] == 3
    study = optuna.load_study(study_name="ppo-ExoFault-v0-vec", storage=record["storage"])
    assert len(study.trials) == 3
    for t in study.trials:
        assert set(t.intermediate_values) <= {0, 1} and t.user_attrs["env_steps"] > 0
    data = yaml.safe_load(out.read_text(encoding="utf-8"))
    tuned = data["tuned"]
    assert set(tuned) == set(SPACES["ppo"](optuna.trial.FixedTrial(
        study.best_trial.params)))  # the searched keys only, not the fixed ones
    entry = read_hyperparams(out, "ExoFault-v0-vec-study")
    run = parse_entry("ppo", "ExoFault-v0-vec-study", entry)
    assert run.algo_kwargs["learning_rate"] == tuned["learning_rate"]
    assert run.spec.env_kwargs == {"duration": 10.0}  # the fixed test values stay out
    assert data["study"]["best_trial"] == study.best_trial.number


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="algo"):
        run_study("td3", HP, "ExoFault-v0-vec", tmp_path / "o.yml", 1, 10)
    with pytest.raises(ValueError, match="trial_env_steps"):
        run_study("ppo", HP, "ExoFault-v0-vec", tmp_path / "o.yml", 1, 0)
    with pytest.raises(ValueError, match="no entry"):
        run_study("ppo", HP, "nope", tmp_path / "o.yml", 1, 10, storage_dir=tmp_path)
