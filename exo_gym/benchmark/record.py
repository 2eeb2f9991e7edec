"""Episode records: per-step signals in preallocated numpy columns, plus metadata.

A :class:`Recorder` receives one step at a time (observation, action, ``info`` dict,
policy diagnostics) and writes each value into a column (one ``ndarray`` per key, shape
``(capacity, *value_shape)``, grown by doubling), so recording costs one
``ndarray.__setitem__`` per value rather than a dict copy. The first step's keys are
turned into a plan (the column of every ``info`` and diagnostics entry, nested ones
included); later steps with the same keys follow it without building a column name,
and a step whose keys differ takes the general path. :meth:`Recorder.finish` returns an
:class:`EpisodeRecord`, the input of :mod:`exo_gym.benchmark.metrics`.

Column names: ``obs``, ``action``, every ``info`` key (nested ``fault`` entries become
``fault.active``, ``fault.type``, ``fault.torque_added``, ``fault.sensor_error``) and every
diagnostics key prefixed ``diag.`` (``diag.fault_torque_hat``...). ``None`` values (a
detection time not yet set) are stored as NaN for numbers and ``""`` for strings.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exo_gym.joints import JOINT_NAMES

CUFF_NAMES: tuple[str, ...] = ("thigh_r", "shank_r", "thigh_l", "shank_l")
"""Order of the four ``cuff_force_n`` entries."""

# Names for the components of small vector columns in the pandas view.
_COMPONENT_NAMES: dict[str, tuple[str, ...]] = {
    "support": ("x_min", "x_max"),
    "com": ("x", "z"),
    "cuff_force_n": CUFF_NAMES,
}


class _Column:
    """One growable column; allocated on the first non-``None`` value."""

    __slots__ = ("data", "fill", "kind")

    def __init__(self) -> None:
        self.data: np.ndarray | None = None
        self.kind = ""  # "num", "bool", "str"
        self.fill: Any = None

    def allocate(self, value: Any, capacity: int) -> None:
        # Rows before the first non-None value keep the fill value (NaN, False or "").
        arr = np.asarray(value)
        dtype: Any
        fill: Any
        if arr.dtype.kind in "US":
            self.kind, dtype, fill = "str", object, ""
        elif arr.dtype.kind == "b":
            self.kind, dtype, fill = "bool", np.bool_, False
        elif arr.dtype.kind in "iuf":
            self.kind, dtype, fill = "num", np.float64, np.nan
        else:
            self.kind, dtype, fill = "str", object, ""
        self.fill = fill
        self.data = np.full((capacity, *arr.shape), fill, dtype=dtype)

    def grow(self, capacity: int) -> None:
        assert self.data is not None
        new = np.full((capacity, *self.data.shape[1:]), self.fill, dtype=self.data.dtype)
        new[: self.data.shape[0]] = self.data
        self.data = new


@dataclass
class EpisodeRecord:
    """A recorded episode: signal columns and metadata.

    Attributes
    ----------
    data : dict of str to ndarray
        Column name -> array of shape ``(n_steps, *value_shape)`` (row ``k`` holds the
        observation the policy saw, its action, the ``info`` of the step that action
        produced and the diagnostics after the action was chosen).
    meta : dict
        ``policy``, ``label``, ``scenario``, ``seed``, ``dt`` (s), ``fault_onsets`` (list of
        ``(joint, onset_s, channel, type)``), ``joint_names``, ``uses_ground_truth``,
        ``observation_structure`` (name -> ``(start, stop)``), ``wall_time_s``,
        ``terminated``, ``diverged`` (bool), ``policy_error`` (``""`` or the policy's
        ``"<ExceptionType>: <message>"``), ``body_weight_n`` (N, or None).
    """

    data: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        """Number of recorded steps."""
        return int(self.data["action"].shape[0]) if "action" in self.data else 0

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]

    def obs_part(self, name: str) -> np.ndarray:
        """A named part of the recorded observations, shape ``(n_steps, width)``."""
        start, stop = self.meta["observation_structure"][name]
        return self.data["obs"][:, start:stop]

    def to_pandas(self) -> Any:
        """One row per step, one column per scalar component.

        Vector columns are split with readable suffixes (``q_true_knee_r``,
        ``support_x_min``, ``cuff_force_n_shank_l``, ``obs_q_ref_waist``); metadata goes to
        ``DataFrame.attrs``.

        Returns
        -------
        pandas.DataFrame
            Shape ``(n_steps, n_components)``.
        """
        import pandas as pd

        cols: dict[str, np.ndarray] = {}
        joints = tuple(self.meta.get("joint_names", JOINT_NAMES))
        for key, arr in self.data.items():
            if key == "obs" and "observation_structure" in self.meta:
                for part, (start, stop) in self.meta["observation_structure"].items():
                    width = stop - start
                    names = joints if width == len(joints) else tuple(map(str, range(width)))
                    for i, n in enumerate(names):
                        cols[f"obs_{part}_{n}" if width > 1 else f"obs_{part}"] = arr[:, start + i]
                continue
            flat = arr.reshape(arr.shape[0], -1)
            if flat.shape[1] == 1 and arr.ndim == 1:
                cols[key] = arr
                continue
            names = _COMPONENT_NAMES.get(key.removeprefix("diag."), ())
            if len(names) != flat.shape[1]:
                names = joints if flat.shape[1] == len(joints) else ()
            if len(names) != flat.shape[1]:
                names = tuple(map(str, range(flat.shape[1])))
            for i, n in enumerate(names):
                cols[f"{key}_{n}"] = flat[:, i]
        df = pd.DataFrame(cols)
        df.attrs.update(self.meta)
        return df


@dataclass(frozen=True)
class _Plan:
    """Where each entry of a mapping goes: ``(key, sub-key or None, column)``."""

    size: int
    nested: tuple[tuple[str, int], ...]
    entries: tuple[tuple[str, str | None, _Column], ...]

    def matches(self, mapping: Mapping[str, Any]) -> bool:
        """Same number of entries at both levels (a renamed key shows as a KeyError)."""
        if len(mapping) != self.size:
            return False
        for key, size in self.nested:
            value = mapping.get(key)
            if not isinstance(value, Mapping) or len(value) != size:
                return False
        return True


class Recorder:
    """Collects one episode step by step into preallocated columns.

    Parameters
    ----------
    capacity : int
        Initial number of rows (grown by doubling when exceeded); pass the expected
        episode length to avoid any reallocation.
    """

    def __init__(self, capacity: int = 1024) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self._capacity = int(capacity)
        self._cols: dict[str, _Column] = {}
        self._n = 0
        # Plans of the info and diagnostics mappings: ((key, sub-key or None, column), ...)
        # with the sizes that identify the mappings they were made from.
        self._info_plan: _Plan | None = None
        self._diag_plan: _Plan | None = None

    def _column(self, name: str) -> _Column:
        col = self._cols.get(name)
        if col is None:
            col = self._cols[name] = _Column()
        return col

    def _put(self, col: _Column, value: Any) -> None:
        data = col.data
        if data is None:
            if value is None:
                return
            col.allocate(value, self._capacity)
            data = col.data
        data[self._n] = col.fill if value is None else value  # type: ignore[index]

    def _plan(self, mapping: Mapping[str, Any], prefix: str) -> _Plan:
        # info's nested mappings (``fault``) are flattened; diagnostics values are not.
        flatten = not prefix
        entries: list[tuple[str, str | None, _Column]] = []
        sizes: list[tuple[str, int]] = []
        for key, value in mapping.items():
            if flatten and isinstance(value, Mapping):
                sizes.append((key, len(value)))
                entries += [(key, sub, self._column(f"{prefix}{key}.{sub}")) for sub in value]
            else:
                entries.append((key, None, self._column(f"{prefix}{key}")))
        return _Plan(len(mapping), tuple(sizes), tuple(entries))

    def _record(self, mapping: Mapping[str, Any], plan: _Plan | None, prefix: str) -> _Plan:
        """Write one mapping's values by its plan (made anew if the keys changed)."""
        if plan is None or not plan.matches(mapping):
            plan = self._plan(mapping, prefix)
        put, n = self._put, self._n
        try:
            for key, sub, col in plan.entries:
                value = mapping[key] if sub is None else mapping[key][sub]
                data = col.data
                if data is None or value is None:
                    put(col, value)
                else:
                    data[n] = value
        except KeyError:
            # Same sizes, other keys: write the row again by a fresh plan (the entries
            # written before the missing key get the same values again).
            plan = self._plan(mapping, prefix)
            for key, sub, col in plan.entries:
                put(col, mapping[key] if sub is None else mapping[key][sub])
        return plan

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        info: Mapping[str, Any],
        diagnostics: Mapping[str, Any] | None = None,
        reward: float | None = None,
    ) -> None:
        """Record one step.

        Parameters
        ----------
        obs : ndarray
            The observation the policy acted on.
        action : ndarray, shape (7,)
            The action (N m).
        info : mapping
            The env's ``info`` after the step; a nested ``fault`` mapping is flattened.
        diagnostics : mapping, optional
            ``policy.diagnostics()``; stored with the prefix ``diag.``.
        reward : float, optional
            The step's reward, stored as column ``reward``.
        """
        if self._n == self._capacity:
            self._capacity *= 2
            for col in self._cols.values():
                if col.data is not None:
                    col.grow(self._capacity)
        put = self._put
        put(self._column("obs"), obs)
        put(self._column("action"), action)
        if reward is not None:
            put(self._column("reward"), reward)
        self._info_plan = self._record(info, self._info_plan, "")
        if diagnostics:
            self._diag_plan = self._record(diagnostics, self._diag_plan, "diag.")
        self._n += 1

    def finish(self, meta: Mapping[str, Any] | None = None) -> EpisodeRecord:
        """Trim the columns to the recorded length and return the record.

        Parameters
        ----------
        meta : mapping, optional
            Episode metadata (see :class:`EpisodeRecord`).

        Returns
        -------
        EpisodeRecord
        """
        data = {k: c.data[: self._n].copy() for k, c in self._cols.items() if c.data is not None}
        return EpisodeRecord(data=data, meta=dict(meta or {}))


