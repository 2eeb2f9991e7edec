"""``exo-gym perf``: speed measured against raw MuJoCo stepping in the same run.

Every figure is reported as a ratio to the raw physics rate measured in the same
process on the same compiled model, so the numbers hold on a noisy or loaded
machine: each run of a measurement is paired with a raw-physics run just before it,
and a ratio is the median over ``--repeats`` pairs.

Measured:

1. raw physics: ``mj_step`` calls per second on the env's plant model, with zero
   control from the state the env resets to, over the same stretch of simulated time
   as the run it is paired with (:class:`RawReplay`: MuJoCo's cost per step depends on
   the state); for reference also one simulation left running until it is at rest;
2. ``env.step`` per second (zero torque): nominal scenario, and the ``paper`` scenario;
   the same per copy of the vector env (``gym.make_vec``, ``--vec-envs`` copies);
3. closed loop (``policy.predict`` + ``env.step``) per second for ctc, smc, pftc, aftc,
   and per copy for the controllers over copies (``controllers.make_vector``: ctc,
   smc, pftc, aftc) on the vector env; the cost of one ``nominal.dynamics`` call and
   of a state of ``nominal.dynamics_many``;
4. a sweep's episodes per second with 1 worker (in-process) and with 2 workers, the
   latter in steady state (on a pool started beforehand: the scaling target), and the
   start-up of the pool ``run_sweep`` builds for itself, timed apart; as a sweep runs by
   default (a controller's episodes together on vector envs: two full jobs, the scaling
   target, and a sweep of ``--episodes``, one job halved for 2 workers) and episode by
   episode (``batch=1``).

The ratio for (2) and (3) compares like with like: control steps per second times the
physics steps per control step, over raw ``mj_step`` calls per second.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

TARGETS = {"env_nominal": 0.70, "closed_aftc": 0.35, "sweep_scaling": 1.8}
VEC_CHUNKS = 8
"""Runs per repeat of a vector-env measurement (each ``steps / VEC_CHUNKS`` steps)."""
QUICK_TARGET_S = 120.0
"""``make run`` (the quick leaderboard) target: under 2 minutes."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``exo-gym perf``."""
    parser.add_argument("--out", default="results", help="directory for perf.md (default results)")
    parser.add_argument("--repeats", type=int, default=5, help="repeats per measurement")
    parser.add_argument("--steps", type=int, default=2000, help="control steps per measurement")
    parser.add_argument("--episodes", type=int, default=4, help="episodes per sweep measurement")
    parser.add_argument("--episode-s", type=float, default=2.0,
                        help="episode length (s) in the sweep measurement")
    parser.add_argument("--vec-envs", type=int, default=256,
                        help="copies in the vector-env measurement (default 256)")
    parser.add_argument("--no-quick", action="store_true",
                        help="skip timing the quick leaderboard (make run's command)")


def quick_leaderboard_command(out: str | Path, root: str | Path = ".") -> list[str]:
    """``make run``'s leaderboard command (the model-based controllers and every committed
    agent under ``root/baselines/agents``), writing to ``out``."""
    import sys

    from exo_gym.benchmark.commands_leaderboard import DEFAULT_POLICIES

    cmd = [sys.executable, "-m", "exo_gym.cli", "leaderboard", "--suite", "paper", "--seeds",
           "2", "--duration", "4", "--out", str(out), "--no-progress"]
    for name in DEFAULT_POLICIES:
        cmd += ["--policy", name]
    for agent in sorted(Path(root).glob("baselines/agents/*/agent.json")):
        cmd += ["--policy", f"sb3:{agent.parent.as_posix()}"]
    return cmd


def time_quick_leaderboard(root: str | Path = ".") -> tuple[float, int]:
    """Wall time (s) of the quick leaderboard from scratch and its policy count."""
    import subprocess

    with tempfile.TemporaryDirectory() as tmp:
        cmd = quick_leaderboard_command(Path(tmp) / "quick", root)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True,
                       env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
        return time.perf_counter() - t0, cmd.count("--policy")


def _median_rate(fn: Callable[[], int], repeats: int) -> float:
    """Median over repeats of (work units / seconds); ``fn`` returns its unit count."""
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        n = fn()
        rates.append(n / (time.perf_counter() - t0))
    return float(statistics.median(rates))


