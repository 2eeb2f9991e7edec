"""Fault onset schedules: when a fault starts, how it develops, when it ends.

A fault's effect is written for its fully developed state, ``f(u)``; the schedule's
profile ``beta(t)`` in [0, 1] blends it in::

    u_faulty = u + beta(t) * (f(u) - u)

    beta(t) = 0                                   t < T_f  or  t >= T_end
            = 1                                   T_f <= t < T_end, abrupt
            = 1 - exp(-kappa (t - T_f))           T_f <= t < T_end, incipient

Times are compared with a tolerance of :data:`TIME_EPS_S` so that a control clock
built as ``k * dt`` (``300 * 0.01`` may be ``2.9999999999999996``) starts a fault at
the intended step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, Literal

Profile = Literal["abrupt", "incipient"]
PROFILES: Final[tuple[str, ...]] = ("abrupt", "incipient")

TIME_EPS_S: Final[float] = 1e-9
"""Tolerance (s) when comparing the control clock with onset and end times."""


@dataclass(frozen=True)
class Schedule:
    """Onset time, development profile and optional end time of one fault.

    Parameters
    ----------
    onset : float
        Onset time T_f (s), >= 0.
    profile : {"abrupt", "incipient"}
        Step, or exponential approach ``1 - exp(-kappa (t - T_f))``.
    kappa : float or None
        Growth rate (1/s) of an incipient fault, > 0; must be None when abrupt.
    end : float or None
        Time (s) from which the fault is gone (beta = 0); None for never. Must be
        greater than ``onset``.
    """

    onset: float = 0.0
    profile: Profile = "abrupt"
    kappa: float | None = None
    end: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.onset) and self.onset >= 0.0):
            raise ValueError(f"onset must be a finite time >= 0 s, got {self.onset}")
        if self.profile not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}, got {self.profile!r}")
        if self.profile == "incipient":
            if self.kappa is None or not (math.isfinite(self.kappa) and self.kappa > 0.0):
                raise ValueError(f"kappa must be > 0 1/s for an incipient profile, "
                                 f"got {self.kappa}")
        elif self.kappa is not None:
            raise ValueError("kappa applies only to profile 'incipient'; use null for 'abrupt'")
        if self.end is not None and not (math.isfinite(self.end) and self.end > self.onset):
            raise ValueError(f"end must be > onset ({self.onset} s) or null, got {self.end}")

    def started(self, t: float) -> bool:
        """True once ``t`` has reached the onset (the fault may have ended since)."""
        return t >= self.onset - TIME_EPS_S

    def active(self, t: float) -> bool:
        """True on ``[onset, end)``: the fault is present (beta may still be 0 at onset)."""
        return self.started(t) and (self.end is None or t < self.end - TIME_EPS_S)

    def beta(self, t: float) -> float:
        """Profile value at time ``t`` (s), in [0, 1]."""
        if not self.active(t):
            return 0.0
        if self.profile == "abrupt":
            return 1.0
        assert self.kappa is not None
        return 1.0 - math.exp(-self.kappa * max(t - self.onset, 0.0))
