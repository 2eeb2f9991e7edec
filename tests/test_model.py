"""The pinned-stance MuJoCo model: geometry, nominal dynamics, ZMP readers."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from exo_gym.env import zmp
from exo_gym.joints import JOINT_NAMES, range_rad
from exo_gym.model.anthropometry import ExoHardware, Subject, body_model
from exo_gym.model.builder import JointParams, compile_pair
from exo_gym.model.chain import Chain, NominalDynamics

BODY = body_model()
MODELS = compile_pair(BODY, friction=False)
NOMINAL = NominalDynamics(MODELS, JointParams().torque_limits())


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = range_rad()
    return rng.uniform(lo + 0.05, hi - 0.05), rng.uniform(-3.0, 3.0, 7)


def test_masses_follow_winter_plus_exo() -> None:
    s, e = Subject(), ExoHardware()
    assert BODY.total_mass_kg == pytest.approx(
        s.mass_kg * (0.678 + 2 * (0.100 + 0.0465 + 0.0145)) + e.total_kg)
    assert BODY.thigh_m == pytest.approx(0.245 * s.height_m)
    assert BODY.shank_m == pytest.approx(0.246 * s.height_m)
    for side in ("right", "left"):
        assert Chain(MODELS[side], side).total_mass == pytest.approx(BODY.total_mass_kg)


def test_standing_posture_geometry() -> None:
    for side, m in MODELS.items():
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        c = Chain(m, side)
        hip = d.site_xpos[c.site_id["hip"]]
        assert hip[2] == pytest.approx(BODY.ankle_height_m + BODY.shank_m + BODY.thigh_m)
        for foot in ("r", "l"):
            assert d.site_xpos[c.site_id[f"heel_{foot}"]] == pytest.approx([-BODY.heel_m, 0, 0])
            assert d.site_xpos[c.site_id[f"toe_{foot}"]] == pytest.approx([BODY.toe_m, 0, 0])


@pytest.mark.parametrize("name", JOINT_NAMES)
def test_flexion_positive_sign_convention(name: str) -> None:
    """Flexing a swing-leg joint moves the distal point the way anatomy says."""
    m = MODELS["right"]  # the left leg is the proximal-to-distal one here
    c = Chain(m, "right")
    d = mujoco.MjData(m)
    q = np.zeros(7)
    q[JOINT_NAMES.index(name)] = 0.3
    c.set_state(d, q, np.zeros(7))
    mujoco.mj_kinematics(m, d)
    if name == "waist":
        assert d.xmat[c.body_id["trunk"]].reshape(3, 3)[0, 2] > 0  # trunk leans forward
    elif name.endswith("_l"):
        toe = d.site_xpos[c.site_id["toe_l"]]
        heel = d.site_xpos[c.site_id["heel_l"]]
        if name.startswith("hip"):
            assert d.xpos[c.body_id["shank_l"]][0] > 0  # knee goes forward
        elif name.startswith("knee"):
            assert d.xpos[c.body_id["foot_l"]][0] < 0  # ankle goes backward
        else:
            assert toe[2] > heel[2]  # toes up = dorsiflexion
    else:
        # Stance-leg joints (reversed in this tree): flexion of the stance knee with the
        # foot fixed moves the hip forward-down; ankle dorsiflexion tips the shank forward.
        hip = d.site_xpos[c.site_id["hip"]]
        if name.startswith("ankle"):
            assert hip[0] > 0
        elif name.startswith("knee"):
            assert hip[0] < 0 and hip[2] < BODY.ankle_height_m + BODY.shank_m + BODY.thigh_m
        else:
            # Hip flexion with the leg fixed pitches the pelvis forward: trunk leans forward.
            assert d.xmat[c.body_id["trunk"]].reshape(3, 3)[0, 2] > 0


@pytest.mark.parametrize("side", ["right", "left"])
def test_plant_acceleration_equals_nominal_inverse_dynamics(side: str) -> None:
    rng = np.random.default_rng(3)
    m = MODELS[side]
    c = Chain(m, side)
    d = mujoco.MjData(m)
    for _ in range(20):
        q, dq = random_state(rng)
        tau = rng.uniform(-100, 100, 7)
        c.set_state(d, q, dq)
        d.ctrl[:] = tau
        mujoco.mj_forward(m, d)
        M, h = NOMINAL.dynamics(q, dq, side)
        assert np.allclose(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        acc = np.linalg.solve(M, tau - h)
        assert np.allclose(c.get_dq(d) * 0 + d.qacc[c.dadr], acc, rtol=1e-6, atol=1e-8)


def test_mirror_symmetry_of_the_two_stances() -> None:
    """Swapping legs and stance gives the same dynamics with joints relabelled."""
    rng = np.random.default_rng(4)
    swap = [0, 4, 5, 6, 1, 2, 3]
    for _ in range(5):
        q, dq = random_state(rng)
        M_r, h_r = NOMINAL.dynamics(q, dq, "right")
        M_l, h_l = NOMINAL.dynamics(q[swap], dq[swap], "left")
        assert np.allclose(M_r, M_l[np.ix_(swap, swap)], atol=1e-10)
        assert np.allclose(h_r, h_l[swap], atol=1e-9)


def test_nominal_rejects_bad_stance() -> None:
    with pytest.raises(ValueError, match="stance"):
        NOMINAL.dynamics(np.zeros(7), np.zeros(7), "middle")


@pytest.mark.parametrize("n", [1, 5, 64])
def test_dynamics_many_is_dynamics_row_by_row(n: int) -> None:
    """The batched M and h equal the single call's bits, rows of both stances mixed,
    whatever the number of rows (the batch is rebuilt when it changes)."""
    rng = np.random.default_rng(n)
    states = [random_state(rng) for _ in range(n)]
    q = np.array([s[0] for s in states])
    dq = np.array([s[1] for s in states])
    sides = ["right" if x < 0.5 else "left" for x in rng.random(n)]
    M, h = NOMINAL.dynamics_many(q, dq, sides)
    assert M.shape == (n, 7, 7) and h.shape == (n, 7)
    for i in range(n):
        M_i, h_i = NOMINAL.dynamics(q[i], dq[i], sides[i])
        assert np.array_equal(M[i], M_i) and np.array_equal(h[i], h_i)
    # One side for all rows; a repeated call (the batch reused) gives the same bits.
    M_r, h_r = NOMINAL.dynamics_many(q, dq, "right")
    M_r2, h_r2 = NOMINAL.dynamics_many(q, dq, "right")
    assert np.array_equal(M_r, M_r2) and np.array_equal(h_r, h_r2)
    assert np.array_equal(h_r[0], NOMINAL.dynamics(q[0], dq[0], "right")[1])


def test_dynamics_many_rejects_bad_input() -> None:
    z = np.zeros((3, 7))
    with pytest.raises(ValueError, match="shape"):
        NOMINAL.dynamics_many(np.zeros((3, 6)), np.zeros((3, 6)), "right")
    with pytest.raises(ValueError, match="stance"):
        NOMINAL.dynamics_many(z, z, ["right", "left"])
    with pytest.raises(ValueError, match="stance"):
        NOMINAL.dynamics_many(z, z, ["right", "middle", "left"])


@pytest.mark.parametrize("side", ["right", "left"])
def test_multibody_zmp_equals_cop_on_random_states(side: str) -> None:
    rng = np.random.default_rng(5)
    m = MODELS[side]
    c = Chain(m, side)
    d = mujoco.MjData(m)
    for _ in range(20):
        q, dq = random_state(rng)
        c.set_state(d, q, dq)
        d.ctrl[:] = rng.uniform(-80, 80, 7)
        mujoco.mj_forward(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        x_cop, fz = zmp.zmp_cop(c, d)
        if fz < 50.0:  # the foot would lift off: no CoP to compare
            continue
        assert zmp.zmp_multibody(c, d) == pytest.approx(x_cop, abs=1e-6)


def test_static_zmp_is_com_projection() -> None:
    rng = np.random.default_rng(6)
    m = MODELS["right"]
    c = Chain(m, "right")
    d = mujoco.MjData(m)
    q = np.abs(rng.uniform(0.0, 0.15, 7))  # near standing: gravity within torque limits
    c.set_state(d, q, np.zeros(7))
    mujoco.mj_forward(m, d)
    # Hold the posture: torques that cancel gravity give zero acceleration.
    d.ctrl[:] = NOMINAL.gravity(q, "right")
    mujoco.mj_forward(m, d)
    assert np.abs(d.qacc).max() < 1e-8
    mujoco.mj_rnePostConstraint(m, d)
    com_x = d.subtree_com[c.root_body][0]
    assert zmp.zmp_multibody(c, d) == pytest.approx(com_x, abs=1e-9)
    assert zmp.zmp_cop(c, d)[0] == pytest.approx(com_x, abs=1e-9)


def test_support_margin_sign() -> None:
    assert zmp.support_margin(0.05, (0.0, 0.2)) == pytest.approx(0.05)
    assert zmp.support_margin(-0.01, (0.0, 0.2)) == pytest.approx(-0.01)
    assert zmp.support_margin(0.25, (0.0, 0.2)) == pytest.approx(-0.05)


def test_subject_validation() -> None:
    with pytest.raises(ValueError, match="mass_kg"):
        Subject(mass_kg=10.0)
    with pytest.raises(ValueError, match="height_m"):
        Subject(height_m=3.0)


def _impact():
    from exo_gym.env.impact import ImpactMap

    return ImpactMap(compile_pair(BODY, friction=False, floating=True))


@pytest.mark.parametrize("old", ["right", "left"])
def test_impact_stops_the_landing_foot_and_dissipates(old: str) -> None:
    imp = _impact()
    rng = np.random.default_rng(8)
    for _ in range(10):
        q, dq = random_state(rng)
        imp.apply(old, q, dq)
        # Landing-foot velocity (x, z, pitch rate) of the full post-impact state.
        assert np.abs(imp.jacobian @ imp.v_plus).max() < 1e-9
        assert imp.energy_after_j <= imp.energy_before_j + 1e-9


def test_impact_leaves_a_resting_landing_unchanged() -> None:
    """If the landing foot is already at rest, the map is the identity."""
    imp = _impact()
    rng = np.random.default_rng(9)
    q, dq = random_state(rng)
    imp.apply("right", q, dq)
    c = imp.chains["right"]
    Jq = imp.jacobian[:, c.dadr]
    dq_rest = dq - np.linalg.pinv(Jq) @ (Jq @ dq)  # left foot at rest, right foot pinned
    assert np.allclose(imp.apply("right", q, dq_rest), dq_rest, atol=1e-10)
    assert imp.energy_after_j == pytest.approx(imp.energy_before_j)
