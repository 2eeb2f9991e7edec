"""Double support on the contact ground: closed-chain reference and shared-support model.

The theory these tests check (exo_gym/env/support.py):

* the closed-chain reference is the designed one when the feet are where the design put
  them, and otherwise puts both feet flat on the floor at the actual step, stationary,
  with velocities and accelerations that are the time derivatives of the positions;
* for a motion the closed chain can make, the trailing-pinned model with the leading
  foot's share and the leading-pinned model with the trailing foot's share give the same
  torque, so the feed-forward does not depend on the blend weight;
* the designed share runs from 0 at heel strike to 1 at lift-off.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import exo_gym  # noqa: F401  (registers the environments)
from exo_gym import controllers
from exo_gym.env.support import (
    HANDOVER_START,
    SharedSupportDynamics,
    SoleLoad,
    Support,
    blend_weight,
    close_reference,
    share_table,
    support_loads,
)
from exo_gym.gait import GaitReference
from exo_gym.gait.design import DOUBLE
from exo_gym.gait.kinematics import points, swing_foot
from exo_gym.gait.pattern import Lengths
from exo_gym.joints import Side, other_side
from exo_gym.model.anthropometry import body_model
from exo_gym.model.builder import compile_pair

BODY = body_model()
REF = GaitReference(BODY)
TABLE = share_table(REF)
LENGTHS = Lengths(BODY.thigh_m, BODY.shank_m, BODY.ankle_height_m, BODY.heel_m, BODY.toe_m)
S_RATE = 2.0 / REF.stride_time_s


def _nominal() -> SharedSupportDynamics:
    from exo_gym.model.builder import JointParams

    jp = JointParams()
    return SharedSupportDynamics(compile_pair(BODY, joints=jp, friction=False,
                                              timestep_s=0.0005),
                                 jp.torque_limits(), BODY.heel_m, BODY.toe_m)


def _ds_time(lead: Side, s: float) -> float:
    """Time of half-phase ``s`` of the double support led by ``lead``."""
    return ((0.0 if lead == "right" else 0.5) + 0.5 * s) * REF.stride_time_s


def test_share_runs_from_the_trailing_to_the_leading_foot() -> None:
    a = TABLE.alpha
    assert a[0] == pytest.approx(0.0, abs=1e-12)
    assert a[-1] == pytest.approx(1.0, abs=1e-12)
    assert (np.diff(a) >= -1e-12).all()
    for lead in ("right", "left"):
        f = TABLE.force[lead]
        # The support carries the weight, on average, within the CoM's vertical
        # acceleration over double support (a few tenths of g).
        mg = 9.81 * sum(seg.mass_kg for seg in BODY.segments.values())
        assert 0.8 * mg < f[:, 1].mean() < 1.3 * mg
        assert (f[:, 1] > 0).all()


def test_blend_weight_is_zero_until_the_handover_and_one_at_lift_off() -> None:
    grid = np.linspace(0.0, 1.0, 401)
    g = np.array([blend_weight(float(a)) for a in grid])
    assert (g[grid <= HANDOVER_START] == 0.0).all()
    assert g[-1] == pytest.approx(1.0)
    assert (np.diff(g) >= 0.0).all()


@pytest.mark.parametrize("lead", ["right", "left"])
@pytest.mark.parametrize("s", [0.0, 0.03, 0.1, 0.17, DOUBLE - 1e-6])
def test_closed_reference_is_the_design_at_the_designed_step(lead: Side, s: float) -> None:
    q, dq, ddq = REF.evaluate(_ds_time(lead, s))
    out = close_reference(q, dq, ddq, lead, s, S_RATE, TABLE.step, LENGTHS)
    assert out is not None
    for a, b in zip(out, (q, dq, ddq), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-7)


@pytest.mark.parametrize("lead", ["right", "left"])
@pytest.mark.parametrize("gap", [-0.03, 0.02])
def test_closed_reference_puts_both_feet_flat_and_still_at_the_actual_step(lead: Side,
                                                                             gap: float) -> None:
    trail = other_side(lead)
    step = TABLE.step + gap
    k = lead[0]
    for s in (0.02, 0.1, 0.18):
        t = _ds_time(lead, s)
        q, dq, ddq = close_reference(*REF.evaluate(t), lead, s, S_RATE, step, LENGTHS)
        pts = points(q, trail, 0.0, BODY)
        np.testing.assert_allclose(pts[f"ankle_{k}"], [step, BODY.ankle_height_m], atol=1e-9)
        sw = swing_foot(q, dq, trail, BODY)
        assert sw["pitch"] == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(sw["ankle_velocity"], 0.0, atol=1e-9)
        assert sw["pitch_rate"] == pytest.approx(0.0, abs=1e-12)
        # Velocities and accelerations are the time derivatives of the positions.
        h = 1e-5
        plus = close_reference(*REF.evaluate(t + h), lead, s + S_RATE * h, S_RATE, step,
                               LENGTHS)
        minus = close_reference(*REF.evaluate(t - h), lead, s - S_RATE * h, S_RATE, step,
                                LENGTHS)
        np.testing.assert_allclose((plus[0] - minus[0]) / (2 * h), dq, atol=1e-5)
        np.testing.assert_allclose((plus[1] - minus[1]) / (2 * h), ddq, atol=1e-3)


def test_closed_reference_fades_in_with_the_leading_weight() -> None:
    lead: Side = "right"
    s = 0.05
    q, dq, ddq = REF.evaluate(_ds_time(lead, s))
    full = close_reference(q, dq, ddq, lead, s, S_RATE, TABLE.step + 0.02, LENGTHS)
    half = close_reference(q, dq, ddq, lead, s, S_RATE, TABLE.step + 0.02, LENGTHS,
                           lead_weight=0.5)
    il = [1, 2, 3]
    np.testing.assert_allclose(half[0][il], 0.5 * (full[0][il] + q[il]), atol=1e-12)


@pytest.mark.parametrize("lead", ["right", "left"])
@pytest.mark.parametrize("s", [0.02, 0.08, 0.15, 0.195])
def test_feedforward_does_not_depend_on_the_blend(lead: Side, s: float) -> None:
    nominal = _nominal()
    q, dq, ddq = REF.evaluate(_ds_time(lead, s))
    _, on_lead, on_trail = support_loads(TABLE, lead, s, TABLE.step, 1.0)
    taus = []
    for g in (0.0, 0.3, 1.0):
        nominal.support = Support(lead, g, on_lead, on_trail)
        m, h = nominal.dynamics(q, dq, "right")
        taus.append(m @ ddq + h)
    # The design's double support is a closed chain to round-off; the torques agree to
    # a small fraction of the torques themselves (tens of N m).
    for tau in taus[1:]:
        np.testing.assert_allclose(tau, taus[0], atol=0.05)
    # The stance argument does not matter while the support model is set.
    m2, h2 = nominal.dynamics(q, dq, "left")
    np.testing.assert_allclose(m2 @ ddq + h2, taus[-1], atol=1e-9)


def test_full_reaction_on_the_other_sole_turns_one_pinned_model_into_the_other() -> None:
    """Pinned at the trailing foot with no load equals pinned at the leading foot with
    the whole support reaction (force at the reference's ZMP) on the trailing sole."""
    nominal = _nominal()
    lead: Side = "right"
    trail = other_side(lead)
    for s in (0.05, 0.12):
        q, dq, ddq = REF.evaluate(_ds_time(lead, s))
        m_t, h_t = nominal.pinned(q, dq, trail)
        f = np.array([np.interp(s, TABLE.s, TABLE.force[lead][:, k]) for k in (0, 1)])
        z = float(np.interp(s, TABLE.s, TABLE.zmp[lead]))
        m_l, h_l = nominal.pinned(q, dq, lead, SoleLoad(trail, z, f))
        np.testing.assert_allclose(m_l @ ddq + h_l, m_t @ ddq + h_t, atol=0.05)


def test_double_support_option_is_validated_and_reported() -> None:
    with pytest.raises(ValueError, match="double_support must be one of"):
        gym.make("ExoFaultContact-v0", double_support="welded")
    env = gym.make("ExoFaultContact-v0", duration=0.3)
    u = env.unwrapped
    assert isinstance(u.nominal, SharedSupportDynamics)
    pol = controllers.make("ctc", u)
    obs, info = env.reset(seed=0)
    pol.reset(seed=0)
    shares, blends = [], []
    for _ in range(300):
        obs, *_, info = env.step(pol.predict(obs)[0])
        shares.append(info["support_share"])
        blends.append(info["support_blend"])
    shares, blends = np.array(shares), np.array(blends)
    # The first double support (right heel strike at t = 0) hands the load over, then
    # single support on the right foot has no share.
    assert shares.max() > 0.95 and shares[-1] == 0.0
    # The blend moves to the leading foot's model only once that foot carries most of
    # the designed load.
    assert blends.max() > 0.9
    assert np.flatnonzero(blends > 0)[0] > np.flatnonzero(shares > 0.85)[0]
    pinned = gym.make("ExoFaultContact-v0", duration=0.1, double_support="pinned")
    assert not isinstance(pinned.unwrapped.nominal, SharedSupportDynamics)


def test_support_figure_draws_both_models(tmp_path) -> None:
    from exo_gym.benchmark.support_figure import plot, walk_forces

    r = walk_forces("ctc", True, "shared", 0.2)
    assert r["force"].shape == (200, 2) and r["share"].max() > 0.0
    out = plot(tmp_path / "ds.png", "ctc", True, 0.2)
    assert out.stat().st_size > 10_000