class RawReplay:
    """Raw physics along the measured runs' time windows: the env's plant model stepped
    by ``mj_step`` alone, with zero control and applied force, from the state the env
    resets to.

    MuJoCo's cost per step depends on the state (the constraints in force): a raw run
    compares like with like when it steps the same stretch of time from the same start
    as the run it is paired with.

    Parameters
    ----------
    model : mujoco.MjModel
        The env's plant model.
    data : mujoco.MjData
        Its data right after a reset (the start state; copied).
    n_substeps : int
        Physics steps per control step.
    """

    def __init__(self, model: Any, data: Any, n_substeps: int) -> None:
        import mujoco

        self._mj = mujoco
        self.model, self.data = model, mujoco.MjData(model)
        self.n_substeps = int(n_substeps)
        self._spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
        size = mujoco.mj_stateSize(model, self._spec)
        self._start, self._window = np.empty(size), np.empty(size)
        mujoco.mj_getState(model, data, self._start, self._spec)
        self.restart()

    def restart(self) -> None:
        """Back to the start state, with zero control and applied force."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_setState(m, d, self._start, self._spec)
        d.ctrl[:] = 0.0
        d.qfrc_applied[:] = 0.0

    def run(self, control_steps: int, copies: int = 1) -> int:
        """Step the next ``control_steps`` control steps, ``copies`` times from the same
        state (the data then continues from the end of the window).

        Returns
        -------
        int
            ``mj_step`` calls made.
        """
        mj, m, d = self._mj, self.model, self.data
        n = int(control_steps) * self.n_substeps
        if copies > 1:
            mj.mj_getState(m, d, self._window, self._spec)
        for c in range(copies):
            if c:
                mj.mj_setState(m, d, self._window, self._spec)
            for _ in range(n):
                mj.mj_step(m, d)
        return n * copies


RAW_WINDOW_STEPS = 2000
"""Control steps of the window :func:`raw_steps_between` steps over and over."""


@functools.cache
def _process_replay() -> RawReplay:
    """This process's raw-physics replay of the env's plant model (built once)."""
    import gymnasium as gym

    import exo_gym  # noqa: F401  (registers ExoFault-v0)

    env: Any = gym.make("ExoFault-v0", terminate_on_fall=False).unwrapped
    env.reset(seed=0)
    return RawReplay(env.physics.model, env.physics.data, env.config.n_substeps)


def raw_steps_between(start: float, stop: float) -> tuple[int, float]:
    """Raw physics in this process between two instants of the system clock.

    The machine's own reference for the 2-worker scaling: run in two processes at once
    over the same interval and alone in one, it measures what a second busy core adds
    to raw MuJoCo stepping in that very minute. The env's plant model (built once per
    process) steps the first :data:`RAW_WINDOW_STEPS` control steps from the reset
    state, zero control, over and over (the same window as the other raw runs).

    Parameters
    ----------
    start, stop : float
        Instants of ``time.time()`` (s, the clock every process shares); the stepping
        starts at ``start``, or as soon as the model is built if later, and stops at the
        first chunk of 50 control steps that ends after ``stop``.

    Returns
    -------
    calls : int
        ``mj_step`` calls made.
    seconds : float
        Time they took (s), from the actual start to the end of the last chunk.
    """
    if not stop > start:
        raise ValueError(f"stop must be after start, got start={start!r}, stop={stop!r}")
    replay = _process_replay()
    replay.restart()
    while (wait := start - time.time()) > 0:
        time.sleep(min(wait, 0.05))
    begun = time.time()
    calls = done = 0
    while time.time() < stop:
        if done >= RAW_WINDOW_STEPS:
            replay.restart()
            done = 0
        calls += replay.run(50)
        done += 50
    return calls, time.time() - begun


def timed_job(job: Any, start: float = 0.0) -> tuple[int, float, float]:
    """Run one sweep job (:func:`~exo_gym.benchmark.sweep.run_job`) and time it.

    Parameters
    ----------
    job : tuple of Task
        A job of :func:`~exo_gym.benchmark.sweep.jobs`.
    start : float, default 0
        Instant of ``time.time()`` (s) to start at (the jobs given to a pool at once
        start together, one per worker: a waiting worker takes no second job).

    Returns
    -------
    pid : int
        The process that ran it.
    wall_s, cpu_s : float
        Wall-clock and CPU time (s) the job took in that process.
    """
    from exo_gym.benchmark.sweep import run_job

    while (wait := start - time.time()) > 0:
        time.sleep(min(wait, 0.05))
    w0, c0 = time.perf_counter(), time.process_time()
    run_job(job)
    return os.getpid(), time.perf_counter() - w0, time.process_time() - c0


def measure(repeats: int = 5, steps: int = 2000, episodes: int = 4,
            episode_s: float = 2.0, progress: bool = True,
            vec_envs: int = 256, sweep_batch: int | None = None,
            raw_s: float = 3.0) -> dict[str, Any]:
    """Run every measurement.

    Parameters
    ----------
    repeats : int
        Repeats per measurement (median reported), >= 1.
    steps : int
        Control steps per env/closed-loop measurement, >= 10.
    episodes : int
        Episodes per sweep measurement, >= 2.
    episode_s : float
        Episode length (s) for the sweep measurement, > 0.
    progress : bool
        Show a progress bar.
    vec_envs : int
        Copies of the vector env, >= 1; each copy steps ``steps`` times per run.
    sweep_batch : int, optional
        ``batch`` of the batched sweep measurements (default ``run_sweep``'s, 64); the
        full-job sweep has ``2 * sweep_batch`` episodes.
    raw_s : float
        Seconds (> 0) of each run of the machine's own 2-process reference (raw physics
        in one process, and in two at once: :func:`raw_steps_between`).

    Returns
    -------
    dict
        Rates (per second) and ratios, plus machine and version information.
    """
    if repeats < 1 or steps < 10 or episodes < 2 or episode_s <= 0 or vec_envs < 1:
        raise ValueError("repeats >= 1, steps >= 10, episodes >= 2, episode_s > 0 and "
                         "vec_envs >= 1 required")
    import gymnasium as gym
    import mujoco
    from tqdm import tqdm

    import exo_gym
    from exo_gym import controllers
    from exo_gym.benchmark.spec import DEFAULT_BATCH, PolicySpec
    from exo_gym.benchmark.sweep import jobs as plan_jobs
    from exo_gym.benchmark.sweep import local_pool, plan, run_sweep

    batch = DEFAULT_BATCH if sweep_batch is None else int(sweep_batch)
    if batch < 1:
        raise ValueError(f"sweep_batch must be >= 1, got {sweep_batch!r}")
    if not raw_s > 0:
        raise ValueError(f"raw_s must be > 0 (s), got {raw_s!r}")

    jobs = ["raw", "env_nominal", "env_paper", "vec_nominal", "vec_paper", "dynamics", "ctc",
            "smc", "pftc", "aftc", "vec_ctc", "vec_smc", "vec_pftc", "vec_aftc", "sweep1",
            "sweep2"]
    bar = tqdm(total=len(jobs), desc="perf", disable=not progress)
    res: dict[str, Any] = {}

    env: Any = gym.make("ExoFault-v0", terminate_on_fall=False).unwrapped
    env.reset(seed=0)
    n_sub = env.config.n_substeps
    replay = RawReplay(env.physics.model, env.physics.data, n_sub)

    # Load from elsewhere comes in bursts: each repeat of a measurement is paired with a
    # raw-physics run just before it, and the ratio is the median of the pairs' ratios.
    raw_runs: list[float] = []
    paired_ratio: dict[str, float] = {}

    def paired(fn: Callable[[], int], key: str, prepare: Callable[[], Any] | None = None,
               chunks: int = 1, copies: int = 1) -> float:
        # The raw partner steps the same time window from the env's reset state as the
        # run it is paired with: the whole run (from a reset) for chunks == 1; for
        # chunks > 1, where ``fn`` runs a ``chunks``-th of the steps per call continuing
        # from where the last call stopped (``prepare`` runs once), the next window,
        # ``copies`` times (as many control steps as the copies make together).
        rates, ratios = [], []
        window = steps if chunks == 1 else chunk
        if prepare is not None and chunks > 1:
            prepare()
        replay.restart()
        for _ in range(repeats * chunks):
            if chunks == 1:
                replay.restart()
                if prepare is not None:
                    prepare()
            r_raw = _median_rate(functools.partial(replay.run, window, copies), 1)
            r = _median_rate(fn, 1)
            raw_runs.append(r_raw)
            rates.append(r)
            ratios.append(r * n_sub / r_raw)
        paired_ratio[key] = float(statistics.median(ratios))
        return float(statistics.median(rates))

    chunk = max(10, steps // VEC_CHUNKS)
    replay.run(steps)  # warm-up
    # For reference: raw stepping of one simulation left running until it is at rest on
    # its joint limits (60 s of simulated time first), against the trajectory's.
    m, d = env.physics.model, env.physics.data

    def at_rest() -> int:
        for _ in range(steps * n_sub):
            mujoco.mj_step(m, d)
        return steps

    for _ in range(round(60.0 / env.dt) * n_sub):
        mujoco.mj_step(m, d)
    res["raw_at_rest_per_s"] = paired(at_rest, "raw_at_rest")
    bar.update()

    def env_loop(e: Any) -> Callable[[], int]:
        zero = np.zeros(7)

        def run() -> int:
            e.reset(seed=0)
            for _ in range(steps):
                e.step(zero)
            return steps
        return run

    for key, scen in (("env_nominal", "nominal"), ("env_paper", "paper")):
        e = gym.make("ExoFault-v0", scenario=scen, terminate_on_fall=False).unwrapped
        res[f"{key}_per_s"] = paired(env_loop(e), key)
        bar.update()
    # The same through gym.make's wrappers (order enforcing, passive env checker).
    wrapped = gym.make("ExoFault-v0", scenario="nominal", terminate_on_fall=False)
    res["env_nominal_wrapped_per_s"] = paired(env_loop(wrapped), "env_nominal_wrapped")

    # The vector env: each copy steps as often as the single env above, in VEC_CHUNKS
    # runs that continue one another (a run of all copies lasts about as long as a raw
    # run then); the reset of all copies happens before the clock.
    for key, scen in (("vec_nominal", "nominal"), ("vec_paper", "paper")):
        venv = gym.make_vec("ExoFault-v0", num_envs=vec_envs, scenario=scen,
                            terminate_on_fall=False)
        zeros = np.zeros((vec_envs, 7))

        def vec_run(v: Any = venv, z: np.ndarray = zeros) -> int:
            for _ in range(chunk):
                v.step(z)
            return chunk * vec_envs

        res[f"{key}_per_s"] = paired(vec_run, key, chunks=VEC_CHUNKS,
                                     prepare=functools.partial(venv.reset, seed=0),
                                     copies=vec_envs)
        if key == "vec_nominal":
            # The plants alone: MuJoCo's batch step of every copy (the right-stance bank,
            # which holds every copy after a reset), the floor of a vector-env step.
            plants = venv.unwrapped._banks[0].batch  # type: ignore[attr-defined]

            def plant_run(b: Any = plants) -> int:
                for _ in range(chunk):
                    b.step(n_sub)
                return chunk * vec_envs

            res["vec_physics_per_s"] = paired(plant_run, "vec_physics", chunks=VEC_CHUNKS,
                                              prepare=functools.partial(venv.reset, seed=0),
                                              copies=vec_envs)
        venv.close()
        bar.update()
    res["vec_envs"] = vec_envs

    q0, dq0, _ = env.reference.evaluate(0.3)

    def dyn() -> int:
        for _ in range(steps):
            env.nominal.dynamics(q0, dq0, "right")
        return steps

    res["dynamics_us"] = 1e6 / _median_rate(dyn, repeats)
    q_rows, dq_rows = np.tile(q0, (vec_envs, 1)), np.tile(dq0, (vec_envs, 1))
    calls = max(1, steps // 10)

    def dyn_many() -> int:
        for _ in range(calls):
            env.nominal.dynamics_many(q_rows, dq_rows, "right")
        return calls * vec_envs

    env.nominal.dynamics_many(q_rows, dq_rows, "right")  # builds its batch: not timed
    res["dynamics_many_us"] = 1e6 / _median_rate(dyn_many, repeats)
    bar.update()

    for name in ("ctc", "smc", "pftc", "aftc"):
        e = gym.make("ExoFault-v0", scenario="nominal", terminate_on_fall=False).unwrapped
        pol = controllers.make(name, e)

        def loop(e: Any = e, pol: Any = pol) -> int:
            obs, _ = e.reset(seed=0)
            pol.reset(seed=0)
            for _ in range(steps):
                a, _ = pol.predict(obs)
                obs, _, term, trunc, info = e.step(a)
                pol.observe_info(info)
                if term or trunc:
                    obs, _ = e.reset(seed=0)
                    pol.reset(seed=0)
            return steps

        res[f"closed_{name}_per_s"] = paired(loop, f"closed_{name}")
        bar.update()

    # The closed loop over the vector env: one controller object for every copy
    # (controllers.make_vector), each copy stepping as often as the single loop above.
    for name in ("ctc", "smc", "pftc", "aftc"):
        venv = gym.make_vec("ExoFault-v0", num_envs=vec_envs, scenario="nominal",
                            terminate_on_fall=False)
        vpol = controllers.make_vector(name, venv)
        state: dict[str, Any] = {}

        def start(v: Any = venv, pol: Any = vpol, st: dict = state) -> None:
            st["obs"], _ = v.reset(seed=0)
            st["ended"] = np.zeros(vec_envs, dtype=bool)
            st["starts"] = np.zeros(vec_envs, dtype=bool)
            st["policy_us"] = []
            pol.reset()

        def vec_loop(v: Any = venv, pol: Any = vpol, st: dict = state) -> int:
            obs, ended, starts = st["obs"], st["ended"], st["starts"]
            in_policy = 0.0
            for _ in range(chunk):
                t0 = time.perf_counter()
                a, _ = pol.predict(obs, episode_start=starts)
                in_policy += time.perf_counter() - t0
                starts = ended    # next-step autoreset: these copies restart now
                obs, _, term, trunc, _ = v.step(a)
                ended = term | trunc
            st["obs"], st["ended"], st["starts"] = obs, ended, starts
            st["policy_us"].append(1e6 * in_policy / (chunk * vec_envs))
            return chunk * vec_envs

        res[f"closed_vec_{name}_per_s"] = paired(vec_loop, f"closed_vec_{name}",
                                                 prepare=start, chunks=VEC_CHUNKS,
                                                 copies=vec_envs)
        res[f"closed_vec_{name}_policy_us"] = float(statistics.median(state["policy_us"]))
        venv.close()
        bar.update()

    # The 1-worker sweep runs in this (warm) process; the 2-worker sweep on a pool
    # started and warmed before the clock (steady state, the target), the two
    # interleaved so that load from elsewhere hits both alike. The start-up that
    # run_sweep pays when it builds its own pool (forkserver, workers, their first env)
    # is timed apart, as building and warming such a pool.
    def sweep(w: int, executor: Any = "local", duration: float = episode_s,
              n: int = episodes, batch: int = batch) -> int:
        with tempfile.TemporaryDirectory() as tmp:
            run_sweep([PolicySpec("ctc")], ["nominal"], range(n), tmp,
                      env_kwargs={"duration": duration}, workers=w, executor=executor,
                      batch=batch)
        return n

    # Three sweeps, each with 1 and 2 workers: "full", 2 * batch episodes run together
    # (two full jobs: one after the other with 1 worker, side by side with 2; the
    # scaling target); "small", ``episodes`` run together (one job, halved for 2
    # workers); "alone", ``episodes`` one by one (batch=1).
    kinds = {"full": (2 * batch, batch), "small": (episodes, batch), "alone": (episodes, 1)}
    rates: dict[tuple[int, str], list[float]] = {(w, k): [] for w in (1, 2) for k in kinds}
    startups = []
    # The machine's own 2-process scaling, just before the sweeps of each worker count:
    # raw physics in both pool workers over one interval, and alone in this process.
    machine: dict[int, list[float]] = {1: [], 2: []}
    lead = 1.0  # s for a worker that has not built its model yet

    def raw_at_once(run: Callable[..., Any], count: int) -> float:
        start = time.time() + lead
        out = list(run(raw_steps_between, [start] * count, [start + raw_s] * count))
        return sum(calls / seconds for calls, seconds in out)

    # The full sweep's two jobs timed one by one, in the pool (one per worker) and in
    # this process: how much longer a job takes with both cores busy, and how long the
    # pair waits for the slower job.
    full_jobs = plan_jobs(plan([PolicySpec("ctc")], ["nominal"], range(2 * batch),
                               {"duration": episode_s}), batch, 2)
    timed: dict[int, list[list[tuple[int, float, float]]]] = {1: [], 2: []}

    for _ in range(repeats):
        t0 = time.perf_counter()
        with local_pool(2) as pool:
            sweep(2, pool, duration=0.05, n=4)  # every worker up, with its first env built
            startups.append(time.perf_counter() - t0)
            machine[2].append(raw_at_once(pool.map, 2))
            for k, (n, b) in kinds.items():
                rates[2, k].append(_median_rate(functools.partial(sweep, 2, pool, n=n, batch=b),
                                                1))
            at = [time.time() + lead] * len(full_jobs)
            timed[2].append(list(pool.map(timed_job, full_jobs, at)))
        machine[1].append(raw_at_once(map, 1))
        for k, (n, b) in kinds.items():
            rates[1, k].append(_median_rate(functools.partial(sweep, 1, n=n, batch=b), 1))
        timed[1].append([timed_job(j) for j in full_jobs])
    res.update(_job_split(timed[1], timed[2]))
    res["raw1_process_mj_step_per_s"] = float(statistics.median(machine[1]))
    res["raw2_processes_mj_step_per_s"] = float(statistics.median(machine[2]))
    res["raw_scaling_s"] = raw_s
    machine_scaling = float(statistics.median(
        [b / a for a, b in zip(machine[1], machine[2], strict=True)]))
    for k in kinds:
        for w in (1, 2):
            res[f"sweep{w}_{k}_episodes_per_s"] = float(statistics.median(rates[w, k]))
    res["sweep1_episodes_per_s"] = res["sweep1_full_episodes_per_s"]
    res["sweep2_episodes_per_s"] = res["sweep2_full_episodes_per_s"]
    res["sweep_batch"] = batch
    res["sweep_full_episodes"] = 2 * batch
    res["sweep2_startup_s"] = float(statistics.median(startups))
    # The first pool of a process also starts the forkserver (later pools reuse it).
    res["sweep2_first_startup_s"] = startups[0]
    full = res["sweep_full_episodes"]
    res["sweep2_cold_episodes_per_s"] = full / (
        full / res["sweep2_episodes_per_s"] + res["sweep2_startup_s"])
    res["sweep_episodes"], res["sweep_episode_s"] = episodes, episode_s
    bar.update(2)
    bar.close()

    res["raw_mj_step_per_s"] = float(statistics.median(raw_runs))
    res["n_substeps"] = n_sub
    res["ratio"] = {
        **paired_ratio,
        "dynamics_vs_mj_step": res["dynamics_us"] * 1e-6 * res["raw_mj_step_per_s"],
        "sweep_scaling": res["sweep2_episodes_per_s"] / res["sweep1_episodes_per_s"],
        "sweep_scaling_cold": res["sweep2_cold_episodes_per_s"] / res["sweep1_episodes_per_s"],
        "sweep_scaling_small": (res["sweep2_small_episodes_per_s"]
                                / res["sweep1_small_episodes_per_s"]),
        "sweep_scaling_alone": (res["sweep2_alone_episodes_per_s"]
                                / res["sweep1_alone_episodes_per_s"]),
        "sweep_batch_gain": (res["sweep1_small_episodes_per_s"]
                             / res["sweep1_alone_episodes_per_s"]),
        "raw_scaling": machine_scaling,
    }
    res["ratio"]["sweep_scaling_vs_raw"] = res["ratio"]["sweep_scaling"] / machine_scaling
    res["machine"] = {
        "platform": platform.platform(), "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(), "python": platform.python_version(),
        "mujoco": mujoco.__version__, "numpy": np.__version__, "exo_gym": exo_gym.__version__,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }
    return res


def _job_split(alone: list[list[tuple[int, float, float]]],
               pooled: list[list[tuple[int, float, float]]]) -> dict[str, float]:
    """Where two jobs' 2-worker scaling goes, from their timings (medians over repeats).

    Parameters
    ----------
    alone, pooled : list of list of (pid, wall s, cpu s)
        Per repeat, each job's timing run one after the other in one process, and at
        once in two (one per worker).

    Returns
    -------
    dict
        ``job_slowdown``: mean pooled over mean alone wall time (1: a busy second core
        costs nothing); ``job_wait``: the slower pooled job over the mean (1: balanced);
        ``job_scaling``: both alone over the slower pooled (= 2 / (slowdown * wait));
        ``job_cpu_share``: pooled CPU time over wall time (1: the VM ran the workers
        throughout).
    """
    out: dict[str, list[float]] = {"job_slowdown": [], "job_wait": [], "job_scaling": [],
                                   "job_cpu_share": []}
    for one, two in zip(alone, pooled, strict=True):
        if len({pid for pid, _, _ in two}) != len(two):
            raise RuntimeError("the pooled jobs did not run one per worker")
        w1, w2 = [w for _, w, _ in one], [w for _, w, _ in two]
        mean2 = statistics.fmean(w2)
        out["job_slowdown"].append(mean2 / statistics.fmean(w1))
        out["job_wait"].append(max(w2) / mean2)
        out["job_scaling"].append(sum(w1) / max(w2))
        out["job_cpu_share"].append(sum(c for _, _, c in two) / sum(w2))
    return {k: float(statistics.median(v)) for k, v in out.items()}


def _standing(res: dict[str, Any]) -> str:
    """One paragraph: which of the env.step and AFTC targets this run met, and by what."""
    r, vec = res["ratio"], res["vec_envs"]
    parts = []
    for what, single, many, tgt in (
            ("`env.step`", "env_nominal", "vec_nominal", TARGETS["env_nominal"]),
            ("AFTC closed-loop", "closed_aftc", "closed_vec_aftc", TARGETS["closed_aftc"])):
        verdict = "met" if r[many] >= tgt else "missed"
        parts.append(f"the {what} target ({tgt:.0%}) is {verdict} per copy over {vec} "
                     f"copies ({r[many]:.1%}) and "
                     f"{'met' if r[single] >= tgt else 'missed'} by the single object "
                     f"({r[single]:.1%})")
    return ("In this run " + "; ".join(parts) + ". The objects over copies (the vector "
            "env, the controllers over copies on it) give the same numbers bit for bit as "
            "that many single envs and single controllers (tested). What limits each:")


def measure_ppo_vec_speed(n_envs: int = 16, timesteps: int = 4096, agent_hz: float | None = 100.0,
                          repeats: int = 1, **env_kwargs: Any) -> dict[str, Any]:
    """PPO agent steps per second on :func:`exo_gym.rl.make_sb3_vec_env` against SB3's
    ``make_vec_env`` with ``n_envs`` single envs, same settings, in one run.

    Both train the same PPO (``n_steps = 128`` per env, batch 256, 2 epochs, seed 0, one
    torch thread, CPU) on the same task: unit actions mapped to the torque limits, each
    held for ``1 / (dt * agent_hz)`` env steps, episode statistics by SB3's monitors.
    The two are timed in turn, ``repeats`` times each (median reported).

    Parameters
    ----------
    n_envs : int
        Copies (>= 1).
    timesteps : int
        Agent steps of each ``learn`` (>= 128 * n_envs, one rollout).
    agent_hz : float or None
        Agent rate (Hz); None: the env's.
    repeats : int
        Timed runs of each side (>= 1).
    **env_kwargs
        ``gym.make`` arguments of the env (default: ``duration=10.0``).

    Returns
    -------
    dict
        ``vec_steps_per_s``, ``dummy_steps_per_s``, ``ratio``, and the settings.
    """
    if (isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1
            or timesteps < 128 * n_envs or repeats < 1):
        raise ValueError(f"n_envs >= 1, timesteps >= 128 * n_envs and repeats >= 1 required, "
                         f"got n_envs={n_envs!r}, timesteps={timesteps!r}, repeats={repeats!r}")
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from exo_gym.rl import make_sb3_vec_env
    from exo_gym.rl.wrappers import make_agent_env

    torch.set_num_threads(1)
    kwargs = {"duration": 10.0, **env_kwargs}

    def fast() -> Any:
        return VecMonitor(make_sb3_vec_env("ExoFault-v0", n_envs, seed=0, agent_hz=agent_hz,
                                           **kwargs))

    def dummy() -> Any:
        return make_vec_env(lambda: make_agent_env(
            gym.make("ExoFault-v0", disable_env_checker=True, **kwargs), agent_hz),
            n_envs=n_envs, seed=0)

    rates: dict[str, list[float]] = {"vec": [], "dummy": []}
    for _ in range(repeats):
        for name, build in (("vec", fast), ("dummy", dummy)):
            venv = build()
            model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, n_epochs=2, seed=0,
                        device="cpu", verbose=0)
            t0 = time.perf_counter()
            model.learn(total_timesteps=timesteps)
            rates[name].append(model.num_timesteps / (time.perf_counter() - t0))
            venv.close()
    vec, dum = statistics.median(rates["vec"]), statistics.median(rates["dummy"])
    return {"vec_steps_per_s": vec, "dummy_steps_per_s": dum, "ratio": vec / dum,
            "n_envs": n_envs, "timesteps": timesteps, "agent_hz": agent_hz, "repeats": repeats}


def ppo_vec_row(r: dict[str, Any]) -> str:
    """perf.md's line for :func:`measure_ppo_vec_speed`."""
    hz = "the env's rate" if r["agent_hz"] is None else f"{r['agent_hz']:g} Hz"
    return (f"* PPO on `rl.make_sb3_vec_env` ({r['n_envs']} copies of the batched vector env) "
            f"trains at {r['vec_steps_per_s']:,.0f} agent steps/s against "
            f"{r['dummy_steps_per_s']:,.0f} on SB3's `make_vec_env` with {r['n_envs']} single "
            f"envs, same settings, in one run: {r['ratio']:.2f}x (goal 3x; agent at {hz}, "
            f"{r['timesteps']} agent steps per timed `learn`, rollouts and gradient updates "
            "included).")


