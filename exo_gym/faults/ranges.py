"""The allowed range of every scenario-card field and every ``gym.make`` argument.

This module is the one place where these numbers live. The card loader
(:mod:`exo_gym.faults.scenario`; the fault parameters' own ranges sit in the field
metadata of :mod:`exo_gym.faults.params`), ``gym.make`` (:mod:`exo_gym.env.config`),
the wearer model (:mod:`exo_gym.gait.intent`) and the documentation tables
(``docs/faults.md``, ``docs/env.md``, checked against :func:`markdown_table` by the
tests) all read them from here; :func:`fault_param_ranges` lists the fault
parameters' for the docs.

Cuff stability bound
--------------------
The cuff force (:mod:`exo_gym.env.interaction`) is computed once per control period
``T`` from the state at its start and held over the ``n`` physics substeps of
MuJoCo's semi-implicit Euler integrator. Both of its matrices in joint space are
multiples of one geometric matrix, ``K G(q)`` and ``B G(q)`` with ``G = J^T J``, so
``M^-1 G`` diagonalises them together: each mode is a point mass
``m = 1 / lambda`` on a spring ``K`` and a damper ``B``. Over one period a held
force ``f`` moves it by ``x' = x + T v + beta T^2 f / m``, ``v' = v + T f / m``, with
``beta = (n + 1) / (2 n)`` in (1/2, 1] (1 for one substep). With ``z = B T lambda``
and ``w = K T^2 lambda`` the map of ``(x, T v)`` has trace ``2 - beta w - z`` and
determinant ``1 - z + (1 - beta) w``; Jury's test gives the stability condition::

    z + (beta - 1/2) w < 2      <=      T lambda (B + K T / 2) < 2   (any n)

(the other condition, ``(1 - beta) K T < B`` plus the joints' own damping, bounds a
slow growth of at most ``(1 - beta) w / 2`` per period that joint friction and any
feedback controller absorb). Over the reference gait ``lambda`` is at most 2.30 1/kg
for the default wearer and 3.96 1/kg at the corners of the allowed wearers and plant
uncertainty (the largest: a light, tall wearer with half the segment masses and
inertias; long levers, the fixed armature dominating), so :data:`CUFF_INV_MASS_MAX`
= 4 1/kg bounds it (``tests/test_ranges.py`` recomputes these corners). A safety
factor of 2 gives the *cuff stability number*::

    S = T * CUFF_INV_MASS_MAX * (B + K T / 2) <= 1                              (1)

At the default control period of 1 ms every pair of the ranges below satisfies (1):
``B + K T / 2 <= 150 + 100 = 250`` N s/m. The environment checks (1) for its own
control period (:func:`cuff_stability_number`), so a slower control rate needs softer
cuffs. Without the margin the default wearer diverges at zero torque from about
``B = 2 / (T lambda) = 870`` N s/m.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from exo_gym.faults._validate import NumberSchema
from exo_gym.faults.params import PARAMS
from exo_gym.model.anthropometry import SUBJECT_HEIGHT_M, SUBJECT_MASS_KG

STRIDE_TIME_CV_MAX = 0.1
"""Largest coefficient of variation of the wearer's stride time (fraction)."""
AMPLITUDE_CV_MAX = 0.2
"""Largest coefficient of variation of the wearer's joint amplitude (fraction)."""

CUFF_INV_MASS_MAX = 4.0
"""Bound (1/kg) of the largest inverse modal mass ``lambda`` the cuffs see."""
CUFF_REFERENCE_PERIOD_S = 1e-3
"""Control period (s) at which the cuff ranges below satisfy bound (1)."""
CUFF_STIFFNESS_MAX = 2e5
"""Largest cuff stiffness (N/m)."""
CUFF_DAMPING_MAX = 150.0
"""Largest cuff damping (N s/m)."""


