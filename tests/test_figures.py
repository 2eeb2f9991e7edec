"""Figures: the stance foot's frame on constructed and simulated walks, the desired ZMP
against the gait design, and every figure built from a small store (files written, axes
labelled with units)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from exo_gym.benchmark import figures
from exo_gym.benchmark.leaderboard import summarize
from exo_gym.benchmark.metrics import LOAD_SHARE_MIN, METRIC_NAMES
from exo_gym.benchmark.spec import EpisodeKey
from exo_gym.benchmark.stance_frame import (
    FootGeometry,
    ankles_on_contact,
    desired_zmp,
    stance_frame,
)
from exo_gym.benchmark.store import ResultStore, load_results

HEEL, TOE, STEP, DT, STRIDE, WEIGHT = 0.06, 0.2, 0.3, 0.01, 1.0, 900.0
UNITS = {"mm", "deg", "s", "N m", "N m/s", "N", "J", "1"}


def walk(n: int = 400) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """A constructed walk: the leading ankle 0.3 m further every half stride, double
    support for the first 20 % of each half (from the trailing heel), the ZMP 50 mm ahead
    of the leading ankle; each row's readings are those of one period before its time.
    Returns the trace and the leading ankle's x per row."""
    t = DT * np.arange(1, n + 1)
    r = t - DT
    half = np.floor(2 * r / STRIDE)
    ankle = STEP * half
    double = ((r / STRIDE) % 0.5) * 2 < 0.2
    lo = np.where(double, ankle - STEP - HEEL, ankle - HEEL)
    trace = {"time": t, "zmp": ankle + 0.05, "support": np.column_stack([lo, ankle + TOE]),
             "grf_z_n": np.full(n, WEIGHT)}
    return trace, ankle


def geometry() -> FootGeometry:
    grid = np.arange(200) / 200
    return FootGeometry(HEEL, TOE, STRIDE, DT, WEIGHT, grid, 0.1 * np.sin(2 * np.pi * grid))


def test_the_stance_frame_of_a_constructed_walk() -> None:
    trace, _ = walk()
    f = stance_frame(trace, geometry())
    assert np.allclose(f["zmp"], 0.05) and np.allclose(f["hi"], TOE)
    r = trace["time"] - DT
    double = ((r / STRIDE) % 0.5) * 2 < 0.2
    assert np.allclose(f["lo"][double], -STEP - HEEL) and np.allclose(f["lo"][~double], -HEEL)
    # The desired ZMP at the phase of the readings' instant, interpolated on the grid.
    assert np.allclose(f["desired"], 0.1 * np.sin(2 * np.pi * (r / STRIDE)), atol=2e-4)


def test_rows_without_load_or_without_the_frames_foot_have_no_zmp() -> None:
    trace, _ = walk()
    n = trace["time"].size
    trace["grf_z_n"][10:20] = 0.5 * LOAD_SHARE_MIN * WEIGHT
    r = trace["time"] - DT
    lead_right = (r / STRIDE) % 1.0 < 0.5
    double = ((r / STRIDE) % 0.5) * 2 < 0.2
    # The leading foot is down throughout, the trailing one in double support only;
    # in rows 130-139 (single support) the walker is in the air: no support.
    on = np.column_stack([lead_right | double, ~lead_right | double])
    flight = np.zeros(n, dtype=bool)
    flight[130:140] = True
    assert not double[flight].any()
    on[flight] = False
    trace["support"][flight] = np.nan
    trace["in_contact"] = on
    f = stance_frame(trace, geometry())
    assert np.isnan(f["zmp"][10:20]).all() and np.isfinite(f["hi"][10:20]).all()
    assert np.isnan(f["zmp"][flight]).all() and np.isnan(f["origin"][flight]).all()
    keep = np.ones(n, dtype=bool)
    keep[10:20] = keep[flight] = False
    assert np.allclose(f["zmp"][keep], 0.05)
    assert np.allclose(f["lo"][double], -STEP - HEEL) and np.allclose(f["hi"][keep], TOE)


