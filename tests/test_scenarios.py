"""Scenario and suite cards: shipped library, strict validation, round trips, suite split."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from exo_gym.faults import (
    PARAMS,
    Scenario,
    ScenarioError,
    list_scenarios,
    list_suites,
    load_scenario,
    load_suite,
)
from exo_gym.faults.library import Suite
from exo_gym.joints import TORQUE_LIMIT_NM

REQUIRED = ["nominal", "noise_only", "paper", "knee_loe50", "hip_bias", "ankle_stuck",
            "incipient_knee", "waist_outage", "encoder_bias_knee", "multi_fault"]
GOOD: dict[str, Any] = {
    "name": "good",
    "description": "a valid card",
    "duration": 10.0,
    "faults": [{"channel": "actuator", "type": "loss_of_effectiveness", "joint": "knee_r",
                "onset": 3.0, "profile": "abrupt", "end": None, "params": {"rho": 0.5}}],
    "noise": {"torque": 0.0, "encoder_std": 0.0},
    "uncertainty": {"mass": 0.0, "inertia": 0.0, "com": 0.0, "friction": 0.0},
}


def test_required_scenarios_shipped_and_valid() -> None:
    names = list_scenarios()
    assert set(REQUIRED) <= set(names)
    hashes = set()
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name and sc.duration == 10.0 and sc.description
        assert Scenario.from_dict(sc.to_dict()) == sc
        json.dumps(sc.to_dict())  # plain data only
        assert len(sc.hash()) == 12 and int(sc.hash(), 16) >= 0
        hashes.add(sc.hash())
    assert len(hashes) == len(names)


def test_shipped_cards_cover_every_fault_type() -> None:
    full = load_suite("full")
    used = {(f.channel, f.type) for sc in full.scenarios for f in sc.faults}
    assert used == set(PARAMS)
    assert any(sc.disturbance is not None for sc in full.scenarios)


def test_named_scenarios_mean_what_they_say() -> None:
    sc = load_scenario("nominal")
    assert sc.faults == () and sc.noise.torque == 0.0 and sc.uncertainty.mass == 0.0
    sc = load_scenario("noise_only")
    assert sc.faults == () and sc.noise.torque == 0.2
    assert all(getattr(sc.uncertainty, k) == 0.2 for k in ("mass", "inertia", "com", "friction"))
    (f,) = load_scenario("knee_loe50").faults
    assert (f.type, f.joints, f.onset, f.schedule.profile, f.params.rho) == (
        "loss_of_effectiveness", ("knee_r",), 3.0, "abrupt", 0.5)
    (f,) = load_scenario("incipient_knee").faults
    assert f.schedule.profile == "incipient" and f.schedule.kappa == 0.5
    (f,) = load_scenario("waist_outage").faults
    assert (f.type, f.joints) == ("outage", ("waist",))
    (f,) = load_scenario("encoder_bias_knee").faults
    assert f.channel == "sensor" and f.type == "bias"
    m = load_scenario("multi_fault").faults
    assert len({f.joints for f in m}) == 2 and len({f.onset for f in m}) == 2
    (f,) = load_scenario("hip_bias").faults
    assert 15.0 <= abs(f.params.bias) <= 25.0


def test_paper_faults_sized_against_nominal_torque() -> None:
    sc = load_scenario("paper")
    assert sc.noise.torque == 0.2 and sc.uncertainty.mass == 0.2
    kinds = {"hip", "knee"}
    for f in sc.faults:
        assert f.type == "state_dependent" and 2.0 <= f.onset <= 4.0
        c = f.params.coefficients
        kind = f.joints[0].split("_")[0]
        kinds.discard(kind)
        # Peak of |phi| over gait-like ranges: |q| <= 1.2 rad, |dq| <= 7 rad/s.
        peak = abs(c.sin_q) * math.sin(1.2) + abs(c.q) * 1.2 + abs(c.dq) * 7.0
        assert 0.1 * 100.0 <= peak <= 0.5 * TORQUE_LIMIT_NM[kind]
    assert not kinds  # a hip and a knee fault


BAD_CASES = [
    (lambda d: d.update(colour="red"), "colour", "allowed keys"),
    (lambda d: d["faults"][0].update(jiont="knee_r"), "faults[0].jiont", "allowed keys"),
    (lambda d: d["faults"][0]["params"].update(rho=1.5), "faults[0].params.rho", "[0, 1]"),
    (lambda d: d["faults"][0]["params"].update(rho="half"), "faults[0].params.rho", "number"),
    (lambda d: d["faults"][0]["params"].update(rho=True), "faults[0].params.rho", "number"),
    (lambda d: d["faults"][0]["params"].update(gain=2.0), "faults[0].params.gain",
     "allowed keys: rho"),
    (lambda d: d["faults"][0]["params"].pop("rho"), "faults[0].params.rho", "required"),
    (lambda d: d["faults"][0].update(joint="knee"), "faults[0].joint", "knee_r"),
    (lambda d: d["faults"][0].update(joints=["hip_r"]), "faults[0].joint", "exactly one"),
    (lambda d: d["faults"][0].update(type="broken"), "faults[0].type", "loss_of_effectiveness"),
    (lambda d: d["faults"][0].update(channel="plant"), "faults[0].channel", "actuator, sensor"),
    (lambda d: d["faults"][0].update(profile="incipient"), "faults[0].kappa", "required"),
    (lambda d: d["faults"][0].update(kappa=0.5), "faults[0].kappa", "incipient"),
    (lambda d: d["faults"][0].update(end=2.0), "faults[0].end", "> 3"),
    (lambda d: d["faults"][0].update(onset=12.0), "faults[0].onset", "[0, 10]"),
    (lambda d: d["noise"].update(torque=-0.1), "noise.torque", "[0, 1]"),
    (lambda d: d["uncertainty"].update(mass=0.7), "uncertainty.mass", "[0, 0.5]"),
    (lambda d: d.update(duration=0), "duration", "(0, 3600]"),
    (lambda d: d.update(name="Bad Name"), "name", "lower case"),
    (lambda d: d.update(faults={"a": 1}), "faults", "list"),
    (lambda d: d.update(human={"stride_cv": 0.1}), "human.stride_cv", "stride_time_cv"),
    (lambda d: d.update(disturbance={"type": "sinusoidal", "joint": "waist", "amplitude": 5.0}),
     "disturbance.frequency_hz", "required"),
    (lambda d: d["faults"].append({"channel": "sensor", "type": "quantization", "joint": "hip_l",
                                   "onset": 1.0, "params": {"counts_per_rev": 100.5}}),
     "faults[1].params.counts_per_rev", "integer"),
    (lambda d: d["faults"].append({"channel": "actuator", "type": "state_dependent",
                                   "joint": "hip_l", "onset": 1.0,
                                   "params": {"coefficients": {"cos_q": 1.0}}}),
     "faults[1].params.coefficients.cos_q", "sin_q"),
]


@pytest.mark.parametrize(("mutate", "path", "hint"), BAD_CASES)
def test_malformed_card_names_field_and_allowed(mutate: Any, path: str, hint: str) -> None:
    card = copy.deepcopy(GOOD)
    mutate(card)
    with pytest.raises(ScenarioError) as exc:
        Scenario.from_dict(card)
    msg = str(exc.value)
    assert msg.startswith(path + ":"), msg
    assert hint in msg, msg


def test_load_from_path_dict_and_object(tmp_path: Path) -> None:
    p = tmp_path / "good.yaml"
    p.write_text(yaml.safe_dump(GOOD))
    a = load_scenario(p)
    assert a == load_scenario(str(p)) == load_scenario(GOOD) == load_scenario(a)
    bad = copy.deepcopy(GOOD)
    bad["faults"][0]["params"]["rho"] = 2.0
    p.write_text(yaml.safe_dump(bad))
    with pytest.raises(ScenarioError, match=r"good\.yaml: faults\[0\]\.params\.rho"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match=r"unknown scenario 'nope'.*knee_loe50"):
        load_scenario("nope")
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.yaml")


def test_hash_is_content_based() -> None:
    a = Scenario.from_dict(GOOD)
    b = Scenario.from_dict(copy.deepcopy(GOOD))
    assert a.hash() == b.hash()
    c = copy.deepcopy(GOOD)
    c["faults"][0]["params"]["rho"] = 0.51
    assert Scenario.from_dict(c).hash() != a.hash()


def test_suites_load_and_split() -> None:
    assert {"paper", "full", "tune"} <= set(list_suites())
    paper, full, tune = load_suite("paper"), load_suite("full"), load_suite("tune")
    for s in (paper, full, tune):
        assert isinstance(s, Suite) and s.scenarios and s.seeds
        assert all(isinstance(x, Scenario) for x in s.scenarios)
    assert set(paper.scenario_names) <= set(full.scenario_names)
    assert not set(tune.seeds) & (set(paper.seeds) | set(full.seeds))
    board = {s.hash() for s in full.scenarios} | {s.hash() for s in paper.scenarios}
    assert not {s.hash() for s in tune.scenarios} & board
    # Tuning variants: no fault on the same joint at the same onset as a leaderboard fault.
    placed = {(j, f.onset, f.type) for sc in full.scenarios for f in sc.faults for j in f.joints}
    for sc in tune.scenarios:
        for f in sc.faults:
            assert not {(j, f.onset, f.type) for j in f.joints} & placed, sc.name
    # Leaderboard suites never list a tuning scenario.
    assert not any(n.startswith("tune") for n in full.scenario_names + paper.scenario_names)


@pytest.mark.parametrize(("card", "path"), [
    ({"name": "s", "scenarios": ["nominal"], "seeds": [1, 1]}, "seeds"),
    ({"name": "s", "scenarios": ["nominal", "nope"], "seeds": [1]}, "scenarios[1]"),
    ({"name": "s", "scenarios": ["nominal"], "seeds": {"start": 0}}, "seeds.count"),
    ({"name": "s", "scenarios": ["nominal"], "seeds": [-1]}, "seeds[0]"),
    ({"name": "s", "scenarios": ["nominal"], "seeds": [0], "extra": 1}, "extra"),
])
def test_malformed_suite(card: dict[str, Any], path: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        load_suite(card)
    assert path in str(exc.value)


def test_suite_seed_range_form() -> None:
    s = load_suite({"name": "s", "scenarios": ["nominal", "paper"],
                    "seeds": {"start": 7, "count": 3}})
    assert s.seeds == (7, 8, 9) and s.scenario_names == ["nominal", "paper"]
    assert load_suite(s.to_dict()) == s
    assert np.all(np.diff(load_suite("tune").seeds) > 0)
