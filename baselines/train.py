"""Train SAC, PPO or TD3 on ExoFault-v0 from the hyperparameter files; resumable.

    python baselines/train.py --algo ppo --key ExoFault-v0-residual --name ppo_residual --seed 0

writes the run to ``baselines/runs/<name>/`` (checkpoints, Monitor CSV, eval CSV; not
committed) and, when the budget is spent, the agent to ``baselines/agents/<name>/``.
Rerunning the same command continues from the last checkpoint (``--no-resume`` starts
over). ``--set key=value`` overrides an entry (dotted keys, YAML values), e.g.
``--set env_kwargs.duration=0.5``. ``--vec-env`` trains on the batched vector env
(:func:`exo_gym.rl.make_sb3_vec_env`, ``n_envs`` copies, one suite scenario each).
"""

from __future__ import annotations

import argparse
import shlex
import shutil
import sys
from pathlib import Path

import yaml

from exo_gym.rl.plateau import PlateauRule

HERE = Path(__file__).resolve().parent


def parse_set(items: list[str]) -> dict[str, object]:
    """``key=value`` strings -> {key: YAML-parsed value}."""
    out: dict[str, object] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set must be key=value, got {item!r}")
        out[key] = yaml.safe_load(value)
    return out


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--algo", required=True, choices=("ppo", "sac", "td3"))
    p.add_argument("--key", default="ExoFault-v0",
                   help="entry of the hyperparameter file (env id or variant)")
    p.add_argument("--hyperparams", default=None,
                   help="YAML file (default baselines/hyperparams/<algo>.yml)")
    p.add_argument("--name", default=None, help="agent name (default <algo>_<key>)")
    p.add_argument("--seed", type=int, default=0, help="seeds model, networks and randomisation")
    p.add_argument("--n-timesteps", type=int, default=None, help="budget in agent steps")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an entry value (dotted keys)")
    p.add_argument("--vec-env", action="store_true",
                   help="train on the batched vector env (make_sb3_vec_env; one suite "
                        "scenario per copy, so n_envs >= the suite's scenarios); the same as "
                        "--set vec_env=true")
    p.add_argument("--run-dir", default=None, help="default baselines/runs/<name>")
    p.add_argument("--agent-dir", default=None, help="default baselines/agents/<name>")
    p.add_argument("--checkpoint-freq", type=int, default=10_000, help="agent steps")
    p.add_argument("--eval-freq", type=int, default=10_000, help="agent steps (0: none)")
    p.add_argument("--eval-episodes", type=int, default=2)
    p.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                   help="continue an existing run (default); --no-resume starts over")
    p.add_argument("--plateau", action="store_true",
                   help="stop before the budget once the evaluation curve has plateaued "
                        "(exo_gym.rl.plateau; the three options below)")
    p.add_argument("--plateau-window", type=int, default=PlateauRule.window,
                   help="evaluations without a new best (default %(default)s)")
    p.add_argument("--plateau-tolerance", type=float, default=PlateauRule.tolerance,
                   help="share of the curve's range a new best must exceed (default "
                        "%(default)s)")
    p.add_argument("--plateau-min-env-steps", type=int, default=PlateauRule.min_env_steps,
                   help="env steps before which a run never stops (default %(default)s)")
    p.add_argument("--no-export", action="store_true", help="do not write the agent directory")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args = build_parser().parse_args(argv)
    from exo_gym.env.config import make_config
    from exo_gym.rl.export import export_agent
    from exo_gym.rl.training import resolve_config, train

    hyperparams = Path(args.hyperparams or HERE / "hyperparams" / f"{args.algo}.yml")
    name = args.name or f"{args.algo}_{args.key}".replace("/", "_")
    run_dir = Path(args.run_dir or HERE / "runs" / name)
    agent_dir = Path(args.agent_dir or HERE / "agents" / name)
    argv_used = sys.argv[1:] if argv is None else argv
    command = "python baselines/train.py " + " ".join(shlex.quote(a) for a in argv_used)
    overrides = parse_set(args.set)
    if args.vec_env:
        overrides["vec_env"] = True
    plateau = (PlateauRule(args.plateau_window, args.plateau_tolerance,
                           args.plateau_min_env_steps) if args.plateau else None)
    if not args.resume and run_dir.exists():
        shutil.rmtree(run_dir)
    summary = train(args.algo, hyperparams, args.key, args.seed, run_dir, overrides=overrides,
                    n_timesteps=args.n_timesteps, checkpoint_freq=args.checkpoint_freq,
                    eval_freq=args.eval_freq, n_eval_episodes=args.eval_episodes,
                    progress=not args.no_progress, command=command, plateau=plateau)
    print(f"{name}: {summary['num_timesteps']} agent steps ({summary['env_steps']} env steps, "
          f"stopped by {summary['stopped']}), {summary['wall_time_s']:.0f} s of training wall "
          f"time, run in {run_dir}")
    if not args.no_export:
        run = resolve_config(args.algo, hyperparams, args.key, overrides, args.n_timesteps)
        env_dt = make_config(**run.spec.env_kwargs).dt
        record = export_agent(run_dir, agent_dir, summary, command, env_dt)
        nominal = record["evaluation"]["nominal"]
        outcome = "completed" if nominal["completed"] else f"fell at {nominal['time_s']:.3f} s"
        print(f"agent written to {agent_dir}; nominal seed 0: return {nominal['return']:.1f}, "
              f"{outcome}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