def cuff_stability_number(stiffness_n_m: float, damping_n_s_m: float,
                          control_period_s: float) -> float:
    """Stability number ``S`` of bound (1) of the module docstring (stable if ``S <= 1``).

    Parameters
    ----------
    stiffness_n_m : float
        Cuff stiffness K (N/m).
    damping_n_s_m : float
        Cuff damping B (N s/m).
    control_period_s : float
        Period T (s) over which the cuff force is held.

    Returns
    -------
    float
        ``T * CUFF_INV_MASS_MAX * (B + K T / 2)``; 2 is the stability limit of the
        stiffest mode, 1 leaves a factor 2 of margin.
    """
    t = float(control_period_s)
    return t * CUFF_INV_MASS_MAX * (float(damping_n_s_m) + 0.5 * float(stiffness_n_m) * t)


def _n(lo: float | None, hi: float | None, unit: str, doc: str, *, lo_open: bool = False,
       integer: bool = False) -> NumberSchema:
    return NumberSchema(lo, hi, unit, integer, lo_open, doc)


CARD_RANGES: Mapping[str, NumberSchema] = {
    "duration": _n(0.0, 3600.0, "s", "episode length", lo_open=True),
    "faults[].onset": _n(0.0, None, "s", "onset T_f, at most the duration"),
    "faults[].kappa": _n(0.0, 1000.0, "1/s", "incipient rate (profile incipient only)",
                         lo_open=True),
    "faults[].end": _n(0.0, None, "s", "end time, after the onset, or null", lo_open=True),
    "noise.torque": _n(0.0, 1.0, "fraction of the command", "torque-noise amplitude"),
    "noise.encoder_std": _n(0.0, 0.1, "rad", "encoder noise standard deviation"),
    "uncertainty.mass": _n(0.0, 0.5, "fraction", "segment mass spread"),
    "uncertainty.inertia": _n(0.0, 0.5, "fraction", "segment inertia spread"),
    "uncertainty.com": _n(0.0, 0.5, "fraction", "segment CoM distance spread"),
    "uncertainty.friction": _n(0.0, 0.5, "fraction", "joint friction spread"),
    "human.stride_time_cv": _n(0.0, STRIDE_TIME_CV_MAX, "fraction",
                               "stride time coefficient of variation"),
    "human.amplitude_cv": _n(0.0, AMPLITUDE_CV_MAX, "fraction",
                             "joint amplitude coefficient of variation"),
    "human.cuff_stiffness": _n(0.0, CUFF_STIFFNESS_MAX, "N/m",
                               "cuff stiffness override, or null", lo_open=True),
    "human.cuff_damping": _n(0.0, CUFF_DAMPING_MAX, "N s/m", "cuff damping override, or null"),
    "disturbance.amplitude": _n(0.0, 1000.0, "N m", "peak (sinusoidal) or RMS (band_limited)"),
    "disturbance.frequency_hz": _n(0.0, 100.0, "Hz", "sinusoidal only", lo_open=True),
    "disturbance.phase": _n(-6.283185307179586, 6.283185307179586, "rad", "sinusoidal only"),
    "disturbance.band_hz[]": _n(0.0, 100.0, "Hz", "band_limited only: [low, high], low < high"),
    "disturbance.components": _n(1, 256, "", "band_limited only", integer=True),
    "disturbance.onset": _n(0.0, None, "s", "start time"),
    "disturbance.end": _n(0.0, None, "s", "end time, after the onset, or null", lo_open=True),
}
"""Numeric card fields (outside the fault ``params``, see :data:`exo_gym.faults.params.PARAMS`)."""

