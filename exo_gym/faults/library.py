"""The shipped scenario and suite cards, and loading cards from names, paths or objects.

Cards live in the package data ``exo_gym.envs`` (the repository's ``envs/`` directory):
``envs/scenarios/<name>.yaml`` and ``envs/suites/<name>.yaml``. A suite lists
scenario names and seeds::

    name: paper
    description: what the leaderboard reports
    scenarios: [nominal, noise_only, paper]
    seeds: {start: 0, count: 5}      # or an explicit list: [0, 1, 2]

A scenario entry with a ``/`` or a ``.yaml``/``.yml`` ending is a path, relative to
the suite file. Scenario names key the results, so two different cards with one name
in a suite (or in any list of scenarios, :func:`check_unique_scenario_names`) are an
error.
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

import yaml

from exo_gym.faults import _validate as v
from exo_gym.faults.scenario import Scenario, ScenarioError

_MAX_SEED = 2**32 - 1


def _cards_dir(kind: str) -> Traversable:
    """Directory of shipped cards (``"scenarios"`` or ``"suites"``)."""
    try:
        return importlib.resources.files("exo_gym.envs") / kind
    except ModuleNotFoundError:
        # A source checkout that was not installed: the package-dir mapping of
        # pyproject.toml (exo_gym.envs -> envs/) is not in effect, so read envs/ directly.
        return Path(__file__).resolve().parents[2] / "envs" / kind


def _list(kind: str) -> list[str]:
    d = _cards_dir(kind)
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".yaml"))


def list_scenarios() -> list[str]:
    """Names of the shipped scenario cards, sorted."""
    return _list("scenarios")


def list_suites() -> list[str]:
    """Names of the shipped suite cards, sorted."""
    return _list("suites")


def _read_yaml(source: Traversable | Path, label: str) -> Any:
    try:
        return yaml.safe_load(source.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{label}: not valid YAML: {exc}") from None


def _from_card(data: Any, label: str, expected_name: str | None) -> Scenario:
    try:
        scenario = Scenario.from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{label}: {exc}") from None
    if expected_name is not None and scenario.name != expected_name:
        raise ScenarioError(f"{label}: name: must equal the file name {expected_name!r}, "
                            f"got {scenario.name!r}")
    return scenario


def load_scenario(scenario: str | Path | Scenario | Mapping[str, Any]) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    scenario : str, Path, Scenario or mapping
        A shipped card's name (see :func:`list_scenarios`), a path to a YAML card
        (any string containing ``/`` or ending in ``.yaml``/``.yml``), a
        :class:`Scenario` (re-validated through its card form) or a card as a dict.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Unknown name, missing file, or a malformed card (the message names the
        source and the field path).
    """
    if isinstance(scenario, Scenario):
        return _from_card(scenario.to_dict(), f"scenario {scenario.name!r}", None)
    if isinstance(scenario, Mapping):
        return _from_card(dict(scenario), "scenario card", None)
    if isinstance(scenario, Path) or (isinstance(scenario, str) and (
            "/" in scenario or scenario.endswith((".yaml", ".yml")))):
        path = Path(scenario)
        if not path.is_file():
            raise ScenarioError(f"scenario file {str(path)!r} does not exist")
        return _from_card(_read_yaml(path, str(path)), str(path), None)
    if not isinstance(scenario, str):
        raise ScenarioError(f"scenario must be a name, a path, a Scenario or a dict, "
                            f"got {type(scenario).__name__}")
    card = _cards_dir("scenarios") / f"{scenario}.yaml"
    if not card.is_file():
        known = list_scenarios()
        raise ScenarioError(f"unknown scenario {scenario!r}; {_did_you_mean(scenario, known)}"
                            f"shipped: {', '.join(known)} (or pass a path to a YAML card)")
    return _from_card(_read_yaml(card, f"{scenario}.yaml"), f"{scenario}.yaml", scenario)


@dataclass(frozen=True)
class Suite:
    """A set of scenarios crossed with a set of seeds.

    Attributes
    ----------
    name, description : str
    scenarios : tuple of Scenario
        Loaded and validated, in card order.
    seeds : tuple of int
        Episode seeds, each in [0, 2**32 - 1], distinct.
    """

    name: str
    description: str
    scenarios: tuple[Scenario, ...]
    seeds: tuple[int, ...]

    @property
    def scenario_names(self) -> list[str]:
        """Names of the scenarios, in order."""
        return [s.name for s in self.scenarios]

    @classmethod
    def from_dict(cls, data: Any, base_dir: str | Path | None = None) -> Suite:
        """Validate a suite card (plain data); scenarios are loaded by name or path.

        Parameters
        ----------
        data : mapping
            The card.
        base_dir : str or Path, optional
            Directory that a relative scenario path is taken from: the suite file's
            own (:func:`load_suite` passes it); None for the working directory.

        Raises
        ------
        ScenarioError
            On a malformed card, naming the field path; for two different scenario
            cards with one name, naming both (:func:`check_unique_scenario_names`).
        """
        d = v.check_keys(data, "", ("name", "description", "scenarios", "seeds"),
                         ("name", "scenarios", "seeds"))
        name = v.read_str(d["name"], "name")
        desc = v.read_str(d.get("description", ""), "description")
        names = d["scenarios"]
        if not isinstance(names, list) or not names:
            raise v.fail("scenarios", "must be a non-empty list of scenario names")
        scenarios, sources = [], []
        for k, sc in enumerate(names):
            p = v.join("scenarios", k)
            v.read_str(sc, p)
            if sc in names[:k]:
                raise v.fail(p, f"scenario {sc!r} listed twice")
            source = _resolve(sc, base_dir)
            try:
                scenarios.append(load_scenario(source))
            except ScenarioError as exc:
                raise v.fail(p, str(exc)) from None
            sources.append(str(source) if isinstance(source, Path) else f"{sc}.yaml (shipped)")
        try:
            check_unique_scenario_names(scenarios, sources)
        except ScenarioError as exc:
            raise v.fail("scenarios", str(exc)) from None
        return cls(name, desc, tuple(scenarios), _read_seeds(d["seeds"], "seeds"))

    def to_dict(self) -> dict[str, Any]:
        """Card form, with the seeds as an explicit list."""
        return {"name": self.name, "description": self.description,
                "scenarios": self.scenario_names, "seeds": list(self.seeds)}


