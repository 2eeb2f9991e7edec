"""``exo-gym render``: a video (MP4 or GIF) of one episode under any policy.

The policy is any the benchmark takes (a built-in controller, a registered or
entry-point name, ``path/to/file.py:factory``, ``module:factory`` or ``sb3:<agent>``,
each optionally with ``?key=value`` parameters), built by
:func:`exo_gym.benchmark.episode.make_policy` on an env with the settings its parameter
set comes with (a built-in controller's tuned waist profile), as in a benchmark episode.
Frames come from ``env.render()`` (MuJoCo's offscreen renderer; set ``MUJOCO_GL=egl``
on a machine without a display), sampled at ``--fps``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

ENV_ID = "ExoFault-v0"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``exo-gym render``."""
    parser.add_argument("--policy", default="ctc",
                        help="policy: a controller name, a registered or entry-point name, "
                             "path/to/file.py:factory, module:factory or sb3:AGENT, "
                             "optionally NAME?key=value&key=value (default ctc)")
    parser.add_argument("--scenario", default="nominal", help="scenario card name or path")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=4.0, help="episode length (s)")
    parser.add_argument("--fps", type=int, default=30, help="frames per second of the video")
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--out", default="scratch/render.mp4",
                        help="output file; .mp4 or .gif (default scratch/render.mp4)")
    parser.add_argument("--trust-pickle", action="store_true",
                        help="allow an SB3 .zip agent, which unpickles (can run code)")


def _check(seed: int, duration: float, fps: int, width: int, height: int, out: Path) -> None:
    """One-line ValueErrors for out-of-range options (before any work)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    if not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if not 1 <= fps <= 120:
        raise ValueError(f"fps must be in [1, 120], got {fps}")
    for name, px in (("width", width), ("height", height)):
        if not 16 <= px <= 4096:
            raise ValueError(f"{name} must be in [16, 4096] px, got {px}")
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"out must end in .mp4 or .gif, got {out}")


def render_episode(policy: str, scenario: str, seed: int, duration: float, fps: int,
                   width: int, height: int, out: Path, *, trust_pickle: bool = False) -> int:
    """Run one episode and write its video.

    Parameters
    ----------
    policy : str
        A policy spec (:meth:`exo_gym.benchmark.PolicySpec.parse`): a controller name, a
        registered or entry-point name, ``file.py:factory``, ``module:factory`` or
        ``sb3:<agent>``, optionally with ``?key=value`` parameters.
    scenario : str
        Scenario name or path.
    seed : int
        Episode seed (env and policy), >= 0.
    duration : float
        Episode length (s), > 0.
    fps : int
        Video frame rate (frames/s), in [1, 120].
    width, height : int
        Frame size (px), in [16, 4096].
    out : Path
        ``.mp4`` or ``.gif`` file.
    trust_pickle : bool
        Allow an SB3 ``.zip`` agent (it loads by unpickling, which can run code).

    Returns
    -------
    int
        Number of frames written: the first, then one every ``round(1 / (fps dt))`` steps.
    """
    _check(seed, duration, fps, width, height, out)
    from exo_gym.benchmark.commands_bench import with_trust
    from exo_gym.benchmark.episode import make_policy, policy_env_kwargs
    from exo_gym.benchmark.spec import SB3_PREFIX, PolicySpec

    spec = with_trust(PolicySpec.parse(policy), trust_pickle)
    if not spec.name.startswith(SB3_PREFIX):
        from exo_gym.controllers import lookup

        lookup(spec.name)  # an unknown name fails here, before the env is built
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym
    import imageio.v2 as imageio
    from tqdm import tqdm

    import exo_gym  # noqa: F401
    from exo_gym.controllers.protocol import check_policy, observe_info

    env = gym.make(ENV_ID, **{**policy_env_kwargs(spec), "scenario": scenario,
                              "duration": duration, "render_mode": "rgb_array",
                              "render_width": width, "render_height": height})
    try:
        pol = make_policy(spec, env)
        check_policy(pol, spec.name)
        obs, info = env.reset(seed=seed)
        pol.reset(seed=seed)
        u: Any = env.unwrapped
        every = max(1, round(1.0 / (fps * u.dt)))
        frames: list[Any] = [env.render()]
        label = getattr(pol, "name", None) or spec.label
        for k in tqdm(range(u.n_steps), desc=f"render {label}/{scenario}", unit="step",
                      leave=False):
            action, _ = pol.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            observe_info(pol, info)
            if (k + 1) % every == 0:
                frames.append(env.render())
            if terminated or truncated:
                break
    finally:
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
                       args.width, args.height, Path(args.out),
                       trust_pickle=args.trust_pickle)
    print(f"wrote {n} frames to {args.out}")
    return 0
