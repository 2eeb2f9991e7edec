"""The result store: one directory, one append-only JSON-lines file, checksummed lines.

Layout of ``DIR``:

* ``episodes.jsonl`` -- one JSON object per finished episode, appended (and fsync'ed) as
  each finishes: the :class:`EpisodeKey` fields, ``key_id``, ``label``, ``oracle``,
  ``env_id``, ``env_kwargs``, ``n_steps``, ``dt``, ``fault_onsets``, ``trace``, every
  metric (NaN written as ``null``), and ``checksum``: the first 16 hex digits of the
  SHA-256 of the line's canonical JSON without that field. ``pandas.read_json(path,
  lines=True)`` reads it directly; :func:`load_results` also drops bad lines.
* ``traces/<key_id>.npz`` -- optional compact traces for figures, written atomically
  (temporary file + ``os.replace``) *before* their line, so a line implies its trace.
* ``.lock`` -- an exclusive ``flock`` held by the one writing sweep.

A kill mid-write leaves at most one torn last line; it fails its checksum, is treated as
not done (so the episode is redone), and the file is rewritten atomically without it
when the next writer opens the store. Duplicate keys cannot arise from a rerun (done
keys are skipped); if ever present, the first valid line wins. Every repair is said, one
warning per dropped line on the ``exo_gym.benchmark.store`` logger (stderr unless
logging is configured otherwise): its line number, why (torn or not JSON, checksum
mismatch, duplicate key) and its key when it can be read.
"""

from __future__ import annotations

import fcntl
import hashlib
import io
import json
import logging
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from exo_gym.benchmark.metrics import METRIC_NAMES
from exo_gym.benchmark.spec import EpisodeKey

RESULTS_FILE = "episodes.jsonl"
LOG = logging.getLogger(__name__)
TRACE_DIR = "traces"
KEY_FIELDS: tuple[str, ...] = (
    "policy", "param_hash", "scenario", "scenario_hash", "seed", "code_version", "env_hash",
)  # fmt: skip


