"""One source of truth for every range, and ranges the simulation can run.

* the card loader, ``gym.make``, the wearer model and the docs tables agree with
  :mod:`exo_gym.faults.ranges`;
* the cuff bounds follow from the stability bound of the explicit cuff force
  (checked at the edge: an episode at the bound is stable; beyond it is refused);
* random cards drawn over the whole documented ranges run: no exception, no
  divergence, no NaN or inf.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import exo_gym  # noqa: F401 (registers the envs)
from exo_gym.env.interaction import CuffModel
from exo_gym.faults import Scenario, ScenarioError
from exo_gym.faults import ranges as R
from exo_gym.faults.params import PARAMS
from exo_gym.faults.schedule import PROFILES
from exo_gym.gait import GaitReference, HumanIntent
from exo_gym.joints import JOINT_NAMES
from exo_gym.model.anthropometry import SEGMENTS, Subject, body_model
from exo_gym.model.builder import compile_pair
from exo_gym.model.chain import NominalDynamics

DOCS = Path(__file__).resolve().parent.parent / "docs"


# ------------------------------------------------------------------ one source of truth
def _block(text: str, tag: str) -> str:
    m = re.search(rf"<!-- ranges:{tag} -->\n(.*?)<!-- /ranges:{tag} -->", text, re.S)
    assert m, f"docs table <!-- ranges:{tag} --> missing"
    return m.group(1)


@pytest.mark.parametrize(("doc", "tag", "table"), [
    ("faults.md", "card", R.CARD_RANGES), ("faults.md", "params", R.fault_param_ranges()),
    ("env.md", "env", R.ENV_RANGES)])
def test_docs_tables_are_the_ranges(doc: str, tag: str, table: Any) -> None:
    assert _block((DOCS / doc).read_text(), tag) == R.markdown_table(table)


def _card(field: str, value: float) -> dict[str, Any]:
    head, key = field.split(".")
    return {"name": "edge", head: {key: value}}


@pytest.mark.parametrize("field", ["human.stride_time_cv", "human.amplitude_cv"])
def test_card_accepts_what_the_wearer_model_runs_and_nothing_more(field: str) -> None:
    hi = R.CARD_RANGES[field].hi
    assert hi is not None
    sc = Scenario.from_dict(_card(field, hi))
    env = gym.make("ExoFault-v0", scenario=sc, duration=0.05)
    env.reset(seed=0)  # the wearer model takes the card's largest value
    env.close()
    with pytest.raises(ScenarioError, match=re.escape(field)):
        Scenario.from_dict(_card(field, math.nextafter(hi, math.inf)))
    key = field.split(".")[1]
    ref = GaitReference(body_model(Subject()))
    with pytest.raises(ValueError, match=key):
        HumanIntent(ref, np.random.default_rng(0), **{key: math.nextafter(hi, math.inf)})


@pytest.mark.parametrize(("card_field", "kwarg"), [
    ("human.cuff_stiffness", "cuff_stiffness_n_m"), ("human.cuff_damping", "cuff_damping_n_s_m")])
def test_card_and_gym_make_share_the_cuff_bounds(card_field: str, kwarg: str) -> None:
    hi = R.CARD_RANGES[card_field].hi
    assert hi is not None and hi == R.ENV_RANGES[kwarg].hi
    gym.make("ExoFault-v0", **{kwarg: hi}).close()
    Scenario.from_dict(_card(card_field, hi))
    over = math.nextafter(hi, math.inf)
    with pytest.raises(ValueError, match=kwarg):
        gym.make("ExoFault-v0", **{kwarg: over})
    with pytest.raises(ScenarioError, match=re.escape(card_field)):
        Scenario.from_dict(_card(card_field, over))


# ------------------------------------------------------------------ cuff stability
def _inverse_modal_mass(body: Any) -> float:
    """Largest eigenvalue (1/kg) of M^-1 G over the reference gait, both stances."""
    nom = NominalDynamics(compile_pair(body, friction=False), np.ones(7))
    ref = GaitReference(body)
    cuff = CuffModel(body.thigh_m, body.shank_m, 0.0, 1.0)  # damping 1: torque = -G dq
    z = np.zeros(7)
    out = 0.0
    for stance in ("right", "left"):
        for t in np.linspace(0.0, ref.stride_time_s, 8, endpoint=False):
            q = ref.evaluate(float(t))[0]
            M, _ = nom.dynamics(q, z, stance)
            G = np.column_stack([-cuff.compute(q, e, q, z).copy() for e in np.eye(7)])
            out = max(out, float(sl.eigh(0.5 * (G + G.T), M, eigvals_only=True).max()))
    return out


@pytest.mark.parametrize(("mass", "height", "scale"), [
    (75.0, 1.75, 1.0), (30.0, 2.1, 0.5), (30.0, 1.2, 0.5), (150.0, 2.1, 0.5)])
def test_cuff_inverse_mass_bound_covers_the_allowed_wearers(mass: float, height: float,
                                                            scale: float) -> None:
    body = body_model(Subject(mass, height))
    for seg in SEGMENTS:  # the corner of uncertainty with the lightest segments
        body = body.scaled(seg, mass=scale, inertia=scale, com=1.0 + (1.0 - scale))
    assert _inverse_modal_mass(body) <= R.CUFF_INV_MASS_MAX


def test_every_cuff_pair_in_range_is_stable_at_the_reference_period() -> None:
    s = R.cuff_stability_number(R.CUFF_STIFFNESS_MAX, R.CUFF_DAMPING_MAX,
                                R.CUFF_REFERENCE_PERIOD_S)
    assert s <= 1.0
    assert 1.0 / R.CUFF_REFERENCE_PERIOD_S == 1000.0  # the default control rate


def _track(env: gym.Env, steps: int, seed: int = 0) -> None:
    """PD tracking of the observed reference; every step finite and not diverged."""
    S = env.unwrapped.observation_structure  # type: ignore[attr-defined]
    obs, _ = env.reset(seed=seed)
    for _ in range(steps):
        a = 300.0 * (obs[S["q_ref"]] - obs[S["q"]]) + 30.0 * (obs[S["dq_ref"]] - obs[S["dq"]])
        obs, r, term, trunc, info = env.step(a)
        assert not info["diverged"]
        assert np.isfinite(obs).all() and np.isfinite(r)
        assert np.isfinite(info["cuff_force_n"]).all()
        if term or trunc:
            break


@pytest.mark.parametrize("action", ["zero", "pd"])
def test_episode_at_the_cuff_bound_is_stable(action: str) -> None:
    card = {"name": "edge", "duration": 1.0,
            "human": {"cuff_stiffness": R.CUFF_STIFFNESS_MAX,
                      "cuff_damping": R.CUFF_DAMPING_MAX}}
    env = gym.make("ExoFault-v0", scenario=Scenario.from_dict(card), terminate_on_fall=False)
    if action == "pd":
        _track(env, 1000)
    else:
        env.reset(seed=0)
        for _ in range(300):
            obs, r, *_, info = env.step(np.zeros(7))
            assert not info["diverged"] and np.isfinite(obs).all() and np.isfinite(r)
    env.close()


def test_episode_at_the_cuff_bound_of_a_slower_control_rate_is_stable() -> None:
    hz, k = 250.0, 5000.0
    b = 1.0 / (R.CUFF_INV_MASS_MAX / hz) - 0.5 * k / hz  # S = 1 exactly: 52.5 N s/m
    assert R.cuff_stability_number(k, b, 1.0 / hz) == pytest.approx(1.0)
    env = gym.make("ExoFault-v0", control_hz=hz, cuff_stiffness_n_m=k, cuff_damping_n_s_m=b,
                   duration=1.0, terminate_on_fall=False)
    env.reset(seed=0)
    for _ in range(250):
        obs, r, *_, info = env.step(np.zeros(7))
        assert not info["diverged"] and np.isfinite(obs).all() and np.isfinite(r)
    env.close()
    with pytest.raises(ValueError, match="cuff_damping_n_s_m"):
        gym.make("ExoFault-v0", control_hz=hz, cuff_stiffness_n_m=k,
                 cuff_damping_n_s_m=b * 1.01)


def test_cuffs_beyond_the_stability_bound_are_refused() -> None:
    # 1000 N s/m diverges at zero torque at 1 kHz (B T lambda > 2): not a valid card.
    with pytest.raises(ScenarioError, match=r"human\.cuff_damping"):
        Scenario.from_dict({"name": "x", "human": {"cuff_damping": 1000.0}})
    # In range at 1 kHz, but the control period of 100 Hz holds the force 10 times longer.
    with pytest.raises(ValueError, match=r"cuff_damping_n_s_m.*control_hz=100"):
        gym.make("ExoFault-v0", control_hz=100.0)
    with pytest.raises(ValueError, match=r"human\.cuff_damping"):
        gym.make("ExoFault-v0", control_hz=250.0, scenario=Scenario.from_dict(
            {"name": "x", "human": {"cuff_damping": R.CUFF_DAMPING_MAX}}))
    gym.make("ExoFault-v0", control_hz=100.0, interaction=False).close()


# ------------------------------------------------------------------ random cards
def _in(draw: st.DrawFn, schema: Any, hi: float | None = None) -> float:
    """A number over the schema's whole range (edges included), ``hi`` for open tops."""
    lo = schema.lo
    top = schema.hi if schema.hi is not None else hi
    if schema.integer:
        return draw(st.integers(int(lo), int(top)))
    return draw(st.floats(lo, top, exclude_min=schema.lo_open, allow_nan=False))


