"""When a learning curve has plateaued: the stop rule of a training run.

A run trains up to its budget (env steps), or stops earlier once its evaluation curve
(the deterministic evaluations of ``eval.csv``, mean return ``E_1 .. E_n`` at env steps
``s_1 .. s_n``) has plateaued. :class:`PlateauRule` says it has at evaluation ``n`` when

* ``s_n >= min_env_steps`` (never before a minimum budget), and
* ``n > window``, and the last ``window`` evaluations improved the best return of the
  evaluations before them by at most ``tolerance`` times the curve's range::

      max(E_{n-w+1} .. E_n) - max(E_1 .. E_{n-w}) <= tolerance * (max(E_1..E_n) - min(E_1..E_n))

Why this form: the best return so far is what an exported agent could be, so a window
without a new best (beyond a small share of what was learned) is a window in which more
training bought nothing; the range makes the rule independent of the reward's scale and
sign. A curve still rising by a constant step per evaluation plateaus only after about
``window / tolerance`` evaluations, beyond any budget of this programme; a flat curve
stops at the first chance after the minimum; a curve that jumps stops ``window``
evaluations after its last jump. Evaluations are few noisy episodes, so a larger window
protects against stopping on a lucky or unlucky evaluation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class PlateauRule:
    """The plateau stop rule (module docstring).

    Attributes
    ----------
    window : int
        Evaluations without a new best (>= 1).
    tolerance : float
        Share of the curve's range a new best must exceed, in [0, 1).
    min_env_steps : int
        Env steps (1 kHz) before which a run never stops (>= 0).
    """

    window: int = 8
    tolerance: float = 0.02
    min_env_steps: int = 2_000_000

    def __post_init__(self) -> None:
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 1:
            raise ValueError(f"plateau window must be an int >= 1 (evaluations), got "
                             f"{self.window!r}")
        if not 0.0 <= float(self.tolerance) < 1.0:
            raise ValueError(f"plateau tolerance must be in [0, 1), got {self.tolerance!r}")
        if not isinstance(self.min_env_steps, int) or self.min_env_steps < 0:
            raise ValueError(f"plateau min_env_steps must be an int >= 0, got "
                             f"{self.min_env_steps!r}")

    def plateaued(self, returns: Sequence[float], env_steps: Sequence[int]) -> bool:
        """Whether the curve so far (evaluation returns at env steps) has plateaued."""
        e = np.asarray(returns, dtype=float)
        s = np.asarray(env_steps, dtype=float)
        if e.shape != s.shape:
            raise ValueError(f"returns and env_steps must have one value per evaluation, got "
                             f"{e.shape} and {s.shape}")
        n, w = e.size, self.window
        if n <= w or s[-1] < self.min_env_steps or not np.all(np.isfinite(e)):
            return False
        gain = e[n - w:].max() - e[: n - w].max()
        return bool(gain <= self.tolerance * (e.max() - e.min()))

    def first_stop(self, returns: Sequence[float], env_steps: Sequence[int]) -> int | None:
        """The number of evaluations at which the rule first stops the curve (None: never)."""
        for n in range(1, len(returns) + 1):
            if self.plateaued(returns[:n], env_steps[:n]):
                return n
        return None

    def to_dict(self) -> dict[str, Any]:
        """Plain form (run records)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PlateauRule:
        """Inverse of :meth:`to_dict` (unknown keys raise ValueError)."""
        bad = sorted(set(data) - set(cls.__dataclass_fields__))
        if bad:
            raise ValueError(f"unknown plateau key(s) {bad}; allowed: window, tolerance, "
                             "min_env_steps")
        return cls(**dict(data))
