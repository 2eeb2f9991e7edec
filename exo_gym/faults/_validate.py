"""Strict readers for scenario and suite cards: every error names the field's full path.

A card is plain data (dicts, lists, numbers, strings) from YAML or JSON. These helpers
turn one value into a typed one or raise :class:`ScenarioError` with a message of the
form ``"faults[0].params.rho: must be a number in [0, 1], got 1.5"``. Parameter
dataclasses declare their schema in field metadata (:func:`number`) so that one
generic reader (:func:`build_params`) validates all of them the same way.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from typing import Any

from exo_gym.joints import JOINT_NAMES


class ScenarioError(ValueError):
    """A scenario or suite card is malformed; the message names the field path."""


@dataclasses.dataclass(frozen=True)
class NumberSchema:
    """Allowed values of one numeric parameter (closed bounds unless marked open)."""

    lo: float | None
    hi: float | None
    unit: str
    integer: bool = False
    lo_open: bool = False
    doc: str = ""

    def describe(self) -> str:
        """Human-readable range, e.g. ``"a number in (0, 1]"``."""
        kind = "an integer" if self.integer else "a number"
        if self.lo is None and self.hi is None:
            rng = ""
        elif self.hi is None:
            rng = f" {'>' if self.lo_open else '>='} {_fmt(self.lo)}"  # type: ignore[arg-type]
        else:
            left = "(" if self.lo_open else "["
            lo = "-inf" if self.lo is None else _fmt(self.lo)
            hi = "inf" if self.hi is None else _fmt(self.hi)
            rng = f" in {left}{lo}, {hi}]"
        unit = f" ({self.unit})" if self.unit else ""
        return f"{kind}{rng}{unit}"


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else repr(x)


def number(lo: float | None, hi: float | None, *, unit: str = "", default: Any = None,
           integer: bool = False, lo_open: bool = False, doc: str = "") -> Any:
    """Declare a numeric dataclass field with its allowed range.

    Parameters
    ----------
    lo, hi : float or None
        Bounds (None: unbounded). ``hi`` is always closed; ``lo`` closed unless
        ``lo_open``.
    unit : str
        Unit shown in error messages and documentation.
    default : float, int or None
        Default when the key is absent; None makes the key required.
    integer : bool
        Require an integer.
    doc : str
        One-line meaning, for documentation.

    Returns
    -------
    dataclasses.Field
        The field, to be assigned in a dataclass body.
    """
    schema = NumberSchema(lo, hi, unit, integer, lo_open, doc)
    if default is None:
        return dataclasses.field(metadata={"schema": schema})
    return dataclasses.field(default=default, metadata={"schema": schema})


def fail(path: str, message: str) -> ScenarioError:
    """The error for ``path`` (returned, to be raised by the caller)."""
    return ScenarioError(f"{path}: {message}" if path else message)


def check_keys(data: Any, path: str, allowed: Iterable[str],
               required: Iterable[str] = ()) -> Mapping[str, Any]:
    """Check that ``data`` is a mapping with string keys among ``allowed``."""
    allowed = tuple(allowed)
    what = ", ".join(allowed) if allowed else "none"
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise fail(path, f"must be a mapping with keys ({what}), got {type(data).__name__}")
    for key in data:
        if key not in allowed:
            raise fail(join(path, str(key)), f"unknown key; allowed keys: {what}")
    for key in required:
        if key not in data:
            raise fail(join(path, key), "required key is missing")
    return data


def join(path: str, key: str | int) -> str:
    """Extend a field path: ``join("faults", 0) -> "faults[0]"``, ``join("a", "b") -> "a.b"``."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def read_number(value: Any, path: str, schema: NumberSchema) -> float | int:
    """Validate one number against its schema; ints are accepted for float fields."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(path, f"must be {schema.describe()}, got {value!r}")
    if schema.integer:
        if isinstance(value, float) and not value.is_integer():
            raise fail(path, f"must be {schema.describe()}, got {value!r}")
        out: float | int = int(value)
    else:
        out = float(value)
    if not math.isfinite(out):
        raise fail(path, f"must be {schema.describe()}, got {value!r}")
    lo_bad = schema.lo is not None and (out <= schema.lo if schema.lo_open else out < schema.lo)
    hi_bad = schema.hi is not None and out > schema.hi
    if lo_bad or hi_bad:
        raise fail(path, f"must be {schema.describe()}, got {value!r}")
    return out


def read_float(value: Any, path: str, lo: float | None, hi: float | None, unit: str = "",
               lo_open: bool = False) -> float:
    """Validate a float in ``[lo, hi]`` (or ``(lo, hi]``)."""
    return float(read_number(value, path, NumberSchema(lo, hi, unit, lo_open=lo_open)))


def read_optional_float(value: Any, path: str, lo: float | None, hi: float | None,
                        unit: str = "", lo_open: bool = False) -> float | None:
    """Like :func:`read_float` but ``None`` (YAML ``null``) passes through."""
    return None if value is None else read_float(value, path, lo, hi, unit, lo_open)


def read_str(value: Any, path: str, choices: Iterable[str] | None = None) -> str:
    """Validate a string, optionally one of ``choices``."""
    if choices is not None:
        choices = tuple(choices)
        if not isinstance(value, str) or value not in choices:
            raise fail(path, f"must be one of {', '.join(choices)}; got {value!r}")
        return value
    if not isinstance(value, str):
        raise fail(path, f"must be a string, got {type(value).__name__}")
    return value


def read_joints(data: Mapping[str, Any], path: str) -> tuple[str, ...]:
    """Read the target joints from ``joint: name`` or ``joints: [names]`` (exactly one)."""
    allowed = ", ".join(JOINT_NAMES)
    if ("joint" in data) == ("joints" in data):
        raise fail(join(path, "joint"), f"give exactly one of 'joint' (a name) or 'joints' "
                   f"(a list of names); allowed names: {allowed}")
    if "joint" in data:
        names: Any = [data["joint"]]
        base = join(path, "joint")
    else:
        names = data["joints"]
        base = join(path, "joints")
        if not isinstance(names, list | tuple) or not names:
            raise fail(base, f"must be a non-empty list of joint names ({allowed})")
    out: list[str] = []
    for k, name in enumerate(names):
        p = base if "joint" in data else join(base, k)
        if not isinstance(name, str) or name not in JOINT_NAMES:
            raise fail(p, f"unknown joint {name!r}; allowed: {allowed}")
        if name in out:
            raise fail(p, f"joint {name!r} listed twice")
        out.append(name)
    return tuple(out)


def build_params(cls: type, data: Any, path: str) -> Any:
    """Build a parameter dataclass from a mapping, validating every field by its schema.

    Nested dataclass fields (e.g. ``coefficients``) are built recursively.
    """
    flds = dataclasses.fields(cls)
    required = [f.name for f in flds
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    data = check_keys(data, path, [f.name for f in flds], required)
    kwargs: dict[str, Any] = {}
    for f in flds:
        if f.name not in data:
            continue
        p = join(path, f.name)
        if "schema" in f.metadata:
            kwargs[f.name] = read_number(data[f.name], p, f.metadata["schema"])
        elif dataclasses.is_dataclass(f.metadata.get("nested")):
            kwargs[f.name] = build_params(f.metadata["nested"], data[f.name], p)
        else:  # pragma: no cover - every parameter field declares a schema
            raise TypeError(f"field {cls.__name__}.{f.name} has no schema")
    try:
        return cls(**kwargs)
    except ValueError as exc:  # cross-field checks in __post_init__
        raise fail(path, str(exc)) from None


def params_to_dict(obj: Any) -> dict[str, Any]:
    """Plain-data form of a parameter dataclass (nested ones included)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = params_to_dict(v) if dataclasses.is_dataclass(v) else v
    return out
