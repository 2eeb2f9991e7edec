"""Resumable SB3 training on ``ExoFault-v0`` (the engine behind ``baselines/train.py``).

A run lives in one directory::

    config.yml, run.json     the resolved hyperparameter entry; algo, key, seed, commands
    monitor/<rank>.monitor.csv   one row per training episode (SB3 Monitor)
    eval.csv                 one row per evaluation (deterministic, fixed tune episodes)
    checkpoint/              model.zip, vecnormalize.pkl, replay_buffer.pkl, state.json

Running the same command again continues from ``checkpoint/`` (logs cut back to the
checkpoint's step, so nothing is counted twice) and, once the budget is spent, only
re-exports the agent. A lock file stops two processes sharing a run directory.
"""

from __future__ import annotations

import csv
import fcntl
import json
import os
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from exo_gym.env.config import make_config
from exo_gym.rl.callbacks import Checkpointer, ProgressBar, checkpoint_dir, run_episodes
from exo_gym.rl.config import (
    RunConfig,
    algo_kwargs_to_objects,
    apply_overrides,
    parse_entry,
    read_hyperparams,
)
from exo_gym.rl.plateau import PlateauRule
from exo_gym.rl.types import OFF_POLICY, algorithm_class
from exo_gym.rl.wrappers import DEFAULT_ENV_ID, TuneSuiteEnv, hold_steps, make_agent_env

MAX_BUFFER_BYTES = 1 << 30
"""Replay buffers above this size are not checkpointed (a resume then refills it)."""
MONITOR_KEYS: tuple[str, ...] = ("time", "fell", "scenario")


def resolve_config(algo: str, hyperparams: str | Path, key: str,
                   overrides: Mapping[str, Any] | None = None,
                   n_timesteps: int | None = None,
                   stored_params: Mapping[str, Any] | None = None,
                   stored_features: Mapping[str, Any] | None = None) -> RunConfig:
    """Read, override and validate an entry; fill in a residual agent's controller params.

    The controller's full parameter set is written into the config so the agent is
    rebuilt with exactly that controller later, whatever the shipped defaults become.
    ``stored_params`` (those of the run being resumed) take the place of the shipped
    defaults, so a later change of ``envs/params`` does not change a run midway; the same
    holds for the AFTC set of the fault features (``fault_features``, ``stored_features``).
    """
    entry = apply_overrides(read_hyperparams(hyperparams, key), dict(overrides or {}))
    if n_timesteps is not None:
        entry["n_timesteps"] = int(n_timesteps)
    run = parse_entry(algo, key, entry)
    spec = run.spec
    if spec.residual_fraction is not None:
        from exo_gym import controllers
        from exo_gym.controllers.params import resolve

        cls = controllers.controller_class(spec.controller)
        if spec.controller_params is None and stored_params is not None:
            params = cls.Params.from_mapping(dict(stored_params))
        else:
            params = resolve(cls.Params, spec.controller, spec.controller_params or {}, True)
        run = replace(run, spec=replace(spec, controller_params=params.to_dict()))
    if run.spec.fault_features is not None:
        from exo_gym.rl.features import resolve_params

        given = run.spec.fault_features
        full = (dict(stored_features) if not given and stored_features is not None
                else resolve_params(given))
        run = replace(run, spec=replace(run.spec, fault_features=full))
    if run.vec_env:
        from exo_gym.faults import load_suite

        m = len(load_suite(spec.suite).scenarios)
        if run.n_envs < m:
            raise ValueError(f"n_envs must be at least the {m} scenarios of the training suite "
                             f"on the vector env (vec_env: one scenario per copy), got "
                             f"{run.n_envs}")
    return run


def eval_episodes(suite: Any, n: int) -> list[tuple[str, int]]:
    """``n`` fixed (scenario, seed) pairs: scenarios in turn, seeds from the suite's end."""
    names, seeds = suite.scenario_names, suite.seeds
    return [(names[i % len(names)], int(seeds[-1 - (i % len(seeds))])) for i in range(n)]


def _truncate_csv(path: Path, keep: Any, header_lines: int = 0) -> None:
    """Keep the rows of a CSV for which ``keep(row_dict, index)`` is true."""
    if not path.is_file():
        return
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    head, body = lines[:header_lines], lines[header_lines:]
    if not body:
        return
    reader = list(csv.DictReader(body))
    kept = [body[0]] + [body[i + 1] for i, row in enumerate(reader) if keep(row, i)]
    path.write_text("".join(head + kept), encoding="utf-8")


