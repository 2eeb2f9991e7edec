"""The RL training programme: recipes x training seeds, estimated, run, resumed, exported.

:data:`PROGRAMME` lists the recipes; each is trained with :data:`SEEDS` training seeds.
A run is ``baselines/train.py`` (resumable: checkpoints in ``<runs>/<recipe>/seed<k>/``)
with a budget in env steps (1 kHz; :data:`BUDGET_ENV_STEPS`, the agent steps are the env
steps over the hold) and the plateau stop rule (:mod:`exo_gym.rl.plateau`), so a run
ends at its budget or once its evaluation curve has plateaued, whichever comes first.
Its agent is exported to ``<agents>/<recipe>/seed<k>/``; once every seed of a recipe is
done, the recipe's learning curves over seeds (:mod:`exo_gym.rl.curves`) and its README
are written there. The leaderboard takes a recipe as ``sb3:<agents>/<recipe>``
(:mod:`exo_gym.benchmark.recipes`).

``python -m exo_gym.rl.plan estimate`` measures each recipe's training throughput (a
short training of every recipe, once) and the cost of its evaluations, and prints the
wall time of every run left; ``run`` prints the same, then trains the runs left,
``--jobs`` at a time (one core each), and records each run's state in
``<runs>/plan.json`` as it goes; ``status`` prints that state. Stopping it (any signal)
loses at most the steps since the run's last checkpoint; running it again resumes.

Hyperparameters: each recipe's entry of ``baselines/hyperparams/<algo>.yml``, with the
values of the Optuna study (:mod:`exo_gym.rl.study`) applied over them when its file
``baselines/hyperparams/study/<algo>.yml`` exists, the same for every recipe of that
algorithm (so the fault-aware pair stays a pair).
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import shlex
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from exo_gym.rl.plateau import PlateauRule

ROOT = Path(__file__).resolve().parents[2]
BASELINES = ROOT / "baselines"
BUDGET_ENV_STEPS = 5_000_000
"""Budget of every run, in env steps (1 kHz): at most 5000 s of simulated walking."""
SEEDS: tuple[int, ...] = (0, 1, 2)
EVAL_EVERY_ENV_STEPS = 200_000
"""Env steps between evaluations (25 over the budget)."""
EVAL_EPISODES = 9
"""Episodes per evaluation: one per scenario of the tune suite (fixed seeds)."""
CHECKPOINT_EVERY_ENV_STEPS = 200_000
PLATEAU = PlateauRule(window=8, tolerance=0.02, min_env_steps=2_000_000)
"""The programme's stop rule: no new best beyond 2 % of the curve's range over 8
evaluations (1.6 M env steps), never before 2 M env steps."""
STATE_FILE = "plan.json"


@dataclass(frozen=True)
class Recipe:
    """One agent recipe: an algorithm and a hyperparameter entry.

    Attributes
    ----------
    name : str
        Directory name under the runs and agents directories.
    algo : str
        ``"ppo"`` or ``"sac"`` (``"td3"``).
    key : str
        Entry of ``baselines/hyperparams/<algo>.yml``.
    what : str
        One line for the README and the estimate.
    """

    name: str
    algo: str
    key: str
    what: str


PROGRAMME: tuple[Recipe, ...] = (
    Recipe("ppo_pure_vec", "ppo", "ExoFault-v0-vec", "pure PPO (no controller underneath); "
           "also the fault-aware comparison's recipe without the features"),
    Recipe("sac_pure_vec", "sac", "ExoFault-v0-vec", "pure SAC"),
    Recipe("ppo_residual_smc_vec", "ppo", "ExoFault-v0-residual-vec-smc",
           "residual PPO over the SMC (+-10 % of the torque limits)"),
    Recipe("ppo_residual_pftc_vec", "ppo", "ExoFault-v0-residual-vec",
           "residual PPO over the PFTC (+-10 % of the torque limits)"),
    Recipe("ppo_residual_aftc_vec", "ppo", "ExoFault-v0-residual-vec-aftc",
           "residual PPO over the AFTC (+-10 % of the torque limits)"),
    Recipe("ppo_fault_aware_vec", "ppo", "ExoFault-v0-vec-fault-aware",
           "pure PPO with the AFTC's fault estimate and FDI flags in its observation"),
)
"""The programme (all on the batched vector env, trained on the tune suite)."""


@dataclass(frozen=True)
class Run:
    """One training run: a recipe and a training seed, with its directories."""

    recipe: Recipe
    seed: int
    run_dir: Path
    agent_dir: Path

    @property
    def name(self) -> str:
        """``<recipe>/seed<k>``."""
        return f"{self.recipe.name}/seed{self.seed}"


def hyperparams_file(algo: str, baselines: Path = BASELINES) -> Path:
    """``baselines/hyperparams/<algo>.yml``."""
    return baselines / "hyperparams" / f"{algo}.yml"


def study_overrides(algo: str, baselines: Path = BASELINES) -> dict[str, Any]:
    """The Optuna study's best values for ``algo`` (``baselines/hyperparams/study/<algo>.yml``,
    its ``tuned`` keys as dotted overrides); {} without a study."""
    path = baselines / "hyperparams" / "study" / f"{algo}.yml"
    if not path.is_file():
        return {}
    data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    tuned = data.get("tuned") or {}
    if not isinstance(tuned, dict):
        raise ValueError(f"{path}: 'tuned' must map dotted keys to values")
    return dict(tuned)


def hold_of(recipe: Recipe, baselines: Path = BASELINES) -> int:
    """Env steps per agent step of a recipe (its ``agent_hz`` at the env's rate)."""
    from exo_gym.env.config import make_config
    from exo_gym.rl.training import resolve_config
    from exo_gym.rl.wrappers import hold_steps

    run = resolve_config(recipe.algo, hyperparams_file(recipe.algo, baselines), recipe.key)
    return hold_steps(make_config(**run.spec.env_kwargs).dt, run.spec.agent_hz)


def plan_runs(programme: Sequence[Recipe] = PROGRAMME, seeds: Sequence[int] = SEEDS,
              runs_dir: Path = BASELINES / "runs", agents_dir: Path = BASELINES / "agents"
              ) -> list[Run]:
    """Every (recipe, seed) run, seeds first within a recipe."""
    return [Run(r, int(k), Path(runs_dir) / r.name / f"seed{k}",
                Path(agents_dir) / r.name / f"seed{k}") for r in programme for k in seeds]


def train_command(run: Run, budget_env_steps: int, plateau: PlateauRule | None,
                  baselines: Path = BASELINES, extra: Sequence[str] = ()) -> list[str]:
    """The ``baselines/train.py`` command of a run (budget, evaluations and checkpoints
    converted from env steps to the recipe's agent steps)."""
    k = hold_of(run.recipe, baselines)
    sets = [f"{key}={json.dumps(v)}" for key, v in study_overrides(run.recipe.algo,
                                                                    baselines).items()]
    cmd = [sys.executable, str(baselines / "train.py"), "--algo", run.recipe.algo,
           "--key", run.recipe.key, "--seed", str(run.seed), "--name", run.name,
           "--run-dir", str(run.run_dir), "--agent-dir", str(run.agent_dir),
           "--n-timesteps", str(budget_env_steps // k),
           "--eval-freq", str(max(1, EVAL_EVERY_ENV_STEPS // k)),
           "--eval-episodes", str(EVAL_EPISODES),
           "--checkpoint-freq", str(max(1, CHECKPOINT_EVERY_ENV_STEPS // k)), "--no-progress"]
    for s in sets:
        cmd += ["--set", s]
    if plateau is not None:
        cmd += ["--plateau", "--plateau-window", str(plateau.window), "--plateau-tolerance",
                str(plateau.tolerance), "--plateau-min-env-steps", str(plateau.min_env_steps)]
    return cmd + list(extra)


def run_state(run: Run) -> dict[str, Any]:
    """A run's progress from its checkpoint: ``env_steps``, ``agent_steps``,
    ``wall_time_s``, ``done``, ``stopped``, ``exported``."""
    from exo_gym.rl.callbacks import read_state

    state = read_state(run.run_dir) or {}
    return {"env_steps": int(state.get("env_steps", 0)),
            "agent_steps": int(state.get("num_timesteps", 0)),
            "wall_time_s": round(float(state.get("wall_time_s", 0.0)), 1),
            "done": bool(state.get("done", False)),
            "stopped": state.get("stopped", "budget" if state.get("done") else None),
            "exported": (run.agent_dir / "training.json").is_file()}


# ------------------------------------------------------------------------ estimate
def measure(recipe: Recipe, agent_steps: int, baselines: Path = BASELINES) -> dict[str, float]:
    """Measured cost of a recipe on this machine, now.

    A short training (``agent_steps`` agent steps, in a temporary directory, no
    evaluation; an off-policy algorithm starts learning at once, so its updates are
    counted) gives the training throughput; one evaluation episode of the untrained agent,
    timed per env step, gives the evaluation cost per env step.

    Returns
    -------
    dict
        ``agent_steps_per_s`` (training), ``eval_s_per_env_step``, ``hold_k``.
    """
    from exo_gym.rl.training import resolve_config, train

    hp = hyperparams_file(recipe.algo, baselines)
    overrides: dict[str, Any] = dict(study_overrides(recipe.algo, baselines))
    if recipe.algo in ("sac", "td3"):
        overrides["learning_starts"] = 0
    with tempfile.TemporaryDirectory() as tmp:
        summary = train(recipe.algo, hp, recipe.key, 0, Path(tmp) / "run", overrides=overrides,
                        n_timesteps=agent_steps, checkpoint_freq=10 ** 9, eval_freq=0,
                        n_eval_episodes=0, progress=False, command="measure")
    run = resolve_config(recipe.algo, hp, recipe.key, overrides)
    return {"agent_steps_per_s": summary["num_timesteps"] / max(summary["wall_time_s"], 1e-9),
            "eval_s_per_env_step": _eval_cost(run), "hold_k": float(summary["hold_k"])}


def _eval_cost(run: Any, env_steps: int = 1000) -> float:
    """Seconds per episode env step of the evaluation env, with zero actions, over
    ``env_steps`` steps: on the vector env (a vector-env run evaluates there, one copy per
    episode) the time of a step of all :data:`EVAL_EPISODES` copies over their number,
    else one env with the agent's wrappers (episodes restarted as they end)."""
    import numpy as np

    s = run.spec
    if run.vec_env:
        from exo_gym.faults import load_suite
        from exo_gym.rl.vec_env import make_sb3_vec_env
        from exo_gym.rl.wrappers import DEFAULT_ENV_ID

        suite = load_suite(s.suite)
        cards = [suite.scenarios[i % len(suite.scenarios)] for i in range(EVAL_EPISODES)]
        venv = make_sb3_vec_env(DEFAULT_ENV_ID, EVAL_EPISODES, seed=0,
                                residual=s.residual_fraction, controller=s.controller,
                                controller_params=s.controller_params,
                                fault_features=s.fault_features, scenario=cards,
                                **s.env_kwargs)
        venv.reset()
        actions = np.zeros((EVAL_EPISODES, 7), dtype=np.float32)
        t0 = time.perf_counter()
        for _ in range(env_steps):
            venv.step(actions)
        cost = (time.perf_counter() - t0) / env_steps / EVAL_EPISODES
        venv.close()
        return cost
    from exo_gym.rl.wrappers import TuneSuiteEnv, make_agent_env

    env = make_agent_env(TuneSuiteEnv(s.suite, s.env_kwargs), None, s.residual_fraction,
                         s.controller, s.controller_params, s.fault_features)
    env.reset(seed=0)
    a = np.zeros(7, dtype=np.float32)
    t0 = time.perf_counter()
    for _ in range(env_steps):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    cost = (time.perf_counter() - t0) / env_steps
    env.close()
    return cost


def estimate(runs: Sequence[Run], budget_env_steps: int, measure_steps: int = 2500,
             baselines: Path = BASELINES, measured: dict[str, dict[str, float]] | None = None
             ) -> list[dict[str, Any]]:
    """Wall-time estimate of every run left (measured per recipe, once).

    Remaining training time = remaining agent steps / measured throughput; evaluations
    add ``EVAL_EPISODES`` full episodes (10 s, the upper bound: an agent that walks) per
    evaluation left, at the measured evaluation cost per env step.

    Parameters
    ----------
    runs : sequence of Run
    budget_env_steps : int
    measure_steps : int
        Agent steps of each recipe's measurement.
    measured : dict, optional
        Measurements by recipe name (skips :func:`measure` for those).

    Returns
    -------
    list of dict
        One per run: ``run``, ``env_steps_done``, ``env_steps_left``, ``agent_steps_per_s``,
        ``estimate_s`` (0 when done).
    """
    from tqdm import tqdm

    from exo_gym.env.config import make_config

    cache = dict(measured or {})
    rows = []
    for run in tqdm(runs, desc="estimate (measuring each recipe once)", unit="run",
                    disable=measured is not None):
        state = run_state(run)
        left = 0 if state["done"] else max(0, budget_env_steps - state["env_steps"])
        if run.recipe.name not in cache and left:
            cache[run.recipe.name] = measure(run.recipe, measure_steps, baselines)
        m = cache.get(run.recipe.name, {"agent_steps_per_s": float("nan"),
                                        "eval_s_per_env_step": 0.0, "hold_k": 1.0})
        episode_steps = round(10.0 / make_config().dt)
        n_evals = left / EVAL_EVERY_ENV_STEPS
        seconds = (left / m["hold_k"] / m["agent_steps_per_s"]
                   + n_evals * EVAL_EPISODES * episode_steps * m["eval_s_per_env_step"]
                   ) if left else 0.0
        rows.append({"run": run.name, "env_steps_done": state["env_steps"],
                     "env_steps_left": left,
                     "agent_steps_per_s": round(m["agent_steps_per_s"], 1),
                     "estimate_s": round(seconds, 0)})
    return rows


def format_estimate(rows: Sequence[dict[str, Any]], jobs: int) -> str:
    """The estimate as a table, with the total and the wall time at ``jobs`` at a time."""
    lines = [f"{'run':34s} {'env steps done':>14s} {'left':>10s} {'agent st/s':>10s} "
             f"{'estimate':>10s}"]
    for r in rows:
        lines.append(f"{r['run']:34s} {r['env_steps_done']:14d} {r['env_steps_left']:10d} "
                     f"{r['agent_steps_per_s']:10.1f} {r['estimate_s'] / 3600:9.2f} h")
    total = sum(r["estimate_s"] for r in rows)
    longest = max((r["estimate_s"] for r in rows), default=0.0)
    lines.append(f"total {total / 3600:.2f} h of runs; with {jobs} at a time about "
                 f"{max(total / max(jobs, 1), longest) / 3600:.2f} h of wall time (measured "
                 "now, with whatever else this machine runs)")
    return "\n".join(lines)


# ------------------------------------------------------------------------ run
def write_recipe(recipe: Recipe, runs: Sequence[Run], agents_dir: Path) -> list[Path]:
    """Learning curves over seeds and README of a recipe whose runs are all exported."""
    from exo_gym.env.config import make_config
    from exo_gym.rl.curves import write_recipe_curves

    d = Path(agents_dir) / recipe.name
    files = write_recipe_curves([r.run_dir for r in runs], d, make_config().dt,
                                f"{recipe.name}: {recipe.algo.upper()}")
    lines = [f"# {recipe.name}", "", f"{recipe.what}; {recipe.algo.upper()}, entry "
             f"`{recipe.key}` of `baselines/hyperparams/{recipe.algo}.yml` (the exact entry "
             "of each seed is its `seed<k>/config.yml`).", "",
             f"Leaderboard: `--policy sb3:baselines/agents/{recipe.name}` (one row per seed, "
             "and the recipe's mean with its 95 % t interval over the training seeds).", "",
             "| seed | env steps | agent steps | wall time | stopped by |", "|---|---|---|---|---|"]
    for r in runs:
        b = json.loads((r.agent_dir / "training.json").read_text(encoding="utf-8"))["budget"]
        lines.append(f"| {r.seed} | {b['env_steps']} | {b['agent_steps']} | "
                     f"{b['wall_time_s'] / 3600:.2f} h | {b.get('stopped', 'budget')} |")
    lines += ["", "`learning_curves.png`, `learning_curves.csv`: mean and 95 % t interval over "
              "the seeds, against env steps (exo_gym/rl/curves.py).", ""]
    (d / "README.md").write_text("\n".join(lines), encoding="utf-8")
    return [*files, d / "README.md"]


class _Ledger:
    """``plan.json``: each run's state and command, rewritten (atomically) as runs end."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.lock = threading.Lock()
        self.data: dict[str, Any] = (json.loads(path.read_text(encoding="utf-8"))
                                     if path.is_file() else {"runs": {}})

    def record(self, run: Run, **fields: Any) -> None:
        with self.lock:
            entry = self.data["runs"].setdefault(run.name, {})
            entry.update(run_state(run), **fields)
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(json.dumps(self.data, indent=1) + "\n", encoding="utf-8")
            tmp.replace(self.path)


def run_plan(runs: Sequence[Run], budget_env_steps: int, jobs: int = 2,
             plateau: PlateauRule | None = PLATEAU, baselines: Path = BASELINES,
             runs_dir: Path = BASELINES / "runs", agents_dir: Path = BASELINES / "agents",
             extra: Sequence[str] = ()) -> dict[str, Any]:
    """Train every run left, ``jobs`` at a time; export; write each finished recipe.

    Each run is its own ``baselines/train.py`` process (its log: ``<run_dir>/train.log``),
    so a failed run is recorded (``returncode``) and the others go on.

    Returns
    -------
    dict
        The ledger (``plan.json``'s content).
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an int >= 1, got {jobs!r}")
    runs_dir.mkdir(parents=True, exist_ok=True)
    guard = (runs_dir / ".plan.lock").open("w")
    try:
        fcntl.flock(guard, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise RuntimeError(f"another plan is running on {runs_dir}") from None
    ledger = _Ledger(runs_dir / STATE_FILE)
    todo = [r for r in runs if not (run_state(r)["done"] and run_state(r)["exported"])]
    queue = list(todo)
    qlock = threading.Lock()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

    def worker() -> None:
        while True:
            with qlock:
                if not queue:
                    return
                run = queue.pop(0)
            cmd = train_command(run, budget_env_steps, plateau, baselines, extra)
            run.run_dir.mkdir(parents=True, exist_ok=True)
            ledger.record(run, command=shlex.join(cmd), running=True)
            t0 = time.time()
            with (run.run_dir / "train.log").open("a", encoding="utf-8") as log:
                rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                    cwd=str(baselines.parent), check=False).returncode
            ledger.record(run, running=False, returncode=rc,
                          process_wall_s=round(time.time() - t0, 1))
            print(f"{run.name}: {'done' if rc == 0 else f'failed ({rc})'}; "
                  f"{json.dumps(run_state(run))}", flush=True)

    try:
        threads = [threading.Thread(target=worker) for _ in range(min(jobs, len(todo)))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        by_recipe: dict[str, list[Run]] = {}
        for r in runs:
            by_recipe.setdefault(r.recipe.name, []).append(r)
        for group in by_recipe.values():
            if all(run_state(r)["exported"] for r in group):
                for path in write_recipe(group[0].recipe, group, agents_dir):
                    print(f"wrote {path}", flush=True)
        return ledger.data
    finally:
        guard.close()


# ------------------------------------------------------------------------ CLI
def main(argv: list[str] | None = None) -> int:
    """``python -m exo_gym.rl.plan {estimate,run,status}``."""
    p = argparse.ArgumentParser(prog="python -m exo_gym.rl.plan", description=__doc__.split(
        "\n")[0])
    p.add_argument("action", choices=("estimate", "run", "status"))
    p.add_argument("--recipe", action="append", default=None,
                   choices=[r.name for r in PROGRAMME], help="only these recipes (repeatable)")
    p.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    p.add_argument("--budget-env-steps", type=int, default=BUDGET_ENV_STEPS)
    p.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    p.add_argument("--measure-steps", type=int, default=2500,
                   help="agent steps of each recipe's throughput measurement")
    p.add_argument("--no-plateau", action="store_true", help="train every run to its budget")
    p.add_argument("--no-estimate", action="store_true",
                   help="run: start at once (the estimate was printed by `estimate`)")
    p.add_argument("--runs-dir", type=Path, default=BASELINES / "runs")
    p.add_argument("--agents-dir", type=Path, default=BASELINES / "agents")
    args = p.parse_args(argv)
    if args.budget_env_steps < 1:
        p.error(f"--budget-env-steps must be >= 1, got {args.budget_env_steps}")
    if args.jobs < 1:
        p.error(f"--jobs must be >= 1, got {args.jobs}")
    programme = [r for r in PROGRAMME if args.recipe is None or r.name in args.recipe]
    runs = plan_runs(programme, args.seeds, args.runs_dir, args.agents_dir)
    if args.action == "status":
        for r in runs:
            print(f"{r.name:34s} {json.dumps(run_state(r))}")
        return 0
    if not (args.action == "run" and args.no_estimate):
        rows = estimate(runs, args.budget_env_steps, args.measure_steps)
        print(format_estimate(rows, args.jobs), flush=True)
    if args.action == "run":
        run_plan(runs, args.budget_env_steps, args.jobs, None if args.no_plateau else PLATEAU,
                 BASELINES, args.runs_dir, args.agents_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
