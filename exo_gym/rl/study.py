"""A small Optuna study of PPO's (and SAC's) hyperparameters on the vector env.

What is searched (:data:`SPACES`), stated once:

* PPO (18 copies): ``learning_rate`` log-uniform [1e-5, 1e-3]; ``n_steps`` per copy
  {57, 114, 228}; ``batch_size`` {114, 342, 1026} (each divides every rollout size
  18 x n_steps); ``n_epochs`` {5, 10, 20}; ``gamma`` {0.98, 0.99, 0.995}; ``gae_lambda``
  uniform [0.9, 0.99]; ``clip_range`` {0.1, 0.2, 0.3}; ``ent_coef`` log-uniform
  [1e-7, 1e-2]; ``policy_kwargs.log_std_init`` uniform [-2, 0]; the width of both
  two-layer networks {64, 128, 256}.
* SAC: ``learning_rate`` log-uniform [1e-4, 1e-3]; ``batch_size`` {256, 512}; ``tau``
  {0.005, 0.01, 0.02}; ``gamma`` {0.98, 0.99, 0.995}; ``gradient_steps`` per vector step
  {1, 2, 4}; ``learning_starts`` {1000, 10000}; network width {128, 256, 400}.

Everything else is the base entry's (``--key``, default ``ExoFault-v0-vec``). A trial
trains its set for a fixed budget (``trial_env_steps``, env steps) in ``n_reports``
equal segments; after each the agent is evaluated (deterministic, the same fixed tune
episodes for every trial: one per scenario) and the mean return is reported to Optuna.
The objective is the last evaluation's mean return (maximised). The pruner is Optuna's
median rule (a trial whose report falls below the median of earlier trials at the same
segment stops, after 3 complete trials and from the second segment on); the sampler is
TPE, seeded. The storage is an RDB (SQLite file): the study resumes where it stopped,
and a trial killed mid-way is failed by the heartbeat and retried once.

The best set is written to ``baselines/hyperparams/study/<algo>.yml``: the study's record
(``study``), the tuned values as dotted keys (``tuned``, applied over every recipe of the
algorithm by :mod:`exo_gym.rl.plan`) and the whole entry ``<key>-study`` (a hyperparameter
entry like any other: ``baselines/train.py --hyperparams ... --key <key>-study``).
"""

from __future__ import annotations

import datetime as dt_mod
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

from exo_gym.rl.config import apply_overrides, read_hyperparams

Suggest = Callable[[Any], dict[str, Any]]


def _ppo(trial: Any) -> dict[str, Any]:
    width = trial.suggest_categorical("net_width", [64, 128, 256])
    return {"learning_rate": trial.suggest_float("learning_rate", 1e-5, 1e-3, log=True),
            "n_steps": trial.suggest_categorical("n_steps", [57, 114, 228]),
            "batch_size": trial.suggest_categorical("batch_size", [114, 342, 1026]),
            "n_epochs": trial.suggest_categorical("n_epochs", [5, 10, 20]),
            "gamma": trial.suggest_categorical("gamma", [0.98, 0.99, 0.995]),
            "gae_lambda": trial.suggest_float("gae_lambda", 0.9, 0.99),
            "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
            "ent_coef": trial.suggest_float("ent_coef", 1e-7, 1e-2, log=True),
            "policy_kwargs.log_std_init": trial.suggest_float("log_std_init", -2.0, 0.0),
            "policy_kwargs.net_arch": {"pi": [width, width], "vf": [width, width]}}


def _sac(trial: Any) -> dict[str, Any]:
    width = trial.suggest_categorical("net_width", [128, 256, 400])
    return {"learning_rate": trial.suggest_float("learning_rate", 1e-4, 1e-3, log=True),
            "batch_size": trial.suggest_categorical("batch_size", [256, 512]),
            "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
            "gamma": trial.suggest_categorical("gamma", [0.98, 0.99, 0.995]),
            "gradient_steps": trial.suggest_categorical("gradient_steps", [1, 2, 4]),
            "learning_starts": trial.suggest_categorical("learning_starts", [1000, 10000]),
            "policy_kwargs.net_arch": [width, width]}


SPACES: dict[str, Suggest] = {"ppo": _ppo, "sac": _sac}
"""Search space per algorithm: trial -> dotted overrides of the base entry."""