ENV_RANGES: Mapping[str, NumberSchema] = {
    "subject.mass_kg": _n(*SUBJECT_MASS_KG, "kg", "wearer's body mass"),
    "subject.height_m": _n(*SUBJECT_HEIGHT_M, "m", "wearer's standing height"),
    "stride_time": _n(1.0, 1.6, "s", "gait cycle duration"),
    "duration": _n(0.0, 600.0, "s", "episode length, or None for the scenario's",
                   lo_open=True),
    "control_hz": _n(50.0, 5000.0, "Hz", "control (env.step) rate"),
    "physics_hz": _n(50.0, 20000.0, "Hz", "physics rate, a whole multiple of control_hz"),
    "fall_tolerance_s": _n(0.0, 1.0, "s", "time the ZMP margin may stay negative"),
    "cuff_stiffness_n_m": _n(0.0, CUFF_STIFFNESS_MAX, "N/m", "cuff stiffness K"),
    "cuff_damping_n_s_m": _n(0.0, CUFF_DAMPING_MAX, "N s/m", "cuff damping B"),
    "reset_noise_scale": _n(0.0, 0.2, "rad", "initial joint-angle perturbation"),
    "w_tracking": _n(0.0, 1e3, "", "reward weight"),
    "w_zmp": _n(0.0, 1e3, "", "reward weight"),
    "w_effort": _n(0.0, 1e3, "", "reward weight"),
    "w_interaction": _n(0.0, 1e3, "", "reward weight"),
    "torque_limits[]": _n(0.0, 1000.0, "N m", "7 actuator limits, or one for all",
                          lo_open=True),
    "render_width": _n(16, 4096, "px", "image width", integer=True),
    "render_height": _n(16, 4096, "px", "image height", integer=True),
    "foot_friction": _n(0.0, 3.0, "-", "contact only: sole-floor friction", lo_open=True),
    "fall_height_fraction": _n(0.3, 0.95, "-", "contact only: fall below this hip height"),
    "fall_trunk_pitch_deg": _n(10.0, 90.0, "deg", "contact only: fall beyond this pitch"),
    "simbicon_cd": _n(0.0, 5.0, "rad/m", "swing-hip gain on the CoM position error"),
    "simbicon_cv": _n(0.0, 5.0, "rad s/m", "swing-hip gain on the CoM velocity error"),
    "simbicon_torso_gain": _n(0.0, 2.0, "rad/rad", "stance-hip gain on the trunk pitch"),
    "harness_stiffness_n_m": _n(0.0, 1e5, "N/m", "contact only: harness stiffness"),
    "harness_damping_n_s_m": _n(0.0, 1e4, "N s/m", "contact only: harness damping"),
}
"""Numeric ``gym.make`` keyword arguments of ``ExoFault-v0`` / ``ExoFaultContact-v0``."""


def fault_param_ranges() -> dict[str, NumberSchema]:
    """Every fault parameter's range, from the field metadata of the parameter classes.

    Returns
    -------
    dict
        ``"<channel> <type>: params.<name>"`` (nested ones as ``coefficients.<name>``)
        to its schema, in :data:`exo_gym.faults.params.PARAMS` order.
    """
    out: dict[str, NumberSchema] = {}

    def add(prefix: str, cls: type) -> None:
        for f in dataclasses.fields(cls):
            if "nested" in f.metadata:
                add(f"{prefix}{f.name}.", f.metadata["nested"])
            else:
                out[f"{prefix}{f.name}"] = f.metadata["schema"]

    for (channel, ftype), cls in PARAMS.items():
        add(f"{channel} {ftype}: params.", cls)
    return out


def markdown_table(ranges: Mapping[str, NumberSchema]) -> str:
    """The documentation table of ``ranges``: one row per field.

    Parameters
    ----------
    ranges : mapping
        :data:`CARD_RANGES` or :data:`ENV_RANGES`.

    Returns
    -------
    str
        A Markdown table (field, allowed values, meaning), newline-terminated.
    """
    rows = ["| field | allowed | meaning |", "|---|---|---|"]
    rows += [f"| `{name}` | {s.describe()} | {s.doc} |" for name, s in ranges.items()]
    return "\n".join(rows) + "\n"


if __name__ == "__main__":  # pragma: no cover - prints the tables for the docs
    print(markdown_table(CARD_RANGES))
    print(markdown_table(fault_param_ranges()))
    print(markdown_table(ENV_RANGES))
