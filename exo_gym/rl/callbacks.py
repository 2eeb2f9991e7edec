"""Training callbacks: progress bar, periodic evaluation (CSV) and resumable checkpoints.

Evaluation and checkpoints run at the start of a rollout, when every collected step has
been trained on (PPO: after each update; SAC/TD3: after each ``train_freq`` cycle), so a
checkpoint holds a consistent (model, statistics, step counter) triple and a resumed run
neither repeats nor skips an update.
"""

from __future__ import annotations

import csv
import json
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from exo_gym.rl.plateau import PlateauRule
from exo_gym.rl.policy import OBS_NORM_FILE, ObsNormalizer

EVAL_COLUMNS: tuple[str, ...] = ("agent_steps", "env_steps", "wall_time_s", "mean_return",
                                 "std_return", "mean_episode_time_s", "fell_fraction",
                                 "n_episodes")
CHECKPOINT_DIR = "checkpoint"
STATE_FILE = "state.json"


class ProgressBar(BaseCallback):
    """A tqdm bar over agent steps (SB3's own bar needs ``rich``, which is optional here)."""

    def __init__(self, total: int, initial: int = 0) -> None:
        super().__init__()
        self.total, self.initial = int(total), int(initial)
        self._bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=self.total, initial=self.initial, unit="step",
                         mininterval=1.0 if sys.stderr.isatty() else 30.0,
                         dynamic_ncols=True, desc="agent steps")

    def _on_step(self) -> bool:
        if self._bar is not None:
            self._bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


def run_episodes(predict: Callable[[np.ndarray], np.ndarray], env: Any,
                 episodes: Sequence[tuple[str, int]]) -> list[dict[str, float]]:
    """Roll out deterministic episodes on an agent env with forced (scenario, seed) pairs.

    Parameters
    ----------
    predict : callable
        Observation (n_obs,) -> unit action (7,).
    env : gymnasium.Env
        Agent env (:func:`exo_gym.rl.wrappers.make_agent_env` over a ``TuneSuiteEnv``).
    episodes : sequence of (scenario name, episode seed)

    Returns
    -------
    list of dict
        ``return``, ``episode_time_s`` (env time reached, s), ``fell`` (0 or 1) per episode.
    """
    out = []
    for name, seed in episodes:
        obs, _ = env.reset(options={"scenario": name, "episode_seed": int(seed)})
        total, info = 0.0, {}
        while True:
            obs, reward, terminated, truncated, info = env.step(predict(obs))
            total += float(reward)
            if terminated or truncated:
                break
        out.append({"return": total, "episode_time_s": float(info["time"]),
                    "fell": float(bool(info["fell"]))})
    return out


def run_episodes_vec(predict: Callable[[np.ndarray], np.ndarray], venv: Any,
                     seeds: Sequence[int]) -> list[dict[str, float]]:
    """:func:`run_episodes` over the copies of an SB3 vector env: every copy runs its
    first episode from its own seed, all at once, deterministic.

    Parameters
    ----------
    predict : callable
        Observations (n, n_obs) -> unit actions (n, 7).
    venv : ExoSB3VecEnv
        :func:`exo_gym.rl.make_sb3_vec_env` with one copy per episode (its scenario
        set per copy), ``info_keys`` holding ``time`` and ``fell``.
    seeds : sequence of int
        Episode seed of each copy.

    Returns
    -------
    list of dict
        As :func:`run_episodes`, in copy order; ``return`` sums the copy's rewards (the
        float32 rewards of SB3's interface, summed in float64).
    """
    n = int(venv.num_envs)
    if len(seeds) != n:
        raise ValueError(f"seeds must hold one seed per copy ({n}), got {len(seeds)}")
    venv.seed_copies(seeds)
    obs = venv.reset()
    total = np.zeros(n)
    ended = np.zeros(n, dtype=bool)
    out: list[dict[str, float]] = [{} for _ in range(n)]
    while not ended.all():
        obs, reward, done, infos = venv.step(predict(obs))
        total[~ended] += reward[~ended]
        for i in np.flatnonzero(done & ~ended).tolist():
            out[i] = {"return": float(total[i]), "episode_time_s": float(infos[i]["time"]),
                      "fell": float(bool(infos[i]["fell"]))}
        ended |= done
    return out


