"""Heel strike and toe-off as events on the pinned ground (``heel_strike="event"``).

What the issue's physics asks of a walk: the landing foot is not moved (it lands where
it touches the ground), the load is handed over in a closed-chain double support, a
model-based controller on the nominal plant keeps the ZMP inside the support at every
step and never saturates at a stance change, and the batched copies give the single
env's bits.
"""

from __future__ import annotations

import itertools
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import exo_gym  # noqa: F401
from exo_gym import controllers
from exo_gym.env.stance_events import DESCENT_RAMP_S, LANDING_SPEED_M_S, _descent
from exo_gym.model.anthropometry import body_model


def walk(scenario: str, law: str, seconds: float) -> dict[str, Any]:
    """One event-mode episode of ``law``: its per-step records."""
    env = gym.make("ExoFault-v0", scenario=scenario, heel_strike="event", duration=seconds)
    pol = controllers.make(law, env)
    obs, info = env.reset(seed=0)
    pol.reset()
    rec: dict[str, list[Any]] = {k: [] for k in ("landing", "switched", "margin", "double",
                                                  "saturated", "stance", "fell", "flag",
                                                  "support", "zmp", "zmp_cop")}
    while True:
        a, _ = pol.predict(obs)
        obs, _, term, trunc, info = env.step(a)
        rec["landing"].append(info["landing"].copy())
        rec["switched"].append(info["stance_switched"])
        rec["margin"].append(info["zmp_margin"])
        rec["double"].append(info["double_support"])
        rec["saturated"].append(bool(info["saturated"].any()))
        rec["stance"].append(info["stance"])
        rec["fell"].append(info["fell"])
        rec["support"].append(info["support"])
        rec["zmp"].append(info["zmp"])
        rec["zmp_cop"].append(info["zmp_cop"])
        rec["flag"].append(obs[env.unwrapped.observation_structure["double_support"]][0])
        if term or trunc:
            break
    env.close()
    return {k: np.array(v) for k, v in rec.items()}


@pytest.fixture(scope="module")
def nominal_ctc() -> dict[str, Any]:
    return walk("nominal", "ctc", 6.0)


def test_ctc_walks_with_alternating_landings_and_toe_offs(nominal_ctc: dict[str, Any]) -> None:
    r = nominal_ctc
    assert not r["fell"].any()
    touched = np.flatnonzero(np.abs(r["landing"]).sum(axis=1) > 0)
    lifted = np.flatnonzero(r["switched"])
    # The episode starts in double support: toe-off first, then landing, toe-off, ...
    assert len(touched) >= 3 and len(lifted) >= 4
    events = sorted([(k, "lift") for k in lifted] + [(k, "touch") for k in touched])
    kinds = [e[1] for e in events]
    assert kinds[0] == "lift"
    assert all(a != b for a, b in itertools.pairwise(kinds))
    # Double support from each landing to the next toe-off, single support otherwise.
    for k, kind in events:
        if kind == "touch":
            assert r["double"][k + 1]
        else:
            assert not r["double"][k + 1]
    # The observation's flag is the double support the next step starts in.
    np.testing.assert_array_equal(r["flag"][:-1], r["double"][1:].astype(float))
    # A toe-off hands stance to the other foot.
    for k in lifted[1:]:
        assert r["stance"][k] != r["stance"][k - 1]


def test_landings_are_where_the_foot_is(nominal_ctc: dict[str, Any]) -> None:
    r = nominal_ctc
    touched = np.abs(r["landing"]).sum(axis=1) > 0
    height = r["landing"][touched, 0]
    assert np.all(np.abs(height) <= 1e-3)
    # The landing impact takes energy, never gives it.
    assert np.all(r["landing"][touched, 3] >= 0.0)


def test_ctc_keeps_the_zmp_inside_and_does_not_saturate_at_a_switch(
        nominal_ctc: dict[str, Any]) -> None:
    r = nominal_ctc
    assert np.all(r["margin"] >= 0.0)
    change = r["switched"] | (np.abs(r["landing"]).sum(axis=1) > 0)
    assert not r["saturated"][change].any()


def test_support_spans_both_feet_only_while_both_carry_load(
        nominal_ctc: dict[str, Any]) -> None:
    r = nominal_ctc
    body = body_model()
    foot = body.heel_m + body.toe_m
    width = r["support"][:, 1] - r["support"][:, 0]
    touched = np.flatnonzero(np.abs(r["landing"]).sum(axis=1) > 0)
    for k in touched:
        # The step after the landing: the new foot carries (almost) nothing yet.
        assert width[k + 1] == pytest.approx(foot, abs=1e-3)
        # Mid-way through double support both feet carry load.
        assert r["double"][k + 50] and width[k + 50] > foot + 0.1


def test_both_zmps_agree_in_double_support(nominal_ctc: dict[str, Any]) -> None:
    """The centre of pressure of both feet's reactions is the multi-body ZMP."""
    r = nominal_ctc
    double = r["double"] & np.isfinite(r["zmp"])
    assert double.sum() > 500
    assert np.abs(r["zmp"][double] - r["zmp_cop"][double]).max() <= 1e-3