def _cut_logs(run_dir: Path, num_timesteps: int, n_envs: int, k: int) -> None:
    """Drop log rows written after the checkpoint (a resume redoes those steps)."""
    per_env = num_timesteps // n_envs
    for f in sorted((run_dir / "monitor").glob("*.monitor.csv")):
        _truncate_csv(f, _StepBudget(per_env), header_lines=1)
    _truncate_csv(run_dir / "eval.csv", lambda row, i: int(row["agent_steps"]) <= num_timesteps)


class _StepBudget:
    """Row filter: keep Monitor episodes while their cumulative length fits ``steps``."""

    def __init__(self, steps: int) -> None:
        self.left = steps

    def __call__(self, row: dict[str, str], i: int) -> bool:
        self.left -= int(row["l"])
        return self.left >= 0


def _make_env_fn(run: RunConfig, run_dir: Path, rank: int, resume: bool) -> Any:
    def thunk() -> Any:
        from stable_baselines3.common.monitor import Monitor

        env = make_agent_env(TuneSuiteEnv(run.spec.suite, run.spec.env_kwargs),
                             run.spec.agent_hz, run.spec.residual_fraction,
                             run.spec.controller, run.spec.controller_params,
                             run.spec.fault_features)
        path = run_dir / "monitor" / f"{rank}.monitor.csv"
        return Monitor(env, str(path), info_keywords=MONITOR_KEYS,
                       override_existing=not (resume and path.is_file()))
    return thunk


def _make_vec_env(run: RunConfig, run_dir: Path, seed: int, resume: bool) -> Any:
    """The batched training env (``vec_env: true``): :func:`make_sb3_vec_env` over the
    suite (one scenario per copy, episode seeds drawn from the suite), monitored into
    ``monitor/0.monitor.csv`` (appended to on a resume)."""
    from stable_baselines3.common.monitor import ResultsWriter
    from stable_baselines3.common.vec_env import VecMonitor

    from exo_gym.rl.vec_env import make_sb3_vec_env

    s = run.spec
    env = make_sb3_vec_env(DEFAULT_ENV_ID, run.n_envs, seed=seed, agent_hz=s.agent_hz,
                           residual=s.residual_fraction, controller=s.controller,
                           controller_params=s.controller_params, info_keys=MONITOR_KEYS,
                           suite=s.suite, fault_features=s.fault_features, **s.env_kwargs)
    mon = VecMonitor(env, None, info_keywords=MONITOR_KEYS)
    path = run_dir / "monitor" / "0.monitor.csv"
    mon.results_writer = ResultsWriter(str(path), header={"t_start": mon.t_start,
                                                          "env_id": DEFAULT_ENV_ID},
                                       extra_keys=MONITOR_KEYS,
                                       override_existing=not (resume and path.is_file()))
    return mon


def _acquire_lock(run_dir: Path) -> Any:
    fh = (run_dir / ".lock").open("w")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        raise RuntimeError(f"run directory {str(run_dir)!r} is in use by another process") from None
    fh.write(str(os.getpid()))
    fh.flush()
    return fh


def _check_same(run_dir: Path, run: RunConfig, algo: str, seed: int) -> None:
    """A resumed run must have the stored algorithm, seed and config (budget may grow)."""
    stored = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    cfg = yaml.safe_load((run_dir / "config.yml").read_text(encoding="utf-8"))
    mine = run.to_yaml_dict()
    for d in (cfg, mine):
        d[run.key].pop("n_timesteps", None)
    if stored["algo"] != algo or stored["seed"] != seed or stored["key"] != run.key or cfg != mine:
        raise ValueError(f"run directory {str(run_dir)!r} holds a different run "
                         f"({stored['algo']}, key {stored['key']!r}, seed {stored['seed']}); "
                         "use another --run-dir or remove it")


