"""Suite files: relative scenario paths, and one name for one card.

* a scenario path inside a suite file is taken from the suite file's directory, not
  the working directory;
* two different scenario cards with the same ``name`` (in a suite, or in any list of
  scenarios) are an error naming both files: results are keyed by the name.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

from exo_gym.faults import (
    Scenario,
    ScenarioError,
    check_unique_scenario_names,
    load_scenario,
    load_suite,
)


def _card(path: Path, name: str, rho: float) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({
        "name": name, "duration": 1.0,
        "faults": [{"channel": "actuator", "type": "loss_of_effectiveness", "joint": "knee_r",
                    "onset": 0.5, "params": {"rho": rho}}]}))
    return path


def _suite(path: Path, scenarios: list[str]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({"name": "mine", "scenarios": scenarios, "seeds": [0, 1]}))
    return path


def test_scenario_path_in_a_suite_is_relative_to_the_suite_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _card(tmp_path / "bench" / "cards" / "weak_knee.yaml", "weak_knee", 0.3)
    suite = _suite(tmp_path / "bench" / "suite.yaml", ["nominal", "cards/weak_knee.yaml"])
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the working directory has no cards/ at all
    s = load_suite(str(suite))
    assert s.scenario_names == ["nominal", "weak_knee"]
    assert s.scenarios[1].faults[0].params.rho == 0.3
    # The same from a relative path to the suite, from another directory.
    monkeypatch.chdir(tmp_path)
    assert load_suite(os.path.join("bench", "suite.yaml")).scenario_names == ["nominal",
                                                                             "weak_knee"]


def test_suite_with_two_different_cards_of_one_name_names_both_files(tmp_path: Path) -> None:
    a = _card(tmp_path / "a" / "knee.yaml", "knee", 0.3)
    b = _card(tmp_path / "b" / "knee.yaml", "knee", 0.6)
    suite = _suite(tmp_path / "suite.yaml", ["a/knee.yaml", "b/knee.yaml"])
    with pytest.raises(ScenarioError, match="'knee'") as exc:
        load_suite(suite)
    msg = str(exc.value)
    assert str(a) in msg and str(b) in msg, msg


def test_a_card_named_like_a_shipped_one_but_different_is_refused(tmp_path: Path) -> None:
    fake = _card(tmp_path / "nominal.yaml", "nominal", 0.5)  # not the shipped nominal
    suite = _suite(tmp_path / "suite.yaml", ["nominal", "nominal.yaml"])
    with pytest.raises(ScenarioError, match=r"nominal\.yaml \(shipped\)") as exc:
        load_suite(suite)
    assert str(fake) in str(exc.value)


def test_check_unique_scenario_names_for_a_list_of_scenarios(tmp_path: Path) -> None:
    a = _card(tmp_path / "x1.yaml", "x", 0.3)
    b = _card(tmp_path / "x2.yaml", "x", 0.4)
    same = _card(tmp_path / "x3.yaml", "x", 0.3)  # the content of x1: the same card
    out = check_unique_scenario_names([str(a), "nominal", str(same)])
    assert [s.name for s in out] == ["x", "nominal", "x"]
    with pytest.raises(ScenarioError, match=r"x1\.yaml and .*x2\.yaml"):
        check_unique_scenario_names([str(a), "nominal", str(b)])
    with pytest.raises(ScenarioError, match="from-cli and second"):
        check_unique_scenario_names([load_scenario(a), Scenario.from_dict(
            {"name": "x", "duration": 2.0})], ["from-cli", "second"])


def test_shipped_suites_still_load() -> None:
    for name in ("paper", "full", "tune", "contact", "tune_contact"):
        assert load_suite(name).scenarios
