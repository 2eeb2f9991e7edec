"""Posture holds on the contact ground: does a controller keep a still posture on its feet?

Walking mixes everything; a hold isolates the ground. The controller sees a constant
reference (a posture, zero velocity and acceleration) and a fixed stance flag, and the
contact plant of ``ExoFaultContact-v0`` starts at rest in that posture. After 1 s a
30 N m torque pulse (one control period) hits the stance ankle. A hold is *stable* when,
from 0.5 s after the pulse on, the joint speeds stay below 1 rad/s and the posture error
below 1 deg (a sliding-mode controller's chattering, about 0.1 rad/s, passes; a diverging
hold reaches tens of rad/s).

Three holds:

* ``single right`` / ``single left``: one foot flat, the other leg lifted clear of the
  floor; the pinned model of the stance foot is then the exact plant (up to the
  contact's compliance).
* ``double``: both feet flat in the gait's early double-support posture (reference at
  4 % of the stride), stance flag on the trailing (loaded) foot, the other foot on the
  floor as the closed kinematic chain of double support makes it.

Run ``python -m exo_gym.benchmark.holds --out results/contact/holds.md``.
"""

from __future__ import annotations

import argparse
import platform
from pathlib import Path
from typing import Any

import numpy as np

from exo_gym.joints import JOINT_NAMES, N_JOINTS, Side

HOLDS: tuple[str, ...] = ("single right", "single left", "double")
ONE_LEG = {"right": np.deg2rad([3.0, 10.0, 15.0, 5.0, 30.0, 50.0, 5.0]),
           "left": np.deg2rad([3.0, 30.0, 50.0, 5.0, 10.0, 15.0, 5.0])}
DOUBLE_PHASE = 0.04
"""Stride fraction of the double-support posture (right heel strike at 0)."""


def hold(policy: str, which: str, *, defaults: bool = True, duration_s: float = 2.0,
         pulse_nm: float = 30.0, params: dict[str, Any] | None = None,
         params_path: str | Path | None = None) -> dict[str, Any]:
    """Run one posture hold.

    Parameters
    ----------
    policy : str
        Controller name (``exo_gym.controllers.make``).
    which : str
        One of :data:`HOLDS`.
    defaults : bool
        True: the controller's code defaults; False: its shipped parameter set for the
        contact ground (``envs/params/contact/<name>.yaml``).
    duration_s : float
        Hold length (s); the pulse comes at half of it.
    pulse_nm : float
        Torque pulse (N m) on the stance ankle for one control period.
    params : dict, optional
        Parameter overrides passed to ``controllers.make``.
    params_path : str or Path, optional
        Another parameter file (wins over ``defaults``).

    Returns
    -------
    dict
        ``max_speed_rad_s`` (after the pulse settles), ``error_deg`` (final posture
        error), ``foot_force_n`` (final, right/left), ``stable`` (bool).
    """
    from exo_gym import controllers
    from exo_gym.env.contact_env import ExoFaultContactEnv
    from exo_gym.env.exo_env import OBS_SIZE

    if which not in HOLDS:
        raise ValueError(f"which must be one of {HOLDS}, got {which!r}")
    # The pinned model of the stance flag, as the hold fixes it (the shared-support
    # model of double support follows the gait phase, which a hold does not have).
    env = ExoFaultContactEnv(scenario="nominal", duration=duration_s + 1.0,
                             terminate_on_fall=False, double_support="pinned")
    source = params_path if params_path is not None else not defaults
    pol = controllers.make(policy, env, params_path=source, **(params or {}))
    env.reset(seed=0)
    pol.reset(seed=0)
    ph = env.physics
    if which == "double":
        q0 = env.reference.evaluate(DOUBLE_PHASE * env.reference.stride_time_s)[0]
        stance: Side = "left"
        root: Side = "right"
    else:
        stance = root = "right" if which.endswith("right") else "left"
        q0 = ONE_LEG[stance]
    ph.reset(q0, np.zeros(N_JOINTS), root)
    s = env.observation_structure
    obs = np.zeros(OBS_SIZE)
    obs[s["q_ref"]] = q0
    obs[s["stance"]] = 1.0 if stance == "right" else 0.0
    ankle = JOINT_NAMES.index("ankle_r" if stance == "right" else "ankle_l")
    n = round(duration_s / env.dt)
    pulse_at = n // 2
    q_prev = ph.q()
    speeds = np.zeros(n)
    for k in range(n):
        q = ph.q()
        obs[s["q"]] = q
        obs[s["dq"]] = (q - q_prev) / env.dt
        q_prev = q
        action, _ = pol.predict(obs)
        if k == pulse_at:
            action = action.copy()
            action[ankle] += pulse_nm
        if not ph.step(action, np.zeros(N_JOINTS)):
            speeds[k:] = np.inf
            break
        speeds[k] = float(np.abs(obs[s["dq"]]).max())
    settle = pulse_at + round(0.5 / env.dt)
    max_speed = float(speeds[settle:].max())
    err = float(np.rad2deg(np.abs(ph.q() - q0).max()))
    env.close()
    return {"max_speed_rad_s": max_speed, "error_deg": err,
            "foot_force_n": ph.foot_force_n.copy(), "stable": max_speed < 1.0 and err < 1.0}


