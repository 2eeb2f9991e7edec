"""Figure: how the foot load passes from one foot to the other on the contact ground.

One controller walks the start of ``nominal`` on ``ExoFaultContact-v0`` twice, with the
shared-support model of double support and with the pinned hand-over
(``double_support="shared"`` / ``"pinned"``, :mod:`exo_gym.env.support`). The figure
shows each foot's vertical reaction and, for the shared model, the designed split
(``support_share`` of the total reaction) it was asked for.

Run ``python -m exo_gym.benchmark.support_figure --out results/contact/figures/double_support.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_POLICY = "ctc"
DEFAULT_PARAMS = "envs/params/contact/ctc.yaml"


def walk_forces(policy: str, params_path: str | bool, double_support: str,
                duration_s: float) -> dict[str, Any]:
    """Foot reactions along one ``nominal`` episode.

    Parameters
    ----------
    policy : str
        Controller name.
    params_path : str or bool
        Its parameter file (``controllers.make``'s ``params_path``).
    double_support : {"shared", "pinned"}
        The env's model of double support.
    duration_s : float
        Episode length (s).

    Returns
    -------
    dict
        ``time`` (N,) s, ``force`` (N, 2) N (right, left), ``share`` (N,) leading-foot
        share, ``lead_right`` (N,) bool (the right foot leads the current step), ``fell``.
    """
    import gymnasium as gym

    import exo_gym  # noqa: F401  (registers the environments)
    from exo_gym import controllers

    env_kw = dict(controllers.env_overrides(policy, params_path)
                  if isinstance(params_path, str) else {})
    env = gym.make("ExoFaultContact-v0", scenario="nominal", duration=duration_s,
                   double_support=double_support, **env_kw)
    pol = controllers.make(policy, env.unwrapped, params_path=params_path)
    obs, info = env.reset(seed=0)
    pol.reset(seed=0)
    t, f, share, lead = [], [], [], []
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(pol.predict(obs)[0])
        done = term or trunc
        t.append(info["time"])
        f.append(info["foot_force_n"])
        share.append(info["support_share"])
        lead.append(info["phase"] < 0.5)
    env.close()
    return {"time": np.array(t), "force": np.array(f), "share": np.array(share),
            "lead_right": np.array(lead), "fell": bool(info["fell"])}


def plot(out: str | Path, policy: str = DEFAULT_POLICY, params_path: str | bool = DEFAULT_PARAMS,
         duration_s: float = 2.5) -> Path:
    """Draw the two walks into ``out`` (PNG).

    Parameters
    ----------
    out : str or Path
        Output file.
    policy, params_path : str
        The controller and its parameter set.
    duration_s : float
        Length (s) of each walk.

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {m: walk_forces(policy, params_path, m, duration_s) for m in ("shared", "pinned")}
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.2), sharex=True)
    for ax, (mode, r) in zip(axes, runs.items(), strict=True):
        t, f = r["time"], r["force"]
        ax.plot(t, f[:, 0], color="tab:blue", lw=1.0, label="right foot")
        ax.plot(t, f[:, 1], color="tab:orange", lw=1.0, label="left foot")
        if mode == "shared":
            total = f.sum(axis=1)
            ds = r["share"] > 0.0
            lead_load = np.where(ds, r["share"] * total, np.nan)
            right = np.where(r["lead_right"], lead_load, total - lead_load)
            ax.plot(t, np.where(ds, right, np.nan), "--", color="tab:blue", lw=1.0,
                    label="designed split")
            ax.plot(t, np.where(ds, total - right, np.nan), "--", color="tab:orange", lw=1.0)
        end = "fell" if r["fell"] else "walking"
        ax.set_title(f"double_support=\"{mode}\" ({policy}, {end} at {t[-1]:.2f} s)",
                     fontsize=10)
        ax.set_ylabel("vertical reaction (N)")
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """Command line: ``--out FILE [--policy NAME] [--params FILE] [--duration S]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/contact/figures/double_support.png")
    parser.add_argument("--policy", default=DEFAULT_POLICY)
    parser.add_argument("--params", default=DEFAULT_PARAMS)
    parser.add_argument("--duration", type=float, default=2.5)
    a = parser.parse_args(argv)
    print(plot(a.out, a.policy, a.params, a.duration))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