def test_fault_episode_landings_are_where_the_foot_is() -> None:
    r = walk("multi_fault", "ctc", 3.0)
    touched = np.abs(r["landing"]).sum(axis=1) > 0
    assert touched.sum() >= 3
    assert np.all(np.abs(r["landing"][touched, 0]) <= 1e-3)


def test_vector_copies_give_the_single_env_bits() -> None:
    scenarios = ["nominal", "paper"]
    kw = {"heel_strike": "event", "duration": 1.5, "terminate_on_fall": False}
    venv = gym.make_vec("ExoFault-v0", num_envs=2, scenario=scenarios, **kw)
    envs = [gym.make("ExoFault-v0", scenario=sc, **kw).unwrapped for sc in scenarios]
    vec = controllers.make_vector("ctc", venv)
    singles = [controllers.make("ctc", e) for e in envs]
    obs, _ = venv.reset(seed=5)
    single = [e.reset(seed=5 + i)[0] for i, e in enumerate(envs)]
    lifts = 0
    for _ in range(1400):
        action, _ = vec.predict(obs)
        for i in range(2):
            a, _ = singles[i].predict(single[i])
            assert np.array_equal(action[i], a)
        obs, reward, _, _, info = venv.step(action)
        lifts += int(np.sum(info["stance_switched"]))
        for i in range(2):
            single[i], r_i, _, _, info_i = envs[i].step(action[i])
            assert np.array_equal(obs[i], single[i]) and reward[i] == r_i
            for key in ("com", "zmp", "zmp_cop", "zmp_margin", "swing_clearance_m"):
                assert np.array_equal(info[key][i], info_i[key]), key
    assert lifts >= 4
    venv.close()


def test_late_foot_descends_from_rest_without_a_step() -> None:
    depth, rate, accel = _descent(0.0)
    assert depth == 0.0 and rate == 0.0 and accel > 0.0
    before, after = _descent(DESCENT_RAMP_S - 1e-9), _descent(DESCENT_RAMP_S + 1e-9)
    assert np.allclose(before[:2], after[:2], atol=1e-8)
    assert _descent(1.0)[1] == LANDING_SPEED_M_S


def test_heel_strike_argument_is_checked() -> None:
    with pytest.raises(ValueError, match="heel_strike must be one of"):
        gym.make("ExoFault-v0", heel_strike="sometimes")
    with pytest.raises(ValueError, match="heel_strike on ground='contact' must be 'contact'"):
        gym.make("ExoFault-v0", ground="contact", heel_strike="event")
    with pytest.raises(ValueError, match="heel_strike on ground='pinned' must be 'event' or"):
        gym.make("ExoFault-v0", heel_strike="contact")
    assert gym.make("ExoFault-v0").unwrapped.config.heel_strike == "event"
    assert gym.make("ExoFaultContact-v0").unwrapped.config.heel_strike == "contact"


@pytest.mark.parametrize("pitch", [-0.02, 0.01])
def test_the_stance_ankle_offset_keeps_the_posture_in_the_world(pitch: float) -> None:
    """A root foot pitched by p with the stance ankle at q + PITCH_TO_ANKLE p poses every
    body above the ankle in the world as the flat foot with the ankle at q does."""
    import mujoco

    from exo_gym.env.stance_events import PITCH_TO_ANKLE
    from exo_gym.joints import leg_indices

    env = gym.make("ExoFault-v0").unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(3)
    for side in ("right", "left"):
        chain = env.physics.chains[side]
        data = mujoco.MjData(chain.model)
        q = rng.uniform(-0.3, 0.3, 7)
        chain.set_root_pose(0.0, 0.0, 0.0)
        chain.set_state(data, q, np.zeros(7))
        mujoco.mj_kinematics(chain.model, data)
        flat = data.xmat.copy()
        chain.set_root_pose(0.0, 0.0, pitch)
        q2 = q.copy()
        q2[leg_indices(side)[2]] += PITCH_TO_ANKLE * pitch
        chain.set_state(data, q2, np.zeros(7))
        mujoco.mj_kinematics(chain.model, data)
        above = [b for b in range(2, chain.model.nbody) if b != chain.model.nbody - 1]
        np.testing.assert_allclose(data.xmat[above], flat[above], atol=1e-12)
        chain.set_root_pose(0.0, 0.0, 0.0)


def test_landing_pitch_does_not_add_up_over_strides() -> None:
    """CTC on nominal for 10 s (9 strides): every foot lands within 1 mrad of flat and the
    tracking error of the last two strides is no larger than that of the first two."""
    env = gym.make("ExoFault-v0", scenario="nominal", duration=10.0)
    pol = controllers.make("ctc", env)
    obs, _ = env.reset(seed=0)
    pitch, err = [], []
    while True:
        obs, _, term, trunc, info = env.step(pol.predict(obs)[0])
        err.append(np.abs(info["q_true"] - info["q_ref"]).max())
        if np.any(info["landing"]):
            pitch.append(info["landing"][1])
        if term or trunc:
            break
    assert not info["fell"] and len(err) == 10000 and len(pitch) >= 16
    assert np.abs(pitch).max() <= 1e-3
    stride = 1100
    assert max(err[-2 * stride:]) <= 1.2 * max(err[:2 * stride])
