"""Learning curves from a run's logs, and the committed agent directory.

:func:`learning_curve` merges the run's Monitor CSVs (one row per training episode) and
its ``eval.csv`` (one row per deterministic evaluation) into one table;
:func:`export_agent` writes ``baselines/agents/<name>/`` (model, normalisation
statistics, exact config, training record, curve CSV and PNG, README) and evaluates the
agent on the leaderboard's ``nominal`` scenario through the benchmark runner.
"""

from __future__ import annotations

import datetime as dt_mod
import json
import platform
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from exo_gym.rl.callbacks import checkpoint_dir
from exo_gym.rl.policy import CONFIG_FILE, MODEL_FILE, OBS_NORM_FILE, TRAINING_FILE

CURVE_COLUMNS: tuple[str, ...] = ("source", "agent_steps", "env_steps", "wall_time_s", "return",
                                  "return_std", "episode_time_s", "fell_fraction", "scenario")


def learning_curve(run_dir: str | Path, env_dt: float) -> pd.DataFrame:
    """Training episodes and evaluations of a run, on common step axes.

    Parameters
    ----------
    run_dir : str or Path
        Run directory (``monitor/*.monitor.csv``, ``eval.csv``).
    env_dt : float
        Env control period (s), to count env steps of training episodes.

    Returns
    -------
    DataFrame
        Columns :data:`CURVE_COLUMNS`; ``source`` is ``"train"`` (one episode; steps at
        its end) or ``"eval"`` (mean over the evaluation episodes).
    """
    run_dir = Path(run_dir)
    frames = []
    files = sorted((run_dir / "monitor").glob("*.monitor.csv"))
    for f in files:
        m = pd.read_csv(f, skiprows=1)
        if m.empty:
            continue
        env_steps = np.rint(m["time"].to_numpy(float) / env_dt).astype(int)
        frames.append(pd.DataFrame({
            "source": "train",
            "agent_steps": m["l"].cumsum().to_numpy() * len(files),
            "env_steps": np.cumsum(env_steps) * len(files),
            "wall_time_s": np.nan, "return": m["r"].to_numpy(float), "return_std": np.nan,
            "episode_time_s": m["time"].to_numpy(float),
            "fell_fraction": m["fell"].astype(str).eq("True").astype(float).to_numpy(),
            "scenario": m["scenario"].astype(str).to_numpy()}))
    ev = run_dir / "eval.csv"
    if ev.is_file():
        e = pd.read_csv(ev)
        frames.append(pd.DataFrame({
            "source": "eval", "agent_steps": e["agent_steps"], "env_steps": e["env_steps"],
            "wall_time_s": e["wall_time_s"], "return": e["mean_return"],
            "return_std": e["std_return"], "episode_time_s": e["mean_episode_time_s"],
            "fell_fraction": e["fell_fraction"], "scenario": "tune-eval"}))
    if not frames:
        return pd.DataFrame(columns=list(CURVE_COLUMNS))
    out = pd.concat(frames, ignore_index=True)
    return out.sort_values(["env_steps", "source"], kind="stable").reset_index(drop=True)[
        list(CURVE_COLUMNS)]