def _objective(algo: str, hyperparams: Path, key: str, work: Path, trial_env_steps: int,
               n_reports: int, n_eval_episodes: int, fixed: Mapping[str, Any],
               seed: int) -> Callable[[Any], float]:
    import optuna

    from exo_gym.env.config import make_config
    from exo_gym.rl.training import resolve_config, train
    from exo_gym.rl.wrappers import hold_steps

    def objective(trial: Any) -> float:
        searched = SPACES[algo](trial)
        overrides = {**searched, **dict(fixed)}
        run = resolve_config(algo, hyperparams, key, overrides)
        k = hold_steps(make_config(**run.spec.env_kwargs).dt, run.spec.agent_hz)
        total = max(1, trial_env_steps // k)
        segment = max(1, total // n_reports)
        run_dir = work / f"trial{trial.number}"
        trial.set_user_attr("overrides", json.loads(json.dumps(searched)))
        value = float("nan")
        for i in range(n_reports):
            summary = train(algo, hyperparams, key, seed, run_dir, overrides=overrides,
                            n_timesteps=segment * (i + 1), checkpoint_freq=segment,
                            eval_freq=segment, n_eval_episodes=n_eval_episodes,
                            progress=False, command=f"study trial {trial.number}")
            import pandas as pd

            value = float(pd.read_csv(run_dir / "eval.csv")["mean_return"].iloc[-1])
            trial.report(value, i)
            trial.set_user_attr("env_steps", int(summary["env_steps"]))
            if trial.should_prune():
                raise optuna.TrialPruned()
        return value

    return objective


def run_study(algo: str, hyperparams: str | Path, key: str, out: str | Path, n_trials: int,
              trial_env_steps: int, *, n_reports: int = 4, n_eval_episodes: int = 9,
              fixed: Mapping[str, Any] | None = None, seed: int = 0,
              storage_dir: str | Path | None = None, progress: bool = True) -> dict[str, Any]:
    """Run (or resume) the study until it holds ``n_trials`` finished trials.

    Parameters
    ----------
    algo : str
        ``"ppo"`` or ``"sac"`` (:data:`SPACES`).
    hyperparams : str or Path
        Hyperparameter file of the base entry.
    key : str
        Base entry (e.g. ``ExoFault-v0-vec``).
    out : str or Path
        File the best set is written to (``baselines/hyperparams/study/<algo>.yml``).
    n_trials : int
        Finished (complete or pruned) trials the study should hold (>= 1).
    trial_env_steps : int
        Budget of every trial in env steps (>= 1).
    n_reports : int
        Evaluations (and pruning decisions) per trial (>= 1).
    n_eval_episodes : int
        Episodes per evaluation (>= 1; fixed tune episodes, the same for every trial).
    fixed : mapping, optional
        Dotted overrides applied over every trial's set (win over the space).
    seed : int
        Seeds the sampler and every trial's training.
    storage_dir : str or Path, optional
        Where ``<algo>-<key>.db`` and the trials' run directories live (default:
        ``baselines/runs/study``).
    progress : bool
        Optuna's progress bar.

    Returns
    -------
    dict
        The record written under ``study`` in ``out``.
    """
    import optuna
    from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

    if algo not in SPACES:
        raise ValueError(f"algo must be one of {', '.join(SPACES)}, got {algo!r}")
    for name, v in (("n_trials", n_trials), ("trial_env_steps", trial_env_steps),
                    ("n_reports", n_reports), ("n_eval_episodes", n_eval_episodes)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be an int >= 1, got {v!r}")
    hyperparams = Path(hyperparams)
    base = read_hyperparams(hyperparams, key)  # fails early on a bad file or key
    root = Path(storage_dir) if storage_dir is not None else (
        Path(__file__).resolve().parents[2] / "baselines" / "runs" / "study")
    root.mkdir(parents=True, exist_ok=True)
    name = f"{algo}-{key}"
    storage = RDBStorage(f"sqlite:///{(root / f'{name}.db').resolve()}", heartbeat_interval=60,
                         grace_period=180,
                         heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(
                             max_retry=1))
    study = optuna.create_study(
        study_name=name, storage=storage, direction="maximize", load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=seed, n_startup_trials=5),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=3, n_warmup_steps=1))
    finished = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    done = len(study.get_trials(deepcopy=False, states=finished))
    if done < n_trials:
        objective = _objective(algo, hyperparams, key, root / name, trial_env_steps, n_reports,
                               n_eval_episodes, dict(fixed or {}), seed)
        study.optimize(objective, n_trials=n_trials - done, gc_after_trial=True,
                       show_progress_bar=progress, catch=(ValueError, RuntimeError))
    return write_best(study, algo, key, base, Path(out), trial_env_steps, n_reports,
                      n_eval_episodes, storage.url, dict(fixed or {}))


def write_best(study: Any, algo: str, key: str, base: Mapping[str, Any], out: Path,
               trial_env_steps: int, n_reports: int, n_eval_episodes: int,
               storage: str, fixed: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Write the study's best set to ``out`` (module docstring) and return its record."""
    import optuna

    states = [t.state for t in study.get_trials(deepcopy=False)]
    complete = states.count(optuna.trial.TrialState.COMPLETE)
    if not complete:
        raise RuntimeError(f"study {study.study_name!r} has no complete trial yet")
    best = study.best_trial
    tuned = dict(best.user_attrs["overrides"])
    record = {"study_name": study.study_name, "storage": storage, "algo": algo, "base_key": key,
              "trials_complete": complete,
              "trials_pruned": states.count(optuna.trial.TrialState.PRUNED),
              "trials_failed": states.count(optuna.trial.TrialState.FAIL),
              "best_trial": best.number, "best_value": float(best.value),
              "objective": f"mean return of the last of {n_reports} evaluations "
                           f"({n_eval_episodes} fixed tune episodes), maximised",
              "trial_env_steps": trial_env_steps,
              "fixed": json.loads(json.dumps(dict(fixed or {}))),
              "sampler": "TPE (seeded, 5 random startup trials)",
              "pruner": "median (3 startup trials, from the second report)",
              "date": dt_mod.datetime.now(dt_mod.UTC).strftime("%Y-%m-%d")}
    entry = apply_overrides(base, tuned)
    out.parent.mkdir(parents=True, exist_ok=True)
    head = (f"# Best set of the Optuna study {study.study_name} (exo_gym/rl/study.py): `tuned`\n"
            f"# holds the searched values, applied over every {algo.upper()} recipe of the\n"
            f"# programme (exo_gym/rl/plan.py); `{key}-study` is the whole entry.\n")
    body = yaml.safe_dump({"study": record, "tuned": tuned, f"{key}-study": entry},
                          sort_keys=False, default_flow_style=None)
    out.write_text(head + body, encoding="utf-8")
    return record