def _clean(value: Any) -> Any:
    """JSON-safe: NaN/inf -> None, numpy -> Python, tuples -> lists."""
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "tolist"):
        return _clean(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _checksum(body: Mapping[str, Any]) -> str:
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def encode_line(body: Mapping[str, Any]) -> str:
    """One store line (with its checksum and the trailing newline) for a record body."""
    clean = _clean(dict(body))
    clean.pop("checksum", None)
    clean["checksum"] = _checksum(clean)
    return json.dumps(clean, sort_keys=True, separators=(",", ":"), allow_nan=False) + "\n"


def decode_line(line: str) -> dict[str, Any] | None:
    """The record of a store line, or None if it is torn, malformed or fails its checksum."""
    rec, _ = _decode(line)
    return rec


def _decode(line: str) -> tuple[dict[str, Any] | None, str]:
    """The record of a line, or None and why not."""
    try:
        obj = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None, "torn or not JSON (its episode is run again)"
    if not isinstance(obj, dict) or "checksum" not in obj or "key_id" not in obj:
        return None, "not a record (no checksum or key_id)"
    check = obj.pop("checksum")
    if check != _checksum(obj):
        return None, (f"checksum mismatch (changed after it was written), key "
                      f"{obj['key_id']} (its episode is run again)")
    return obj, ""


def read_store(out_dir: str | Path) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """Valid records of a store and what is wrong with each bad line.

    Parameters
    ----------
    out_dir : str or Path
        Store directory.

    Returns
    -------
    records : dict of str to dict
        ``key_id`` -> record (first valid line per key).
    problems : list of str
        One line per torn, corrupt, tampered or duplicate line: ``"line N: why"``.
    """
    path = Path(out_dir) / RESULTS_FILE
    if not path.is_file():
        return {}, []
    raw = path.read_bytes()
    records: dict[str, dict[str, Any]] = {}
    problems: list[str] = []
    for number, line in enumerate(raw.decode("utf-8", errors="replace").splitlines(), 1):
        if not line.strip():
            continue
        rec, why = _decode(line)
        if rec is not None and rec["key_id"] in records:
            why = f"duplicate of an earlier line of key {rec['key_id']} (the first is kept)"
        if why:
            problems.append(f"line {number}: {why}")
            continue
        assert rec is not None
        records[rec["key_id"]] = rec
    return records, problems


def read_records(out_dir: str | Path) -> tuple[dict[str, dict[str, Any]], int]:
    """Valid records of a store and the number of bad lines (see :func:`read_store`).

    Returns
    -------
    records : dict of str to dict
        ``key_id`` -> record (first valid line per key).
    n_bad : int
        Torn, corrupt, tampered or duplicate lines.
    """
    records, problems = read_store(out_dir)
    return records, len(problems)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with tmp.open("wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class ResultStore:
    """Writer of one store directory (context manager; holds the directory lock).

    Parameters
    ----------
    out_dir : str or Path
        Directory (created if missing).

    Raises
    ------
    RuntimeError
        If another process is writing to the same directory.
    """

    def __init__(self, out_dir: str | Path) -> None:
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self._lock = (self.dir / ".lock").open("a")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise RuntimeError(f"another sweep is writing to {str(self.dir)!r}") from None
        self.records, problems = read_store(self.dir)
        self.n_repaired = len(problems)
        path = self.dir / RESULTS_FILE
        # A line cut just before its newline is valid but must not swallow the next one.
        unterminated = path.is_file() and not path.read_bytes().endswith(b"\n")
        if problems or (unterminated and path.stat().st_size):
            for problem in problems:
                LOG.warning("repaired store %s: %s: line dropped", path, problem)
            if unterminated and not problems:
                LOG.warning("repaired store %s: last line had no newline: rewritten with one",
                            path)
            text = "".join(encode_line(r) for r in self.records.values())
            _atomic_write(self.dir / RESULTS_FILE, text.encode())
        self._fh = (self.dir / RESULTS_FILE).open("a", encoding="utf-8")

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file and release the lock."""
        if not self._fh.closed:
            self._fh.close()
        if not self._lock.closed:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()

    def done(self, key: EpisodeKey) -> bool:
        """Whether a valid record of ``key`` is stored."""
        return key.id in self.records

    def write(
        self,
        key: EpisodeKey,
        metrics: Mapping[str, float],
        extra: Mapping[str, Any] | None = None,
        trace: Mapping[str, np.ndarray] | None = None,
    ) -> dict[str, Any]:
        """Store one finished episode (its trace first, then its line, fsync'ed).

        Parameters
        ----------
        key : EpisodeKey
        metrics : mapping
            Metric name -> value.
        extra : mapping, optional
            Further fields (``label``, ``oracle``, ``n_steps``...).
        trace : mapping of str to ndarray, optional
            Compact trace, saved as ``traces/<key_id>.npz``.

        Returns
        -------
        dict
            The stored record.
        """
        body: dict[str, Any] = {**key.as_dict(), "key_id": key.id, **dict(extra or {})}
        body["trace"] = ""
        if trace is not None:
            (self.dir / TRACE_DIR).mkdir(exist_ok=True)
            buf = io.BytesIO()
            np.savez_compressed(buf, **dict(trace))  # type: ignore[arg-type]
            name = f"{TRACE_DIR}/{key.id}.npz"
            _atomic_write(self.dir / name, buf.getvalue())
            body["trace"] = name
        body.update({m: metrics.get(m, float("nan")) for m in METRIC_NAMES})
        line = encode_line(body)
        self._fh.write(line)
        self._fh.flush()
        os.fsync(self._fh.fileno())
        record = decode_line(line)
        assert record is not None
        self.records[key.id] = record
        return record


def records_frame(records: list[dict[str, Any]]) -> Any:
    """A DataFrame of store records, in a stable row and column order (see load_results)."""
    import pandas as pd

    front = ["policy", "label", "scenario", "seed", *METRIC_NAMES]
    if not records:
        return pd.DataFrame(columns=[*front, *KEY_FIELDS[1:]])
    df = pd.DataFrame.from_records(records)
    for m in METRIC_NAMES:
        # A store written before a metric existed has no column for it: NaN.
        df[m] = (pd.to_numeric(df[m], errors="coerce").astype(float) if m in df.columns
                 else float("nan"))
    df["seed"] = df["seed"].astype(int)
    rest = [c for c in df.columns if c not in front]
    df = df[[c for c in front if c in df.columns] + rest]
    order = ["label", "scenario", "seed", "key_id"]
    return df.sort_values(order, kind="stable").reset_index(drop=True)


def load_results(out_dir: str | Path) -> Any:
    """All valid episode records of a store as a DataFrame.

    Parameters
    ----------
    out_dir : str or Path
        Store directory.

    Returns
    -------
    pandas.DataFrame
        One row per episode, sorted by (label, scenario, seed); columns ``policy``,
        ``label``, ``scenario``, ``seed``, every metric (float, NaN where undefined), then
        the other key fields and metadata. Torn or corrupt lines are left out.
    """
    records, _ = read_records(out_dir)
    return records_frame(list(records.values()))


def load_trace(out_dir: str | Path, record: Mapping[str, Any]) -> dict[str, np.ndarray] | None:
    """The compact trace of a record (a row of :func:`load_results`), or None.

    Parameters
    ----------
    out_dir : str or Path
        Store directory.
    record : mapping
        A stored record; its ``trace`` field is a path relative to the store.

    Returns
    -------
    dict of str to ndarray or None
        The trace's arrays (read without unpickling); None when the record names no
        trace or its file is missing.

    Raises
    ------
    ValueError
        If the ``trace`` path is absolute or resolves (``..``, symbolic links) outside
        the store directory: a store line never makes the reader open another file.
    """
    name = str(record.get("trace") or "")
    if not name:
        return None
    root = Path(out_dir).resolve()
    rel = Path(name)
    path = (root / rel).resolve()
    if rel.is_absolute() or not path.is_relative_to(root):
        raise ValueError(f"trace {name!r} of record {record.get('key_id', '?')!r} resolves "
                         f"outside the store {str(root)!r}: refused (a trace is a path "
                         f"inside the store, e.g. '{TRACE_DIR}/<key_id>.npz')")
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}