def plot_curve(curve: pd.DataFrame, path: str | Path, title: str) -> None:
    """Episode return and time reached against env steps (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    tr, ev = curve[curve["source"] == "train"], curve[curve["source"] == "eval"]
    for ax, col, label in ((axes[0], "return", "episode return"),
                           (axes[1], "episode_time_s", "episode time reached (s)")):
        if not tr.empty:
            ax.plot(tr["env_steps"], tr[col], ".", alpha=0.25, color="C0",
                    label="training episodes")
            roll = tr[col].rolling(min(20, len(tr)), min_periods=1).mean()
            ax.plot(tr["env_steps"], roll, color="C0", label="training (rolling mean of 20)")
        if not ev.empty:
            ax.plot(ev["env_steps"], ev[col], "o-", color="C3", label="evaluation (deterministic)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("env steps (1 kHz)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def versions() -> dict[str, str]:
    """Versions of the software a run depends on."""
    import gymnasium
    import mujoco
    import stable_baselines3
    import torch

    from exo_gym.benchmark.spec import code_version

    return {"python": platform.python_version(), "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__,
            "mujoco": mujoco.__version__, "numpy": np.__version__, "exo_gym": code_version()}


def evaluate_nominal(agent_dir: str | Path, seed: int = 0,
                     scenario: str = "nominal") -> dict[str, Any]:
    """One benchmark-runner episode of an agent (deterministic) on a leaderboard scenario.

    Returns
    -------
    dict
        ``scenario``, ``seed``, ``return``, ``time_s`` (env time reached), ``fell``,
        ``completed`` (reached the episode end without loss of balance).
    """
    from exo_gym.benchmark.episode import make_env
    from exo_gym.benchmark.runner import rollout
    from exo_gym.rl.policy import load_policy

    env = make_env(scenario)
    try:
        policy = load_policy(Path(agent_dir) / MODEL_FILE, env)
        rec = rollout(policy, env, seed, record_diagnostics=False)
        duration = float(env.unwrapped.duration)
    finally:
        env.close()
    fell = bool(np.asarray(rec.data["fell"])[-1])
    time_s = rec.n_steps * float(rec.meta["dt"])
    return {"scenario": scenario, "seed": seed, "return": float(np.sum(rec.data["reward"])),
            "time_s": round(time_s, 6), "fell": fell,
            "completed": (not fell) and time_s >= duration - 1e-9}


def _history_lines(history: list[str], command: str) -> list[str]:
    """README lines for a run that was continued under other commands (budget changes)."""
    if len(history) <= 1:
        return []
    return ["The run was trained under these commands in turn (each continued the checkpoint "
            "of the one before; only `--n-timesteps` differs):", "",
            *[f"{i + 1}. `{c}`" for i, c in enumerate(history)], ""]


def _readme(name: str, training: dict[str, Any]) -> str:
    b, ev, v = training["budget"], training["evaluation"], training["versions"]
    if b["residual_fraction"] is not None:
        kind = (f"residual on `{b['controller']}` (correction bounded to "
                f"+-{b['residual_fraction']:g} of the torque limits)")
    else:
        kind = "pure (no base controller)"
    nominal = ev.get("nominal", {})
    outcome = ("completed the episode without loss of balance" if nominal.get("completed")
               else f"lost balance at t = {nominal.get('time_s', float('nan')):.3f} s")
    lines = [
        f"# {name}", "",
        f"{training['algo'].upper()} agent for ExoFault-v0, {kind}, acting at "
        f"{b['agent_hz']:g} Hz over the {1.0 / b['env_dt']:g} Hz env (each action held for "
        f"{b['hold_k']} env steps). Trained on the `tune` suite's scenarios and seeds only.", "",
        "## Command", "", "```", training["command"], "```", "",
        "Rerunning it continues the run from its last checkpoint; once the budget is spent it "
        "only re-exports this directory.", "",
        *_history_lines(training.get("history", []), training["command"]),
        "## Budget", "",
        f"* agent steps: {b['agent_steps']}", f"* env steps (1 kHz): {b['env_steps']}",
        f"* wall time: {b['wall_time_s']:.0f} s ({b['wall_time_s'] / 60:.1f} min; 2 shared CPU "
        "cores, 1 torch thread, training evaluations included)",
        f"* date: {training['date']}", f"* seed: {training['seed']}", "",
        "## Evaluation", "",
        f"* `nominal` (leaderboard scenario), seed {nominal.get('seed')}, benchmark runner: "
        f"return {nominal.get('return', float('nan')):.1f}; {outcome}.",
        f"* last training evaluation ({ev['tune_eval']['n_episodes']} fixed tune episodes): mean "
        f"return {ev['tune_eval']['mean_return']:.1f}, mean time reached "
        f"{ev['tune_eval']['mean_episode_time_s']:.2f} s, fell fraction "
        f"{ev['tune_eval']['fell_fraction']:.2f}.", "",
        "Leaderboard use: policy `sb3:baselines/agents/" + name + "/model.zip`.", "",
        "## Files", "",
        "* `model.zip`: SB3 model; `obs_norm.json`: observation normalisation statistics",
        "* `config.yml`: the exact hyperparameter entry; `training.json`: this record as data",
        "* `learning_curve.csv`, `learning_curve.png`: from the run's Monitor and eval logs", "",
        "## Versions", "", *[f"* {k}: {val}" for k, val in v.items()], "",
    ]
    return "\n".join(lines)


def export_agent(run_dir: str | Path, agent_dir: str | Path, summary: dict[str, Any],
                 command: str, env_dt: float) -> dict[str, Any]:
    """Write the agent directory from a finished run; return its training record.

    Parameters
    ----------
    run_dir : str or Path
        A run whose checkpoint is final.
    agent_dir : str or Path
        Destination (created; its files are replaced).
    summary : dict
        :func:`exo_gym.rl.training.train`'s return value.
    command : str
        The command that reproduces the run.
    env_dt : float
        Env control period (s).
    """
    import yaml

    run_dir, agent_dir = Path(run_dir), Path(agent_dir)
    ckpt = checkpoint_dir(run_dir)
    if ckpt is None:
        raise ValueError(f"run {str(run_dir)!r} has no checkpoint to export")
    agent_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(ckpt / "model.zip", agent_dir / MODEL_FILE)
    norm = agent_dir / OBS_NORM_FILE
    if (ckpt / OBS_NORM_FILE).is_file():
        shutil.copyfile(ckpt / OBS_NORM_FILE, norm)
    elif norm.exists():
        norm.unlink()
    shutil.copyfile(run_dir / "config.yml", agent_dir / CONFIG_FILE)
    cfg = yaml.safe_load((run_dir / "config.yml").read_text(encoding="utf-8"))[summary["key"]]
    residual = cfg.get("residual") or {}
    curve = learning_curve(run_dir, env_dt)
    curve.to_csv(agent_dir / "learning_curve.csv", index=False)
    plot_curve(curve, agent_dir / "learning_curve.png",
               f"{agent_dir.name}: {summary['algo'].upper()}, "
               f"{summary['num_timesteps']} agent steps")
    ev = curve[curve["source"] == "eval"]
    nan = float("nan")
    last = ev.iloc[-1] if not ev.empty else {"return": nan, "episode_time_s": nan,
                                              "fell_fraction": nan}
    training: dict[str, Any] = {
        "algo": summary["algo"], "key": summary["key"], "seed": summary["seed"],
        "command": command, "date": dt_mod.datetime.now(dt_mod.UTC).strftime("%Y-%m-%d"),
        "budget": {"agent_steps": int(summary["num_timesteps"]),
                   "env_steps": int(summary["env_steps"]),
                   "wall_time_s": round(float(summary["wall_time_s"]), 1),
                   "agent_hz": cfg.get("agent_hz") or 1.0 / env_dt, "hold_k": summary["hold_k"],
                   "env_dt": env_dt, "residual_fraction": residual.get("fraction"),
                   "controller": residual.get("controller"), "suite": cfg.get("suite", "tune")},
        "versions": versions(),
        "history": _history(run_dir),
        "evaluation": {"tune_eval": {
            "n_episodes": int(_eval_n(run_dir)),
            "mean_return": float(last["return"]),
            "mean_episode_time_s": float(last["episode_time_s"]),
            "fell_fraction": float(last["fell_fraction"])}},
    }
    (agent_dir / TRAINING_FILE).write_text(json.dumps(training, indent=1) + "\n")
    training["evaluation"]["nominal"] = evaluate_nominal(agent_dir)
    (agent_dir / TRAINING_FILE).write_text(json.dumps(training, indent=1) + "\n")
    (agent_dir / "README.md").write_text(_readme(agent_dir.name, training), encoding="utf-8")
    return training


def _history(run_dir: Path) -> list[str]:
    """Distinct commands that trained or re-exported the run, in order."""
    path = run_dir / "run.json"
    if not path.is_file():
        return []
    commands = json.loads(path.read_text(encoding="utf-8")).get("commands", [])
    return list(dict.fromkeys(str(c) for c in commands))


def _eval_n(run_dir: Path) -> int:
    ev = run_dir / "eval.csv"
    if not ev.is_file():
        return 0
    e = pd.read_csv(ev)
    return int(e["n_episodes"].iloc[-1]) if not e.empty else 0
