"""Learning curves from a run's logs, and the committed agent directory.

:func:`learning_curve` merges the run's Monitor CSVs (one row per training episode) and
its ``eval.csv`` (one row per deterministic evaluation) into one table;
:func:`export_agent` writes ``baselines/agents/<name>/`` (model, normalisation
statistics, exact config, training record, curve CSV and PNG, README) and evaluates the
agent on the leaderboard's ``nominal`` scenario through the benchmark runner. The agent
directory is pickle-free (:mod:`exo_gym.rl.agent_format`); the run's own checkpoint
stays an SB3 zip, for resuming.

``python -m exo_gym.rl.export PATH`` converts an SB3 ``model.zip`` (or an agent directory
holding one) to the pickle-free format beside it and checks that both give the same
actions, bit for bit; it unpickles the zip, so run it only on a file you trust.
"""

from __future__ import annotations

import datetime as dt_mod
import json
import platform
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from exo_gym.rl.agent_format import AGENT_FILE, WEIGHTS_FILE, export_network, load_network
from exo_gym.rl.callbacks import checkpoint_dir
from exo_gym.rl.policy import CONFIG_FILE, MODEL_FILE, OBS_NORM_FILE, TRAINING_FILE
from exo_gym.rl.types import algorithm_class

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
        policy = load_policy(Path(agent_dir), env)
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
        "Leaderboard use: policy `sb3:baselines/agents/" + name + "`.", "",
        "## Files", "",
        f"* `{WEIGHTS_FILE}`: the policy network's weights (torch state dict); `{AGENT_FILE}`: "
        "how to rebuild the network; `obs_norm.json`: observation normalisation statistics "
        "(nothing is unpickled on loading)",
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
    # The run's own checkpoint (written by this training) is unpickled to export it.
    model = algorithm_class(summary["algo"]).load(str(ckpt / MODEL_FILE), device="cpu")
    export_network(model, agent_dir, summary["algo"])
    if (agent_dir / MODEL_FILE).exists():
        (agent_dir / MODEL_FILE).unlink()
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
                   "stopped": str(summary.get("stopped", "budget")),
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


def check_same_actions(model: Any, network: Any, n_obs: int = 512, seed: int = 0) -> int:
    """Compare an SB3 model and its pickle-free network on random observations.

    The observations are drawn as the network sees them (normalised, so within about
    +-10): standard normal times 3, and a tenth of them at +-10.

    Returns
    -------
    int
        The number of observations compared.

    Raises
    ------
    ValueError
        At the first observation whose deterministic actions differ in any bit.
    """
    rng = np.random.default_rng(seed)
    shape = tuple(model.observation_space.shape)
    obs = 3.0 * rng.standard_normal((n_obs, *shape))
    obs[: n_obs // 10] = 10.0 * np.sign(obs[: n_obs // 10])
    for i, o in enumerate(obs):
        a, _ = model.predict(o, deterministic=True)
        b, _ = network.predict(o, deterministic=True)
        if a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
            raise ValueError(f"observation {i}: the exported network's action {b} differs from "
                             f"the SB3 model's {a}")
    return n_obs


def convert(path: str | Path, out: str | Path | None = None, n_obs: int = 512) -> Path:
    """Convert an SB3 zip to the pickle-free format and check its actions.

    Parameters
    ----------
    path : str or Path
        An SB3 ``.zip`` or an agent directory holding ``model.zip`` (its
        ``training.json`` names the algorithm; a zip alone is tried as PPO, SAC, TD3).
    out : str or Path, optional
        Directory for ``policy.pt`` and ``agent.json`` (default: the zip's directory).
    n_obs : int
        Observations of :func:`check_same_actions`.

    Returns
    -------
    Path
        The ``agent.json`` written.
    """
    import torch

    from exo_gym.rl.types import ALGORITHMS

    torch.set_num_threads(1)
    p = Path(path)
    zip_path = p / MODEL_FILE if p.is_dir() else p
    if not zip_path.is_file() or zip_path.suffix != ".zip":
        raise ValueError(f"path must be an SB3 .zip or a directory holding {MODEL_FILE}, "
                         f"got {str(path)!r}")
    target = Path(out) if out is not None else zip_path.parent
    record = zip_path.parent / TRAINING_FILE
    algos = ([json.loads(record.read_text(encoding="utf-8"))["algo"]] if record.is_file()
             else list(ALGORITHMS))
    model, algo = None, ""
    for algo in algos:
        try:
            model = algorithm_class(algo).load(str(zip_path), device="cpu")
            break
        except Exception:  # another algorithm's zip
            continue
    if model is None:
        raise ValueError(f"{zip_path}: not a {'/'.join(a.upper() for a in algos)} zip")
    # The algorithm whose policy the zip holds (another algorithm's loader may accept it).
    algo = next((a for a in ALGORITHMS
                 if type(model.policy) in algorithm_class(a).policy_aliases.values()), algo)
    written = export_network(model, target, algo)
    check_same_actions(model, load_network(target), n_obs)
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m exo_gym.rl.export PATH [--out DIR] [--remove-zip]``."""
    import argparse

    p = argparse.ArgumentParser(
        prog="python -m exo_gym.rl.export",
        description="Convert an SB3 model.zip to the pickle-free agent format (policy.pt + "
                    "agent.json) and check the actions are the same bit for bit. The zip is "
                    "unpickled: run this only on a file you trust.")
    p.add_argument("path", help="SB3 .zip, or an agent directory holding model.zip")
    p.add_argument("--out", default=None, help="output directory (default: beside the zip)")
    p.add_argument("--observations", type=int, default=512,
                   help="random observations compared (default 512)")
    p.add_argument("--remove-zip", action="store_true", help="delete the zip once converted")
    args = p.parse_args(argv)
    if args.observations < 1:
        p.error(f"--observations must be >= 1, got {args.observations}")
    try:
        written = convert(args.path, args.out, args.observations)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    src = Path(args.path)
    zip_path = src / MODEL_FILE if src.is_dir() else src
    print(f"{written}: same actions as {zip_path} on {args.observations} observations")
    if args.remove_zip:
        zip_path.unlink()
        print(f"removed {zip_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