class Checkpointer(BaseCallback):
    """Evaluate and checkpoint every ``freq`` agent steps (and once at the start).

    Parameters
    ----------
    run_dir : Path
        Run directory (``checkpoint/``, ``eval.csv``).
    freq : int
        Agent steps between checkpoints.
    eval_freq : int
        Agent steps between evaluations (0: none).
    evaluate : callable, optional
        ``model -> list of per-episode dicts`` (see :func:`run_episodes`).
    save_replay_buffer : bool
        Keep the replay buffer in checkpoints (off-policy algorithms).
    wall_time_offset : float
        Training wall time (s) of earlier sessions of this run.
    hold_k : int
        Env steps per agent step (at most; fewer when an episode ends inside a hold).
    env_steps_offset : int
        Env steps of earlier sessions of this run.
    plateau : PlateauRule, optional
        Stop training once the evaluation curve (all of ``eval.csv``) has plateaued
        (:mod:`exo_gym.rl.plateau`); :attr:`stopped` then says ``"plateau"``.
    """

    def __init__(self, run_dir: Path, freq: int, eval_freq: int,
                 evaluate: Callable[[Any], list[dict[str, float]]] | None,
                 save_replay_buffer: bool, wall_time_offset: float, hold_k: int,
                 env_steps_offset: int = 0, plateau: PlateauRule | None = None) -> None:
        super().__init__()
        if freq < 1:
            raise ValueError(f"checkpoint_freq must be >= 1 agent steps, got {freq}")
        if eval_freq < 0:
            raise ValueError(f"eval_freq must be >= 0 agent steps, got {eval_freq}")
        self.run_dir = Path(run_dir)
        self.freq, self.eval_freq = int(freq), int(eval_freq)
        self.evaluate = evaluate
        self.save_buffer = save_replay_buffer
        self.offset = float(wall_time_offset)
        self.k = int(hold_k)
        self.env_steps = int(env_steps_offset)
        self._t0 = time.perf_counter()
        self._last_ckpt = -1
        self.last_eval = -1
        self.plateau = plateau
        self.stopped: str | None = None

    def wall_time(self) -> float:
        """Training wall time of the run so far (s), across sessions."""
        return self.offset + time.perf_counter() - self._t0

    def _on_training_start(self) -> None:
        n = self.model.num_timesteps
        state = read_state(self.run_dir)
        self._last_ckpt = n
        self.last_eval = int(state["last_eval"]) if state and "last_eval" in state else -1

    def _on_rollout_start(self) -> None:
        n = self.model.num_timesteps
        if self.evaluate is not None and self.eval_freq and (
                self.last_eval < 0 or n - self.last_eval >= self.eval_freq):
            self.eval_now()
        if n - self._last_ckpt >= self.freq:
            self.save(done=False)

    def _on_step(self) -> bool:
        # Exact env-step count: the hold reports how many env steps each agent step took.
        for info in self.locals.get("infos", ()):
            self.env_steps += int(info.get("hold_steps", 1))
        # A plateau seen at the rollout's start ends training at its first step (that
        # step is not trained on; the checkpoint is the model evaluated).
        return self.stopped is None

    def eval_now(self) -> None:
        """Evaluate the current model and append a row to ``eval.csv``."""
        if self.evaluate is None:
            return
        n = self.model.num_timesteps
        rows = self.evaluate(self.model)
        rets = np.array([r["return"] for r in rows])
        row = {"agent_steps": n, "env_steps": self.env_steps,
               "wall_time_s": round(self.wall_time(), 2),
               "mean_return": float(rets.mean()), "std_return": float(rets.std()),
               "mean_episode_time_s": float(np.mean([r["episode_time_s"] for r in rows])),
               "fell_fraction": float(np.mean([r["fell"] for r in rows])),
               "n_episodes": len(rows)}
        path = self.run_dir / "eval.csv"
        new = not path.is_file()
        with path.open("a", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=EVAL_COLUMNS)
            if new:
                w.writeheader()
            w.writerow(row)
        self.last_eval = n
        if self.plateau is not None:
            import pandas as pd

            e = pd.read_csv(path)
            if self.plateau.plateaued(e["mean_return"].tolist(), e["env_steps"].tolist()):
                self.stopped = "plateau"

    def save(self, done: bool) -> None:
        """Write the checkpoint atomically (a temporary directory, then renames)."""
        n = self.model.num_timesteps
        tmp = self.run_dir / (CHECKPOINT_DIR + ".tmp")
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir(parents=True)
        self.model.save(tmp / "model.zip")
        model: Any = self.model
        if self.save_buffer and getattr(model, "replay_buffer", None) is not None:
            model.save_replay_buffer(tmp / "replay_buffer.pkl")
        venv = self.model.get_vec_normalize_env()
        if venv is not None:
            venv.save(str(tmp / "vecnormalize.pkl"))
            ObsNormalizer.from_vecnormalize(venv).save(tmp / OBS_NORM_FILE)
        state: dict[str, Any] = {"num_timesteps": n, "env_steps": self.env_steps,
                                 "wall_time_s": self.wall_time(), "done": done,
                                 "last_eval": self.last_eval, "hold_k": self.k}
        if self.stopped is not None:
            state["stopped"] = self.stopped
        (tmp / STATE_FILE).write_text(json.dumps(state, indent=1) + "\n", encoding="utf-8")
        final, old = self.run_dir / CHECKPOINT_DIR, self.run_dir / (CHECKPOINT_DIR + ".old")
        if old.exists():
            shutil.rmtree(old)
        if final.exists():
            final.rename(old)
        tmp.rename(final)
        if old.exists():
            shutil.rmtree(old)
        self._last_ckpt = n


def checkpoint_dir(run_dir: Path) -> Path | None:
    """The run's complete checkpoint (``checkpoint/``, or ``.old`` after an interrupted swap)."""
    for name in (CHECKPOINT_DIR, CHECKPOINT_DIR + ".old"):
        d = Path(run_dir) / name
        if (d / STATE_FILE).is_file():
            return d
    return None


def read_state(run_dir: Path) -> dict[str, Any] | None:
    """The checkpoint's ``state.json`` (None without a checkpoint)."""
    d = checkpoint_dir(run_dir)
    if d is None:
        return None
    state: dict[str, Any] = json.loads((d / STATE_FILE).read_text(encoding="utf-8"))
    return state