def to_markdown(res: dict[str, Any], command: str) -> str:
    """Render a measurement as the text of ``perf.md``."""
    r, mach = res["ratio"], res["machine"]
    raw_ctrl = res["raw_mj_step_per_s"] / res["n_substeps"]
    vec = res["vec_envs"]
    def row(name: str, rate: float, ratio: float, target: float | None) -> str:
        t = f"{target:.0%}" if target is not None else ""
        ok = "" if target is None else ("met" if ratio >= target else "missed")
        return f"| {name} | {rate:,.0f} | {ratio:.1%} | {t} | {ok} |"

    lines = [
        "# exo_gym performance",
        "",
        f"Command: `{command}`",
        "",
        f"Machine: {mach['platform']}, {mach['processor']}, {mach['cpus']} CPUs; "
        f"Python {mach['python']}, MuJoCo {mach['mujoco']}, NumPy {mach['numpy']}, "
        f"exo_gym {mach['exo_gym']}; {mach['date']}.",
        "",
        f"Raw physics: {res['raw_mj_step_per_s']:,.0f} `mj_step`/s; with "
        f"{res['n_substeps']} physics steps per control step that is {raw_ctrl:,.0f} "
        "control steps/s, the reference for the ratios below. Rates are medians of "
        "repeated runs; each run is paired with a raw-physics run just before it and a "
        "ratio is the median of the pairs' ratios, so a burst of load from elsewhere "
        "moves both sides of a pair. The raw run steps the plant model alone (zero "
        "control) from the state the env resets to, over the same stretch of simulated "
        "time as the run it is paired with, because MuJoCo's cost per step depends on "
        "the state (the constraints in force). A vector-env measurement splits each "
        f"repeat into {VEC_CHUNKS} runs that continue one another, each paired with the "
        "raw run of the same window, repeated once per copy (as many control steps as "
        "the copies make together).",
        "",
        "| measurement | per second | ratio to raw physics | target | |",
        "|---|---:|---:|---:|---|",
        row("raw physics of one simulation left running 60 s and on (at rest on its "
            "joint limits), control steps", res["raw_at_rest_per_s"], r["raw_at_rest"], None),
        row("env.step, nominal, zero torque", res["env_nominal_per_s"], r["env_nominal"],
            TARGETS["env_nominal"]),
        row("env.step, nominal, through gym.make's wrappers", res["env_nominal_wrapped_per_s"],
            r["env_nominal_wrapped"], None),
        row("env.step, paper scenario", res["env_paper_per_s"], r["env_paper"], None),
        row(f"vector env ({res['vec_envs']} copies), nominal, zero torque, per copy",
            res["vec_nominal_per_s"], r["vec_nominal"], TARGETS["env_nominal"]),
        row(f"vector env ({res['vec_envs']} copies), paper scenario, per copy",
            res["vec_paper_per_s"], r["vec_paper"], None),
    ]
    for n in ("ctc", "smc", "pftc", "aftc"):
        tgt = TARGETS["closed_aftc"] if n == "aftc" else None
        lines.append(row(f"closed loop {n}", res[f"closed_{n}_per_s"], r[f"closed_{n}"], tgt))
    for n in ("ctc", "smc", "pftc", "aftc"):
        tgt = TARGETS["closed_aftc"] if n == "aftc" else None
        lines.append(row(f"closed loop {n} over the vector env ({vec} copies, "
                         f"`make_vector`), per copy", res[f"closed_vec_{n}_per_s"],
                         r[f"closed_vec_{n}"], tgt))
    single_aftc_us = 1e6 / res["closed_aftc_per_s"] - 1e6 / res["env_nominal_per_s"]
    vec_aftc_us = res["closed_vec_aftc_policy_us"]
    lines += [
        "",
        f"One `nominal.dynamics` call: {res['dynamics_us']:.1f} us "
        f"({r['dynamics_vs_mj_step']:.2f} raw `mj_step` calls); batched "
        f"(`nominal.dynamics_many` of {res['vec_envs']} states, the same bits): "
        f"{res['dynamics_many_us']:.1f} us per state.",
        "",
        f"Sweep (ctc, nominal, episodes of {res['sweep_episode_s']:g} s) as `run_sweep` runs "
        f"it, a controller's episodes together, up to {res['sweep_batch']} on one vector "
        f"env: {res['sweep_full_episodes']} episodes (two full jobs) make "
        f"{res['sweep1_episodes_per_s']:.2f} episodes/s with 1 worker (in the driver "
        f"process, one job after the other) and {res['sweep2_episodes_per_s']:.2f} with 2 "
        f"workers in steady state (a pool started beforehand; one job each): scaling "
        f"{r['sweep_scaling']:.2f}x (target {TARGETS['sweep_scaling']}x, "
        f"{'met' if r['sweep_scaling'] >= TARGETS['sweep_scaling'] else 'missed'}). "
        "The machine's own 2-process scaling, measured in the same run just before the "
        "sweeps of each worker count: raw physics (`mj_step` alone, no Python around "
        f"it, nothing shared) in two processes at once over {res['raw_scaling_s']:g} s "
        f"makes {res['raw2_processes_mj_step_per_s']:,.0f} `mj_step`/s, "
        f"{r['raw_scaling']:.2f}x one process alone "
        f"({res['raw1_process_mj_step_per_s']:,.0f}); the sweep's scaling is "
        f"{r['sweep_scaling_vs_raw']:.0%} of the machine's. The same two jobs timed one "
        "by one (`run_job`, one per worker, and one after the other in this process): a "
        f"job took {res['job_slowdown'] - 1:+.0%} longer with both workers busy than "
        f"alone, and the pair waited {res['job_wait'] - 1:.0%} for the slower job, so the "
        f"jobs scale {res['job_scaling']:.2f}x; the workers had the CPU for "
        f"{res['job_cpu_share']:.0%} of their jobs' time. "
        f"A sweep of {res['sweep_episodes']} episodes (one job, split in two halves for 2 "
        f"workers) makes {res['sweep1_small_episodes_per_s']:.2f} and "
        f"{res['sweep2_small_episodes_per_s']:.2f} episodes/s "
        f"({r['sweep_scaling_small']:.2f}x): a half job's copies share the vector env's "
        "fixed cost per step among half as many copies. The same "
        f"{res['sweep_episodes']} episodes one by one (`batch=1`) make "
        f"{res['sweep1_alone_episodes_per_s']:.2f} and "
        f"{res['sweep2_alone_episodes_per_s']:.2f} episodes/s ({r['sweep_scaling_alone']:.2f}x); "
        f"running them together gains {r['sweep_batch_gain']:.1f}x with 1 worker, with "
        "the same stored numbers. Starting the pool that `run_sweep` builds for itself "
        f"takes {res['sweep2_startup_s']:.1f} s (once per call; the first call of a "
        f"process also starts the forkserver: {res['sweep2_first_startup_s']:.1f} s in "
        f"all); counted in, the {res['sweep_full_episodes']}-episode sweep makes "
        f"{res['sweep2_cold_episodes_per_s']:.2f} episodes/s with 2 workers, "
        f"{r['sweep_scaling_cold']:.2f}x.",
        "",
        *([f"Quick leaderboard (`make run`: paper suite, 2 seeds, 4 s episodes, "
           f"{res['quick_policies']} policies, from an empty output directory): "
           f"{res['quick_s']:.0f} s (target under {QUICK_TARGET_S:.0f} s, "
           f"{'met' if res['quick_s'] < QUICK_TARGET_S else 'missed'}).", ""]
          if "quick_s" in res else []),
        "## Where the targets stand",
        "",
        _standing(res),
        "",
        f"* A single env.step costs {1e6 / res['env_nominal_per_s']:.0f} us against "
        f"{1e6 / raw_ctrl:.0f} us of physics: what is not `mj_step` is Python's per-call "
        "cost, spread over a dozen parts of 0.1-1 us each (action check and clipping, "
        "fault-engine calls, the `info` of ground truth the contract asks for, the "
        "observation with the reference, the multi-body ZMP, the cuff forces, rewards, "
        "support), with nothing large left to remove. 70 % would leave about 4 us for "
        "all of it. The vector env (`gym.make_vec`) pays that cost once per step for all "
        f"its copies: per copy a step costs {1e6 / res['vec_nominal_per_s']:.1f} us "
        f"({vec} copies), the plants stepped in one call to MuJoCo's batch "
        "API and the rest computed with numpy over the copies. The batch step of the "
        f"plants alone runs at {r['vec_physics']:.1%} of raw stepping "
        f"({1e6 / res['vec_physics_per_s']:.1f} us per copy), the floor under the "
        "vector env's ratio. Its ratio rises with the "
        "number of copies (fixed numpy call costs shared by more copies) and falls in "
        "the paper scenario, whose faults, noise and disturbance still run one fault "
        "engine per copy. The cost of gym.make's wrappers (order enforcing, passive env "
        "checker) is the difference of the first two rows; measured interleaved on a "
        "quiet machine it is 1-2 us per step, so a gap larger than that is load from "
        "elsewhere.",
        f"* A single AFTC's step (one `nominal.dynamics` call, its law, the observer, "
        f"FDI and friction fit) costs {single_aftc_us:.0f} us of Python, several times "
        "the env's. The AFTC over copies (`controllers.make_vector('aftc', venv)`) "
        "takes the (n, 38) observation and runs the same arithmetic on state arrays of "
        "shape (n, 7), with per-copy masks for the stance-switch, blanking, warm-up and "
        "FDI logic and the nominal model of every copy from one "
        f"`nominal.dynamics_many` call: its `predict` takes {vec_aftc_us:.1f} us per "
        f"copy and step ({vec} copies; the batched model alone "
        f"{res['dynamics_many_us']:.1f} us per state). The benchmark harness runs on these "
        "objects: `run_sweep` (leaderboards, `exo-gym bench`, tuning trials) puts the "
        "episodes of a policy with a form over copies that share "
        "its parameters and the env settings on one vector env, one copy per (scenario, "
        "seed), and records every copy as the single runner does (the same stored lines, "
        "tested). The oracles (their `observe_info` on the batched `info`) and the RL "
        "agents (`rl.load_policy_vector`) run over copies too; only factory policies "
        "(`module:function`) and the contact ground run one env per episode.",
        "* A sweep's episodes are independent processes' work: in steady state the "
        "2-worker rate is bounded by what the machine gives a second busy process, "
        f"measured above with raw MuJoCo stepping ({r['raw_scaling']:.2f}x in this run). "
        "The machine is a 2-vCPU VM shared with other jobs: a vCPU's speed moves from "
        "minute to minute, and two busy vCPUs are often each slower than one alone "
        f"(here a job took {res['job_slowdown'] - 1:+.0%} longer beside another while "
        f"the VM ran the workers {res['job_cpu_share']:.0%} of the time), which no code "
        "of a worker can change. With two full jobs, one per worker, the sweep also "
        f"waits for the slower of the two ({res['job_wait'] - 1:.0%} here): the same "
        "job's time varies from run to run on such a machine. Smaller jobs would balance "
        "better but share the vector env's fixed cost per step among fewer copies (the "
        "half-job row above). The jobs' scaling and the sweep's are measured minutes "
        "apart, so they differ by the machine's drift as well as by what the sweep adds "
        "to its jobs: the driver's part (planning, storing each line with fsync) and the "
        "pool's messages. After each batched job a "
        "worker hands the freed heap back to the system (`malloc_trim`), so its resident "
        "memory stays at one job's peak instead of growing from job to job. "
        "`run_sweep` with `workers > 1` also starts a "
        "forkserver (which imports the env and controllers once) and its workers, "
        "which then build their first env; that start-up, paid once per call (pass a "
        "`local_pool` as `executor` to share it), is reported apart above.",
        "",
    ]
    if "ppo_vec" in res:
        lines.insert(-1, ppo_vec_row(res["ppo_vec"]))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``exo-gym perf``."""
    import sys

    res = measure(args.repeats, args.steps, args.episodes, args.episode_s,
                  vec_envs=args.vec_envs)
    if not args.no_quick:
        res["quick_s"], res["quick_policies"] = time_quick_leaderboard()
    import importlib.util

    if importlib.util.find_spec("stable_baselines3") is not None:
        res["ppo_vec"] = measure_ppo_vec_speed()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = to_markdown(res, "exo-gym " + " ".join(sys.argv[1:]))
    (out / "perf.md").write_text(text)
    print(text)
    return 0