def train(algo: str, hyperparams: str | Path, key: str, seed: int, run_dir: str | Path, *,
          overrides: Mapping[str, Any] | None = None, n_timesteps: int | None = None,
          checkpoint_freq: int = 10_000, eval_freq: int = 10_000, n_eval_episodes: int = 2,
          progress: bool = True, command: str = "",
          plateau: PlateauRule | None = None) -> dict[str, Any]:
    """Train (or continue training) one agent; return the run's summary.

    Parameters
    ----------
    algo : str
        ``"ppo"``, ``"sac"`` or ``"td3"``.
    hyperparams : str or Path
        Zoo-style YAML file.
    key : str
        Entry of the file (the env id, or a variant such as ``ExoFault-v0-residual``).
    seed : int
        Seeds the model, the networks and the domain randomisation.
    run_dir : str or Path
        Run directory; an existing checkpoint there is continued.
    overrides : mapping, optional
        Dotted-key overrides of the entry (``{"env_kwargs.duration": 0.5}``).
    n_timesteps : int, optional
        Budget in agent steps (overrides the entry's).
    checkpoint_freq, eval_freq : int
        Agent steps between checkpoints / evaluations (``eval_freq`` 0: none).
    n_eval_episodes : int
        Episodes per evaluation (fixed tune scenarios and seeds).
    progress : bool
        Show a tqdm progress bar.
    command : str
        The command line, recorded in ``run.json``.
    plateau : PlateauRule, optional
        Stop before the budget once the evaluation curve has plateaued
        (:mod:`exo_gym.rl.plateau`; needs evaluations). A run stopped so is done: running
        it again only re-exports it.

    Returns
    -------
    dict
        ``run_dir``, ``num_timesteps`` (agent steps), ``env_steps``, ``wall_time_s``,
        ``done``, ``stopped`` (``"budget"`` or ``"plateau"``), ``hold_k``, ``algo``,
        ``key``, ``seed``.
    """
    import torch

    torch.set_num_threads(1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    run_dir = Path(run_dir)
    run = resolve_config(algo, hyperparams, key, overrides, n_timesteps,
                         *_stored_params(run_dir, key))
    run_dir.mkdir(parents=True, exist_ok=True)
    lock = _acquire_lock(run_dir)
    try:
        ckpt = checkpoint_dir(run_dir)
        resume = ckpt is not None
        if resume:
            _check_same(run_dir, run, algo, seed)
        state = json.loads((ckpt / "state.json").read_text()) if ckpt is not None else {}
        done_steps = int(state.get("num_timesteps", 0))
        _record_run(run_dir, run, algo, seed, resume, command)
        k = hold_steps(make_config(**run.spec.env_kwargs).dt, run.spec.agent_hz)
        if resume:  # on the vector env one Monitor file holds every copy's episodes
            _cut_logs(run_dir, done_steps, 1 if run.vec_env else run.n_envs, k)
        summary = {"run_dir": str(run_dir), "algo": algo, "key": run.key, "seed": seed,
                   "hold_k": k, "n_timesteps": run.n_timesteps}
        if state.get("done") and (done_steps >= run.n_timesteps or state.get("stopped")):
            return {**summary, "num_timesteps": done_steps, "done": True,
                    "stopped": str(state.get("stopped", "budget")),
                    "env_steps": int(state["env_steps"]),
                    "wall_time_s": float(state["wall_time_s"])}
        venv = _training_env(run, run_dir, seed, ckpt)
        model = _model(algo, run, venv, seed, ckpt, done_steps)
        save_buffer = algo in OFF_POLICY and _buffer_bytes(model) <= MAX_BUFFER_BYTES
        evaluate, close_eval = _evaluator(run, n_eval_episodes)
        ckpt_cb = Checkpointer(run_dir, checkpoint_freq, eval_freq if n_eval_episodes else 0,
                               evaluate if n_eval_episodes else None, save_buffer,
                               float(state.get("wall_time_s", 0.0)), k,
                               int(state.get("env_steps", 0)),
                               plateau if n_eval_episodes and eval_freq else None)
        callbacks: list[Any] = [ckpt_cb]
        if progress:
            callbacks.append(ProgressBar(run.n_timesteps, model.num_timesteps))
        remaining = run.n_timesteps - model.num_timesteps
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=callbacks, reset_num_timesteps=False,
                        progress_bar=False)
        if (n_eval_episodes and ckpt_cb.stopped is None
                and ckpt_cb.last_eval != model.num_timesteps):
            ckpt_cb.eval_now()
        ckpt_cb.save(done=True)
        venv.close()
        close_eval()
        return {**summary, "num_timesteps": int(model.num_timesteps), "done": True,
                "stopped": ckpt_cb.stopped or "budget",
                "env_steps": ckpt_cb.env_steps, "wall_time_s": ckpt_cb.wall_time()}
    finally:
        lock.close()


