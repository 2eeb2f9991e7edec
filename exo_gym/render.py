"""``exo-gym render``: a video (MP4 or GIF) of one episode under a controller.

Frames come from ``env.render()`` (MuJoCo's offscreen renderer; set ``MUJOCO_GL=egl``
on a machine without a display), sampled at ``--fps``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``exo-gym render``."""
    parser.add_argument("--policy", default="ctc", help="controller name (default ctc)")
    parser.add_argument("--scenario", default="nominal", help="scenario card name or path")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=4.0, help="episode length (s)")
    parser.add_argument("--fps", type=int, default=30, help="frames per second of the video")
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--out", default="scratch/render.mp4",
                        help="output file; .mp4 or .gif (default scratch/render.mp4)")


def render_episode(policy: str, scenario: str, seed: int, duration: float, fps: int,
                   width: int, height: int, out: Path) -> int:
    """Run one episode and write its video.

    Parameters
    ----------
    policy : str
        Controller name for :func:`exo_gym.controllers.make`.
    scenario : str
        Scenario name or path.
    seed : int
        Episode seed.
    duration : float
        Episode length (s).
    fps : int
        Video frame rate (frames/s), in [1, 120].
    width, height : int
        Frame size (px).
    out : Path
        ``.mp4`` or ``.gif`` file.

    Returns
    -------
    int
        Number of frames written.
    """
    if not 1 <= fps <= 120:
        raise ValueError(f"fps must be in [1, 120], got {fps}")
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"out must end in .mp4 or .gif, got {out}")
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym
    import imageio.v2 as imageio
    from tqdm import tqdm

    import exo_gym  # noqa: F401
    from exo_gym import controllers

    env = gym.make("ExoFault-v0", scenario=scenario, duration=duration, render_mode="rgb_array",
                   render_width=width, render_height=height)
    pol = controllers.make(policy, env)
    obs, info = env.reset(seed=seed)
    pol.reset(seed=seed)
    u: Any = env.unwrapped
    every = max(1, round(1.0 / (fps * u.dt)))
    frames: list[Any] = [env.render()]
    n = u.n_steps
    for k in tqdm(range(n), desc=f"render {policy}/{scenario}", unit="step", leave=False):
        action, _ = pol.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        pol.observe_info(info)
        if (k + 1) % every == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    env.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".gif":
        imageio.mimsave(out, frames, duration=1.0 / fps, loop=0)
    else:
        imageio.mimsave(out, frames, fps=fps)
    return len(frames)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``exo-gym render``."""
    n = render_episode(args.policy, args.scenario, args.seed, args.duration, args.fps,
                       args.width, args.height, Path(args.out))
    print(f"wrote {n} frames to {args.out}")
    return 0