LEAK_PER_S = 5.0
"""``integral_leak`` (1/s) of the extra PFTC/AFTC rows of :func:`table`."""


def table(policies: list[str], progress: bool = True) -> str:
    """Markdown table of every hold for every policy: code defaults, the sets tuned on the
    contact ground (``envs/params/contact``) and on ExoFault-v0 (``envs/params``), and for
    the integral sliding-mode controllers the code defaults with ``integral_leak``."""
    from tqdm import tqdm

    from exo_gym import controllers

    jobs: list[tuple[str, bool, dict[str, Any], str | Path | None, str]] = []
    for p in policies:
        pinned = controllers.shipped_param_path(p)
        jobs += [(p, True, {}, None, "code defaults"),
                 (p, False, {}, None, "contact set")]
        if pinned is not None:
            jobs.append((p, False, {}, pinned, "pinned set"))
        if p in ("pftc", "aftc"):
            jobs.append((p, True, {"integral_leak": LEAK_PER_S}, None,
                         f"code defaults, integral_leak {LEAK_PER_S:g}/s"))
    rows = []
    for p, d, extra, path, label in tqdm(jobs, desc="holds", disable=not progress):
        cells = []
        for which in HOLDS:
            r = hold(p, which, defaults=d, params=extra, params_path=path)
            mark = "stable" if r["stable"] else "**unstable**"
            cells.append(f"{mark} ({r['max_speed_rad_s']:.3g} rad/s, {r['error_deg']:.3g} deg)")
        rows.append(f"| {p} | {label} | " + " | ".join(cells) + " |")
    head = ("| controller | parameters | " + " | ".join(HOLDS) + " |\n|---|---|"
            + "---|" * len(HOLDS))
    return head + "\n" + "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    """Command line: write the holds table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", action="append", default=None,
                        help="controller (repeatable; default ctc, smc, pftc, aftc)")
    parser.add_argument("--out", default="results/contact/holds.md")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    import mujoco

    import exo_gym

    policies = args.policy or ["ctc", "smc", "pftc", "aftc"]
    body = table(policies, progress=not args.no_progress)
    cmd = "python -m exo_gym.benchmark.holds" + "".join(f" --policy {p}" for p in args.policy or [])
    text = (f"# Posture holds on the contact ground\n\nCommand: `{cmd} --out {args.out}`\n\n"
            f"exo_gym {exo_gym.__version__}, MuJoCo {mujoco.__version__}, "
            f"{platform.platform()}.\n\n"
            "Each cell: stable or unstable, the largest joint speed 0.5-1 s after a 30 N m "
            "pulse on the stance ankle, the final posture error. See "
            "`exo_gym/benchmark/holds.py` for the protocol.\n\n" + body + "\n")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