@st.composite
def _params(draw: st.DrawFn, cls: type) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if "nested" in f.metadata:
            out[f.name] = draw(_params(f.metadata["nested"]))
        elif draw(st.booleans()) or f.default is dataclasses.MISSING:
            out[f.name] = _in(draw, f.metadata["schema"])
    return out


@st.composite
def _fault(draw: st.DrawFn, duration: float, horizon: float) -> dict[str, Any]:
    channel, ftype = draw(st.sampled_from(sorted(PARAMS)))
    card: dict[str, Any] = {"channel": channel, "type": ftype,
                            "joints": draw(st.lists(st.sampled_from(JOINT_NAMES), min_size=1,
                                                    max_size=7, unique=True)),
                            "params": draw(_params(PARAMS[(channel, ftype)]))}
    # Onsets over the whole card, or inside the short episode so that the fault acts.
    card["onset"] = draw(st.one_of(st.floats(0.0, duration),
                                   st.floats(0.0, min(duration, horizon))))
    profile = draw(st.sampled_from(PROFILES))
    card["profile"] = profile
    if profile == "incipient":
        card["kappa"] = _in(draw, R.CARD_RANGES["faults[].kappa"])
    if draw(st.booleans()):
        card["end"] = card["onset"] + draw(st.floats(1e-6, 2 * horizon))
    p = card["params"]
    if ftype == "bias" and channel == "actuator":  # its two cross-field rules
        if p.get("amplitude", 0.0) > 0.0 and p.get("frequency_hz", 0.0) == 0.0:
            p["frequency_hz"] = 1.0
        if p.get("bias", 0.0) == 0.0 and p.get("amplitude", 0.0) == 0.0:
            p["bias"] = 1.0
    if ftype == "state_dependent" and not any(p["coefficients"].values()):
        p["coefficients"]["dq"] = 1.0
    return card