def _is_path(spec: str) -> bool:
    """A scenario or suite given as a path rather than a shipped name."""
    return "/" in spec or spec.endswith((".yaml", ".yml"))


def _resolve(spec: str, base_dir: str | Path | None) -> str | Path:
    """A suite's scenario entry: a shipped name, or a path relative to ``base_dir``."""
    if not _is_path(spec):
        return spec
    path = Path(spec).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    return path


def check_unique_scenario_names(scenarios: Sequence[Any],
                                sources: Sequence[str] | None = None) -> list[Scenario]:
    """Refuse two different scenario cards under one name (one leaderboard row).

    Parameters
    ----------
    scenarios : sequence
        Scenarios, or anything :func:`load_scenario` takes (names, paths, dicts),
        e.g. the ``--scenario`` arguments of a command, or every suite's scenarios of a
        sweep.
    sources : sequence of str, optional
        Where each came from, for the error (file paths); by default the item itself
        for a name or path, ``"scenario #i"`` for an object.

    Returns
    -------
    list of Scenario
        The loaded scenarios, in order.

    Raises
    ------
    ScenarioError
        If two cards share a ``name`` but differ in content; the message names both
        sources. The same card given twice (same content) is not an error here.
    """
    loaded = [s if isinstance(s, Scenario) else load_scenario(s) for s in scenarios]
    if sources is None:
        sources = [str(s) if isinstance(s, str | Path) else f"scenario #{i}"
                   for i, s in enumerate(scenarios)]
    if len(sources) != len(loaded):
        raise ValueError(f"sources must have one entry per scenario ({len(loaded)}), "
                         f"got {len(sources)}")
    seen: dict[str, tuple[str, str]] = {}
    for sc, src in zip(loaded, sources, strict=True):
        h = sc.hash()
        first = seen.setdefault(sc.name, (h, src))
        if first[0] != h:
            raise ScenarioError(
                f"two different scenario cards are both named {sc.name!r}: {first[1]} and "
                f"{src}; results are keyed by the name, so rename one of them")
    return loaded


def _read_seeds(data: Any, path: str) -> tuple[int, ...]:
    schema = v.NumberSchema(0, _MAX_SEED, "", integer=True)
    if isinstance(data, Mapping):
        d = v.check_keys(data, path, ("start", "count"), ("start", "count"))
        start = int(v.read_number(d["start"], v.join(path, "start"), schema))
        count = int(v.read_number(d["count"], v.join(path, "count"),
                                  v.NumberSchema(1, 100_000, "", integer=True)))
        if start + count - 1 > _MAX_SEED:
            raise v.fail(v.join(path, "count"), f"start + count - 1 must be <= {_MAX_SEED}")
        return tuple(range(start, start + count))
    if not isinstance(data, list) or not data:
        raise v.fail(path, "must be a non-empty list of integers or {start, count}")
    seeds = [int(v.read_number(s, v.join(path, k), schema)) for k, s in enumerate(data)]
    if len(set(seeds)) != len(seeds):
        raise v.fail(path, "seeds must be distinct")
    return tuple(seeds)


def load_suite(suite: str | Path | Mapping[str, Any]) -> Suite:
    """Load and validate a suite card by shipped name, path, or as a dict.

    Parameters
    ----------
    suite : str, Path or mapping
        A name from :func:`list_suites`, a path to a YAML card, or the card's data.
        A relative scenario path inside a suite file is taken from the suite file's
        directory (inside a mapping: from the working directory); two different
        scenario cards with one name are an error naming both files.

    Returns
    -------
    Suite
    """
    base: Path | None = None
    if isinstance(suite, Mapping):
        data, label, expected = dict(suite), "suite card", None
    elif isinstance(suite, Path) or _is_path(suite):
        path = Path(suite)
        if not path.is_file():
            raise ScenarioError(f"suite file {str(path)!r} does not exist")
        data, label, expected = _read_yaml(path, str(path)), str(path), None
        base = path.resolve().parent
    else:
        card = _cards_dir("suites") / f"{suite}.yaml"
        if not card.is_file():
            raise ScenarioError(f"unknown suite {suite!r}; {_did_you_mean(suite, list_suites())}"
                                f"shipped: {', '.join(list_suites())}")
        data, label, expected = _read_yaml(card, f"{suite}.yaml"), f"suite {suite}.yaml", suite
    try:
        out = Suite.from_dict(data, base)
    except ScenarioError as exc:
        raise ScenarioError(f"{label}: {exc}") from None
    if expected is not None and out.name != expected:
        raise ScenarioError(f"{label}: name: must equal the file name {expected!r}")
    return out


def _did_you_mean(name: str, known: Any) -> str:
    """``"did you mean 'x'? "`` for the closest known name, or ""."""
    import difflib

    close = difflib.get_close_matches(name, list(known), n=1)
    return f"did you mean {close[0]!r}? " if close else ""