def _evaluator(run: RunConfig, n: int) -> tuple[Any, Any]:
    """``(evaluate(model) -> per-episode dicts, close())`` on ``n`` fixed tune episodes
    (:func:`eval_episodes`), deterministic.

    A run on the vector env evaluates on it too: one copy per episode, all at once
    (:func:`~exo_gym.rl.callbacks.run_episodes_vec`, the network given every copy's
    observation in one batch); a run on single envs, episode by episode on one env."""
    from exo_gym.faults import load_suite

    s = run.spec
    suite = load_suite(s.suite)
    episodes = eval_episodes(suite, max(n, 1))

    def policy(m: Any) -> Any:
        vn = m.get_vec_normalize_env()

        def predict(obs: np.ndarray) -> np.ndarray:
            x = vn.normalize_obs(obs) if vn is not None else obs
            return m.predict(x, deterministic=True)[0]
        return predict

    if run.vec_env and n:
        from exo_gym.rl.callbacks import run_episodes_vec
        from exo_gym.rl.vec_env import make_sb3_vec_env

        cards = [suite.scenarios[suite.scenario_names.index(name)] for name, _ in episodes]
        venv = make_sb3_vec_env(DEFAULT_ENV_ID, len(episodes), seed=None, agent_hz=s.agent_hz,
                                residual=s.residual_fraction, controller=s.controller,
                                controller_params=s.controller_params,
                                fault_features=s.fault_features, scenario=cards,
                                **s.env_kwargs)
        seeds = [seed for _, seed in episodes]
        return (lambda m: run_episodes_vec(policy(m), venv, seeds)), venv.close
    env = make_agent_env(TuneSuiteEnv(s.suite, s.env_kwargs), s.agent_hz, s.residual_fraction,
                         s.controller, s.controller_params, s.fault_features)
    return (lambda m: run_episodes(policy(m), env, episodes)), env.close


def _record_run(run_dir: Path, run: Any, algo: str, seed: int, resume: bool,
                command: str) -> None:
    """Write the run's ``config.yml``, append the command and code version to its
    ``run.json``, and make its ``monitor`` directory."""
    with (run_dir / "config.yml").open("w", encoding="utf-8") as fh:
        yaml.safe_dump(run.to_yaml_dict(), fh, sort_keys=False, default_flow_style=None)
    run_info: dict[str, Any] = (json.loads((run_dir / "run.json").read_text()) if resume else
                                {"algo": algo, "key": run.key, "seed": seed, "commands": []})
    run_info["commands"].append(command)
    from exo_gym.benchmark.spec import code_version

    run_info.setdefault("code_versions", []).append(code_version())
    (run_dir / "run.json").write_text(json.dumps(run_info, indent=1) + "\n")
    (run_dir / "monitor").mkdir(exist_ok=True)


def _training_env(run: Any, run_dir: Path, seed: int, ckpt: Path | None) -> Any:
    """The training vector env (SB3's), normalised as the entry says; a checkpoint's
    normalisation statistics are continued."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    resume = ckpt is not None
    venv: Any = (_make_vec_env(run, run_dir, seed, resume) if run.vec_env else
                 DummyVecEnv([_make_env_fn(run, run_dir, i, resume)
                              for i in range(run.n_envs)]))
    if run.spec.normalize:
        norm = dict(run.spec.normalize)
        norm.setdefault("gamma", float(run.algo_kwargs.get("gamma", 0.99)))
        if ckpt is not None and (ckpt / "vecnormalize.pkl").is_file():
            venv = VecNormalize.load(str(ckpt / "vecnormalize.pkl"), venv)
            venv.training = True
        else:
            venv = VecNormalize(venv, **norm)
    return venv


def _model(algo: str, run: Any, venv: Any, seed: int, ckpt: Path | None,
           done_steps: int) -> Any:
    """A new model, or the checkpoint's (with its replay buffer) continued."""
    cls = algorithm_class(algo)
    if ckpt is None:
        kwargs = algo_kwargs_to_objects(run.algo_kwargs, n_actions=7)
        return cls(run.policy, venv, seed=seed, device="cpu", verbose=0, **kwargs)
    model = cls.load(str(ckpt / "model.zip"), env=venv, device="cpu")
    if (ckpt / "replay_buffer.pkl").is_file():
        model.load_replay_buffer(str(ckpt / "replay_buffer.pkl"))
    # The continuation is a function of (seed, checkpoint step) alone.
    model.set_random_seed(seed + done_steps)
    return model


def _stored_params(run_dir: Path, key: str) -> tuple[dict[str, Any] | None,
                                                     dict[str, Any] | None]:
    """The residual controller's and the fault features' parameters recorded by an
    existing run (None where there are none)."""
    path = run_dir / "config.yml"
    if checkpoint_dir(run_dir) is None or not path.is_file():
        return None, None
    entry = (yaml.safe_load(path.read_text(encoding="utf-8")) or {}).get(key) or {}
    params = (entry.get("residual") or {}).get("params")
    features = (entry.get("fault_features") or {}).get("params")
    return (dict(params) if params is not None else None,
            dict(features) if features is not None else None)


def _buffer_bytes(model: Any) -> int:
    buf = getattr(model, "replay_buffer", None)
    if buf is None:
        return 0
    return int(sum(getattr(buf, n).nbytes for n in ("observations", "next_observations",
                                                     "actions", "rewards", "dones")
                   if getattr(buf, n, None) is not None))