@st.composite
def _disturbance(draw: st.DrawFn, horizon: float) -> dict[str, Any]:
    C = R.CARD_RANGES
    kind = draw(st.sampled_from(("sinusoidal", "band_limited")))
    d: dict[str, Any] = {"type": kind, "amplitude": _in(draw, C["disturbance.amplitude"]),
                         "joints": draw(st.lists(st.sampled_from(JOINT_NAMES), min_size=1,
                                                 max_size=7, unique=True)),
                         "onset": draw(st.floats(0.0, horizon))}
    if draw(st.booleans()):
        d["end"] = d["onset"] + draw(st.floats(1e-6, 2 * horizon))
    if kind == "sinusoidal":
        d["frequency_hz"] = _in(draw, C["disturbance.frequency_hz"])
        d["phase"] = _in(draw, C["disturbance.phase"])
    else:
        band = sorted([_in(draw, C["disturbance.band_hz[]"]) for _ in range(2)])
        if band[1] <= band[0]:
            band = [band[0], band[0] + 1.0] if band[0] < 99.0 else [band[0] - 1.0, band[0]]
        d["band_hz"] = band
        d["components"] = _in(draw, C["disturbance.components"])
    return d


HORIZON_S = 0.1  # the episodes' length: 100 control steps


@st.composite
def cards(draw: st.DrawFn) -> dict[str, Any]:
    """A valid card with every field drawn over its whole documented range."""
    C = R.CARD_RANGES
    duration = _in(draw, C["duration"])
    card: dict[str, Any] = {
        "name": "random", "duration": duration,
        "faults": draw(st.lists(_fault(duration, HORIZON_S), max_size=4)),
        "noise": {k: _in(draw, C[f"noise.{k}"]) for k in ("torque", "encoder_std")},
        "uncertainty": {k: _in(draw, C[f"uncertainty.{k}"])
                        for k in ("mass", "inertia", "com", "friction")},
        "human": {k: _in(draw, C[f"human.{k}"]) for k in ("stride_time_cv", "amplitude_cv")},
    }
    for k in ("cuff_stiffness", "cuff_damping"):
        card["human"][k] = draw(st.one_of(st.none(), st.just(C[f"human.{k}"].hi),
                                          st.floats(C[f"human.{k}"].lo, C[f"human.{k}"].hi,
                                                    exclude_min=C[f"human.{k}"].lo_open)))
    if draw(st.booleans()):
        card["disturbance"] = draw(_disturbance(HORIZON_S))
    return card


def _run_card(card: dict[str, Any], seed: int, steps: int) -> None:
    sc = Scenario.from_dict(card)  # a drawn card is valid: no ScenarioError
    env = gym.make("ExoFault-v0", scenario=sc, duration=min(sc.duration, steps / 1000.0),
                   terminate_on_fall=False)
    _track(env, steps, seed)
    env.close()


@settings(max_examples=300, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(card=cards(), seed=st.integers(0, 2**31 - 1))
def test_random_cards_over_the_whole_ranges_run(card: dict[str, Any], seed: int) -> None:
    _run_card(card, seed, 60)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(card=cards(), seed=st.integers(0, 2**31 - 1))
def test_random_cards_over_the_whole_ranges_run_many(card: dict[str, Any], seed: int) -> None:
    _run_card(card, seed, 100)