def test_without_a_geometry_the_origin_is_the_supports_rear_edge() -> None:
    trace, _ = walk()
    f = stance_frame(trace, None)
    assert np.allclose(f["lo"], 0.0) and np.isnan(f["desired"]).all()
    assert np.allclose(f["zmp"], trace["zmp"] - trace["support"][:, 0])


def test_the_frame_is_the_simulated_stance_ankle_on_the_pinned_ground() -> None:
    import gymnasium as gym

    import exo_gym  # noqa: F401
    from exo_gym import controllers
    from exo_gym.benchmark.stance_frame import gait_geometry

    # The clock switch: the pinned foot is the foot whose heel strike began the half
    # stride at every row (with heel_strike="event" it trails through double support).
    kw = {"duration": 1.3, "heel_strike": "clock"}
    env = gym.make("ExoFault-v0", scenario="nominal", disable_env_checker=True, **kw)
    u = env.unwrapped
    policy = controllers.make("ctc", u)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    rows: dict[str, list] = {"time": [], "zmp": [], "support": []}
    ankles = []
    done = False
    while not done:
        ph = u.physics  # the stance foot at the instant the step starts from
        ankles.append(ph.data.xpos[ph.chain.body_id[f"foot_{ph.stance[0]}"]][0])
        obs, _, term, trunc, info = env.step(policy.predict(obs)[0])
        done = term or trunc
        for k in rows:
            rows[k].append(info[k])
    env.close()
    trace = {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    g = gait_geometry("ExoFault-v0", kw, "nominal", 0)
    assert g is not None
    f = stance_frame(trace, g)
    assert np.abs(f["origin"] - np.asarray(ankles)).max() < 1e-9
    assert trace["time"][-1] > 2 * 0.5 * g.stride_s  # two heel strikes crossed


def test_ankles_follow_the_feet_when_a_swing_foot_lands_early_or_a_toe_scuffs() -> None:
    # Right planted at 0, left (swing) lands early at 0.3 while the reference still has the
    # right leading, then the right leaves; later the right toe scuffs behind the left.
    right_on = [1, 1, 1, 1, 0, 0, 1, 0]
    left_on = [0, 0, 1, 1, 1, 1, 1, 1]
    on = np.array([right_on, left_on], dtype=bool).T
    r_ankle, l_ankle = 0.0, 0.3
    lo = np.where(on[:, 0], r_ankle - HEEL, l_ankle - HEEL)
    hi = np.where(on[:, 1], l_ankle + TOE, r_ankle + TOE)
    lead_right = np.array([1, 1, 1, 0, 0, 0, 0, 0], dtype=bool)
    a = ankles_on_contact(on, lo, hi, HEEL, TOE, lead_right)
    assert np.allclose(a[on[:, 0], 0], r_ankle) and np.allclose(a[on[:, 1], 1], l_ankle)
    assert np.isnan(a[~on[:, 0], 0]).all() and np.isnan(a[~on[:, 1], 1]).all()
    # Both down from the first row: the reference's leading foot is in front.
    both = np.ones((2, 2), dtype=bool)
    a = ankles_on_contact(both, np.full(2, -0.3 - HEEL), np.full(2, TOE), HEEL, TOE,
                          np.array([True, True]))
    assert np.allclose(a, [[0.0, -0.3], [0.0, -0.3]])


def test_the_frame_is_the_leading_ankle_on_the_contact_ground() -> None:
    import gymnasium as gym

    import exo_gym  # noqa: F401
    from exo_gym import controllers
    from exo_gym.benchmark.stance_frame import gait_geometry

    env = gym.make("ExoFaultContact-v0", scenario="nominal", duration=1.3,
                   disable_env_checker=True)
    u = env.unwrapped
    policy = controllers.make("ctc", u)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    stride, dt = u.reference.stride_time_s, u.dt
    rows: dict[str, list] = {"time": [], "zmp": [], "support": [], "in_contact": []}
    ankles = []
    done = False
    while not done:
        before = {side: u.physics.ankle_x(side) for side in ("right", "left")}
        obs, _, term, trunc, info = env.step(policy.predict(obs)[0])
        done = term or trunc
        for k in rows:
            rows[k].append(info[k])
        ankles.append(before["right" if ((info["time"] - dt) / stride) % 1 < 0.5 else "left"])
    env.close()
    trace = {k: np.asarray(v) for k, v in rows.items()}
    g = gait_geometry("ExoFaultContact-v0", {"duration": 1.3}, "nominal", 0)
    f = stance_frame(trace, g)
    framed = np.isfinite(f["origin"])
    assert framed.mean() > 0.95 and trace["in_contact"].all(axis=1).any()
    # Feet roll a little: the flat-foot ankle is within a millimetre.
    assert np.abs(f["origin"][framed] - np.asarray(ankles)[framed]).max() < 1e-3


def test_the_desired_zmp_is_the_designed_one_for_the_default_waist() -> None:
    from exo_gym.gait.design import zmp_reference
    from exo_gym.gait.reference import GaitReference
    from exo_gym.model.anthropometry import body_model

    ref = GaitReference(body_model())
    d = ref.design
    phase = np.arange(400) / 400
    z = desired_zmp(ref, phase)
    designed = zmp_reference((phase % 0.5) * 2, d.pattern.step, d.p_start)
    # The design iterates its pattern against this very ZMP: they differ by at most the
    # design's residual.
    assert np.abs(z - designed).max() <= d.zmp_error_max_m + 1e-3


LABELS = ("aftc", "pftc", "smc", "smc_oracle", "ctc")


def small_store(d: Path, n: int = 3000) -> None:
    """Five labels on ``paper`` (ExoFault-v0), seed 0 traced and seed 1 not: a
    constructed walk with a fault onset at 1 s; the PFTC falls at 2.5 s."""
    trace, ankle = walk(n)
    t = trace["time"]
    with ResultStore(d) as store:
        for k, label in enumerate(LABELS):
            q_ref = np.zeros((n, 7))
            q_ref[:, 0] = 0.05 * np.sin(2 * np.pi * t / STRIDE)
            q_true = q_ref + 0.002 * (k + 1)
            tr = {**trace, "q_ref": q_ref, "q_true": q_true,
                  "zmp": ankle + 0.02 * (k + 1), "torque_command": np.zeros((n, 7)),
                  "torque_delivered": np.zeros((n, 7)), "zmp_margin": np.full(n, 0.05),
                  "cuff_force_n": np.zeros((n, 4))}
            for seed in (0, 1):
                m = dict.fromkeys(METRIC_NAMES, 1.0 + k) | {
                    "fell": float(label == "pftc"), "diverged": 0.0, "policy_error": 0.0,
                    "time_to_fall_s": 2.5 if label == "pftc" else float("nan"),
                    "fdi_delay_s": float("nan")}
                key = EpisodeKey(label, "p" * 16, "paper", "s" * 12, seed, "0.1.0+abc", "e")
                waist = {"waist_profile": [0.05, 0.01 * k, 0.0, 0.0, 0.02]} if k % 2 else {}
                store.write(key, m, {"label": label, "oracle": label == "smc_oracle",
                                     "n_steps": n, "dt": DT, "env_id": "ExoFault-v0",
                                     "env_kwargs": waist,
                                     "fault_onsets": [["knee_r", 1.0, "actuator", "bias"]]},
                            trace=tr if seed == 0 else None)


def axes_of(fig) -> list:
    return [ax for ax in fig.axes if ax.get_visible() and ax.axison]


def has_unit(text: str) -> bool:
    """Whether an axis label ends with its unit in parentheses."""
    m = re.search(r"\(([^()]+)\)$", text)
    return bool(m) and (m.group(1) in UNITS or m.group(1).startswith(("% ", "share")))


def assert_units(fig, categorical_y: bool = False) -> None:
    """Every axis label of the figure ends with a unit, and there are x and y labels (no
    y label on a categorical axis: its tick labels name the categories)."""
    labels = [(ax.get_xlabel(), ax.get_ylabel()) for ax in axes_of(fig)]
    assert any(x for x, _ in labels) and (categorical_y or any(y for _, y in labels))
    for text in (t for pair in labels for t in pair if t):
        assert has_unit(text), text


def test_every_figure_builds_from_a_small_store_with_units(tmp_path: Path) -> None:
    small_store(tmp_path)
    results = load_results(tmp_path)
    paths = figures.make_figures(tmp_path, results, summarize(results, n_resamples=50))
    names = {p.name for p in paths}
    assert {"paper_fig1_zmp.png", "paper_fig2_waist.png", "metric_bars.png",
            "zmp_paper.png", "tracking_paper.png", "torque_paper.png"} <= names
    for p in paths:
        assert p.is_file() and p.stat().st_size > 10_000, p
    runs = figures._traces(tmp_path, results)["paper"]
    fig1 = figures.draw_paper_fig1("paper", runs)
    titles = [ax.get_title() for ax in fig1.axes]
    assert titles[:4] == ["aftc", "pftc", "smc", "smc_oracle\u2020"]  # the compared four
    ylabels = [ax.get_ylabel() for ax in fig1.axes if ax.get_ylabel()]
    assert "ZMP x from the stance ankle (mm)" in ylabels
    assert "ZMP minus desired ZMP (mm)" in ylabels
    assert_units(fig1)
    fig2 = figures.draw_paper_fig2("paper", runs)
    assert {ax.get_ylabel() for ax in fig2.axes} == {"desired waist angle (deg)",
                                                     "waist angle (deg)"}
    legend = [t.get_text() for t in fig2.axes[0].get_legend().get_texts()]
    assert legend[0].startswith("default") and any("tuned: pftc" in x for x in legend)
    assert_units(fig2)
    panels = figures.draw_zmp_panels("paper", runs)
    assert len([ax for ax in panels.axes if ax.get_title()]) == len(LABELS)
    assert_units(panels)
    # The PFTC fell at 2.5 s: its panel says so.
    pftc = next(ax for ax in panels.axes if ax.get_title() == "pftc")
    assert any("fell at 2.50 s" in t.get_text() for t in pftc.texts)
    for draw, ylabel in ((figures.draw_tracking_panels, "knee_r angle (deg)"),
                         (figures.draw_torque_panels, "knee_r torque command (N m)")):
        fig = draw("paper", runs, "knee_r")
        assert [ax.get_title() for ax in fig.axes] == ["aftc", "ctc", "pftc", "smc",
                                                       "smc_oracle\u2020"]
        assert fig.axes[0].get_ylabel() == ylabel
        assert_units(fig)
    bars = figures.draw_metric_bars(summarize(results, n_resamples=50))
    assert_units(bars, categorical_y=True)
    names = [t.get_text() for t in bars.axes[0].get_yticklabels()]
    assert names[-1] == "smc_oracle\u2020" and sorted(names) == sorted(
        [*LABELS[:3], "smc_oracle\u2020", "ctc"])
    for ax in axes_of(bars):
        assert "better" in ax.get_title()
    import matplotlib.pyplot as plt

    plt.close("all")


def test_the_paper_figures_fall_back_to_every_run_without_the_compared_labels(
        tmp_path: Path) -> None:
    small_store(tmp_path)
    runs = figures._traces(tmp_path, load_results(tmp_path))["paper"]
    fig = figures.draw_paper_fig1("paper", runs, labels=("aftc[paper]",))
    assert len([ax for ax in fig.axes if ax.get_title()]) == len(LABELS)
    import matplotlib.pyplot as plt

    plt.close("all")