class _BatchColumn(_Column):
    """One column of ``n`` copies, ``(capacity, n, *value_shape)``; allocated on the first
    value that is not ``None`` in some copy."""

    __slots__ = ("first",)

    def __init__(self, n: int) -> None:
        super().__init__()
        # First step with a value (not None) per copy; a copy whose episode ends before
        # it has no such column, as a single Recorder would not.
        self.first = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)

    def allocate_copies(self, sample: Any, n: int, capacity: int) -> None:
        probe = _Column()
        probe.allocate(sample, 1)
        self.kind, self.fill = probe.kind, probe.fill
        shape = np.shape(sample)
        assert probe.data is not None
        self.data = np.full((capacity, n, *shape), self.fill, dtype=probe.data.dtype)


class BatchRecorder:
    """Collects ``n`` episodes stepped together (a vector env) into batched columns.

    Copy ``i``'s :class:`EpisodeRecord` (:meth:`finish`) holds the same columns, dtypes
    and values as a :class:`Recorder` fed copy ``i``'s observations, actions, ``info``
    and diagnostics one step at a time: numbers as float64, flags as bool, strings as
    objects, ``None`` as NaN, False or ``""`` after a column's first value, and no column
    for a key that never had a value within the copy's episode.

    Parameters
    ----------
    n : int
        Number of copies (>= 1).
    capacity : int
        Initial number of rows (grown by doubling).
    none_as_nan : iterable of str
        Diagnostics keys whose NaN entries stand for ``None`` in the single policy's
        diagnostics (a vector controller's ``detection_time``).

    Notes
    -----
    The batched ``info`` is gymnasium's ``SyncVectorEnv`` layout: each value has a
    leading axis of copies; its ``_key`` masks are not recorded. Object arrays hold a
    copy's value per element: ``None``, a string, or a tuple (stored along a trailing
    axis, as a :class:`Recorder` stores a tuple).
    """

    def __init__(self, n: int, capacity: int = 1024, none_as_nan: Any = ()) -> None:
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ValueError(f"n must be an int >= 1, got {n!r}")
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.n = int(n)
        self._capacity = int(capacity)
        self._cols: dict[str, _BatchColumn] = {}
        self._n = 0
        self._none_nan = frozenset(f"diag.{k}" for k in none_as_nan)
        self._finished = False

    def _put(self, name: str, value: Any) -> None:
        col = self._cols.get(name)
        if col is None:
            col = self._cols[name] = _BatchColumn(self.n)
        k = self._n
        if type(value) is np.ndarray and value.dtype != object:
            if name in self._none_nan:
                missing = np.isnan(value)
                if missing.all():
                    return
                if col.data is None:
                    col.allocate_copies(value[np.flatnonzero(~missing)[0]], self.n, self._capacity)
                col.first[~missing & (col.first > k)] = k
            elif col.data is None:
                col.allocate_copies(value[0], self.n, self._capacity)
                col.first[:] = k
            col.data[k] = value  # type: ignore[index]
            return
        items = list(value)
        if len(items) != self.n:
            raise ValueError(f"info/diagnostics value {name!r} must have {self.n} rows, got "
                             f"{len(items)}")
        present = [x is not None for x in items]
        if not any(present):
            return
        if col.data is None:
            col.allocate_copies(items[present.index(True)], self.n, self._capacity)
        first = col.first
        row = col.data[k]  # type: ignore[index]
        for i, x in enumerate(items):
            if x is None:
                row[i] = col.fill
                continue
            if first[i] > k:
                first[i] = k
            row[i] = x

    def _mapping(self, mapping: Mapping[str, Any], prefix: str, flatten: bool) -> None:
        for key, value in mapping.items():
            if key.startswith("_"):
                continue  # a SyncVectorEnv mask
            if flatten and isinstance(value, Mapping):
                for sub, v in value.items():
                    if not sub.startswith("_"):
                        self._put(f"{prefix}{key}.{sub}", v)
            else:
                self._put(f"{prefix}{key}", value)

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        info: Mapping[str, Any],
        diagnostics: Mapping[str, Any] | None = None,
        reward: np.ndarray | None = None,
    ) -> None:
        """Record one step of every copy.

        Parameters
        ----------
        obs : ndarray, shape (n, n_obs)
            The observations the policy acted on.
        action : ndarray, shape (n, 7)
            The actions (N m).
        info : mapping
            The vector env's batched ``info`` after the step.
        diagnostics : mapping, optional
            The vector policy's diagnostics (each value with a leading axis of copies).
        reward : ndarray, shape (n,), optional
            The step's rewards.
        """
        self._check_open()
        if self._n == self._capacity:
            self._capacity *= 2
            for col in self._cols.values():
                if col.data is not None:
                    col.grow(self._capacity)
        self._put("obs", np.asarray(obs, dtype=np.float64))
        self._put("action", np.asarray(action, dtype=np.float64))
        if reward is not None:
            self._put("reward", np.asarray(reward, dtype=np.float64))
        self._mapping(info, "", True)
        if diagnostics:
            self._mapping(diagnostics, "diag.", False)
        self._n += 1

    def finish(self, lengths: Any, metas: Any = None) -> list[EpisodeRecord]:
        """Each copy's record, cut to its own episode length; ends the recording.

        Each batched column is released as soon as it has been split among the copies,
        so the peak memory is about one batch's columns, not two. The recorder takes no
        further step nor a second ``finish``.

        Parameters
        ----------
        lengths : sequence of int, shape (n,)
            Recorded steps of each copy's episode (its last step included).
        metas : sequence of mapping, optional
            Each copy's metadata (see :class:`EpisodeRecord`).

        Returns
        -------
        list of EpisodeRecord
            One per copy, in copy order.

        Raises
        ------
        RuntimeError
            If the recorder has already finished.
        """
        self._check_open()
        lengths = [int(v) for v in lengths]
        if len(lengths) != self.n or min(lengths) < 0 or max(lengths) > self._n:
            raise ValueError(f"lengths must be {self.n} ints in [0, {self._n}], got {lengths}")
        metas = list(metas) if metas is not None else [{}] * self.n
        if len(metas) != self.n:
            raise ValueError(f"metas must hold {self.n} mappings, got {len(metas)}")
        self._finished = True
        data: list[dict[str, np.ndarray]] = [{} for _ in range(self.n)]
        cols, self._cols = self._cols, {}
        for key in list(cols):  # insertion order: every copy's columns in recorded order
            col = cols.pop(key)
            if col.data is not None:
                for i, m in enumerate(lengths):
                    if col.first[i] < m:
                        data[i][key] = col.data[:m, i].copy()
            del col  # the batched column goes before the next one is split
        return [EpisodeRecord(data=d, meta=dict(m)) for d, m in zip(data, metas, strict=True)]

    def _check_open(self) -> None:
        if self._finished:
            raise RuntimeError("this BatchRecorder has finished: start a new one")
