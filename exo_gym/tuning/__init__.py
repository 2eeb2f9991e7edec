"""Parameter tuning: harmony search sampler, search-space helpers and study runners."""

from exo_gym.tuning.harmony import HarmonySearchSampler
from exo_gym.tuning.spaces import (
    odd_ratio_pairs,
    parse_odd_ratio,
    suggest_above,
    suggest_from_bounds,
    suggest_odd_ratio,
    validate_bounds,
)
from exo_gym.tuning.studies import SAMPLER_NAMES, make_sampler, run_study

__all__ = [
    "SAMPLER_NAMES",
    "HarmonySearchSampler",
    "make_sampler",
    "odd_ratio_pairs",
    "parse_odd_ratio",
    "run_study",
    "suggest_above",
    "suggest_from_bounds",
    "suggest_odd_ratio",
    "validate_bounds",
]
