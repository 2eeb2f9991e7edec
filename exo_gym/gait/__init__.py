"""Gait reference of exo_gym: normative data, ZMP-consistent walking pattern, intent.

* :class:`GaitReference` - q_d, q_d', q_d'' of the 7 joints for level walking on pinned
  flat feet, designed so the nominal multi-body ZMP stays in the support
  (:mod:`exo_gym.gait.design`, :mod:`exo_gym.gait.pattern`).
* :class:`WaistProfile` - the waist's Fourier profile (a make-time parameter).
* :class:`HumanIntent` - the wearer's intended gait with stride-to-stride variability.
* :mod:`exo_gym.gait.kinematics` - planar forward kinematics on a flat stance foot.
* :mod:`exo_gym.gait.normative` - the shipped normative data and Fourier helpers.
"""

from __future__ import annotations

from exo_gym.gait import kinematics, normative
from exo_gym.gait.intent import HumanIntent
from exo_gym.gait.reference import GaitReference
from exo_gym.gait.waist import WaistProfile

__all__ = ["GaitReference", "HumanIntent", "WaistProfile", "kinematics", "normative"]
