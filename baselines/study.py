"""Optuna study of PPO's or SAC's hyperparameters on the vector env (resumable).

    python baselines/study.py --algo ppo --trials 20 --trial-env-steps 300000

runs (or resumes) the study of ``exo_gym.rl.study`` (search space, objective, pruner and
sampler are stated there) with its SQLite storage in ``baselines/runs/study/`` and writes
the best set to ``baselines/hyperparams/study/<algo>.yml``, which the training programme
(``make rl``) applies over every recipe of that algorithm. ``--set key=value`` fixes a
value for every trial (dotted keys, YAML values).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from train import parse_set  # noqa: E402  (baselines/ is not a package)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--algo", required=True, choices=("ppo", "sac"))
    p.add_argument("--key", default="ExoFault-v0-vec", help="base entry (default %(default)s)")
    p.add_argument("--hyperparams", default=None,
                   help="YAML file (default baselines/hyperparams/<algo>.yml)")
    p.add_argument("--trials", type=int, default=20,
                   help="finished trials the study should hold (default %(default)s)")
    p.add_argument("--trial-env-steps", type=int, default=300_000,
                   help="budget of every trial in env steps (default %(default)s)")
    p.add_argument("--reports", type=int, default=4,
                   help="evaluations and pruning decisions per trial (default %(default)s)")
    p.add_argument("--eval-episodes", type=int, default=9,
                   help="episodes per evaluation (default %(default)s: one per tune scenario)")
    p.add_argument("--seed", type=int, default=0, help="sampler and training seed")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="fix a value for every trial (dotted keys)")
    p.add_argument("--storage-dir", default=None, help="default baselines/runs/study")
    p.add_argument("--out", default=None,
                   help="best set (default baselines/hyperparams/study/<algo>.yml)")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    from exo_gym.rl.study import run_study

    hyperparams = Path(args.hyperparams or HERE / "hyperparams" / f"{args.algo}.yml")
    out = Path(args.out or HERE / "hyperparams" / "study" / f"{args.algo}.yml")
    try:
        record = run_study(args.algo, hyperparams, args.key, out, args.trials,
                           args.trial_env_steps, n_reports=args.reports,
                           n_eval_episodes=args.eval_episodes, fixed=parse_set(args.set),
                           seed=args.seed, storage_dir=args.storage_dir,
                           progress=not args.no_progress)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"best trial {record['best_trial']} (mean return {record['best_value']:.2f}) of "
          f"{record['trials_complete']} complete, {record['trials_pruned']} pruned; written "
          f"to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
