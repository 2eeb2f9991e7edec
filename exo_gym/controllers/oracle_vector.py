"""The oracles over the copies of a vector env: ``make_vector("smc_oracle", venv)``...

Each is its single oracle (:mod:`exo_gym.controllers.oracle`) on state arrays of shape
(n, 7): the same law over copies (:mod:`exo_gym.controllers.vector`) with the true
fault of each copy's last step cancelled. :meth:`observe_info` takes the vector env's
batched ``info`` (``info["fault"]["torque_added"]`` of shape (n, 7)...); row ``i`` gives
the same bits as a single oracle that saw copy ``i``'s observations and ``info``.
"""

# State arrays gain a leading axis of copies, which the single classes' annotations
# do not describe.
# mypy: disable-error-code="assignment,misc,override"

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from exo_gym.controllers.linalg import with_rows
from exo_gym.controllers.oracle import (
    LOE_TYPE,
    AFTCOracle,
    AFTCOracleParams,
    PFTCOracleParams,
    SMCOracleParams,
    TrueFaultCancellation,
)
from exo_gym.controllers.params import ParamsBase
from exo_gym.controllers.vector import AFTCVector, PFTCVector, SMCVector, VectorController
from exo_gym.joints import N_JOINTS


def _fault_rows(info: Any, key: str, n: int, dtype: type) -> np.ndarray:
    """``info["fault"][key]`` of ``n`` copies as an (n, 7) array (ValueError naming the key
    otherwise)."""
    try:
        value = info["fault"][key]
    except (KeyError, TypeError):
        raise ValueError(f"info lacks ['fault'][{key!r}] (the oracle needs it)") from None
    arr: np.ndarray = np.asarray(value, dtype=dtype)
    if arr.shape != (n, N_JOINTS):
        raise ValueError(f"info['fault'][{key!r}] must have shape ({n}, {N_JOINTS}) for {n} "
                         f"copies, got {arr.shape}")
    return arr


class TrueFaultCancellationRows:
    """Mixin before :class:`TrueFaultCancellation` and a controller over copies: the
    known fault, its torque and the effectiveness per copy, (n, 7).
    :meth:`TrueFaultCancellation.observe_info` then takes the vector env's batched
    ``info`` (``info["fault"]["torque_added"]`` of shape (n, 7), ``type`` one tuple of 7
    strings per copy)."""

    num_envs: int
    params: Any
    last_action: np.ndarray
    _fault: np.ndarray
    _known: np.ndarray
    _gain: np.ndarray

    def _reset_state(self) -> None:
        super()._reset_state()  # type: ignore[misc]
        z = np.zeros((self.num_envs, N_JOINTS))
        self._fault, self._known, self._gain = z, z.copy(), np.ones_like(z)

    def _reset_rows(self, rows: np.ndarray) -> None:
        super()._reset_rows(rows)  # type: ignore[misc]
        self._fault = with_rows(self._fault, rows, 0.0)
        self._known = with_rows(self._known, rows, 0.0)
        self._gain = with_rows(self._gain, rows, 1.0)

    def _fault_values(self, info: dict, key: str, dtype: type) -> np.ndarray:
        """``info["fault"][key]`` of the batched ``info``, (n, 7)."""
        return _fault_rows(info, key, self.num_envs, dtype)

    def _loe_mask(self, types: Any) -> np.ndarray:
        """:meth:`TrueFaultCancellation._loe_mask` of every copy (one tuple each), (n, 7)."""
        rows = types if types is not None else [None] * self.num_envs
        return np.array([[k == LOE_TYPE for k in (t or [""] * N_JOINTS)] for t in rows],
                        dtype=bool)


class SMCOracleVector(TrueFaultCancellationRows, TrueFaultCancellation, SMCVector):
    """``smc_oracle`` over copies (``make_vector("smc_oracle", venv)``)."""

    name = "smc_oracle"
    param_file = "smc"
    Params: ClassVar[type[ParamsBase]] = SMCOracleParams
    params: SMCOracleParams


class PFTCOracleVector(TrueFaultCancellationRows, TrueFaultCancellation, PFTCVector):
    """``pftc_oracle`` over copies (``make_vector("pftc_oracle", venv)``)."""

    name = "pftc_oracle"
    param_file = "pftc"
    Params: ClassVar[type[ParamsBase]] = PFTCOracleParams
    params: PFTCOracleParams


class AFTCOracleVector(TrueFaultCancellationRows, TrueFaultCancellation, AFTCVector):
    """``aftc_oracle`` over copies (``make_vector("aftc_oracle", venv)``): the true fault
    where the AFTC over copies cancels its estimate, blanked copies included."""

    name = "aftc_oracle"
    param_file = "aftc"
    Params: ClassVar[type[ParamsBase]] = AFTCOracleParams
    params: AFTCOracleParams

    def _control(self, meas: Any) -> np.ndarray:
        return AFTCVector._control(self, meas)

    def _compensated_rows(self, tau_law: np.ndarray, blank: np.ndarray,
                          m: np.ndarray) -> np.ndarray:
        self._cancelled = self._fault.copy()
        return self._oracle_command(tau_law)

    _model_input = AFTCOracle._model_input
    diagnostics_none_as_nan = AFTCVector.diagnostics_none_as_nan


ORACLE_VECTORS: dict[str, type[VectorController]] = {
    "smc_oracle": SMCOracleVector, "pftc_oracle": PFTCOracleVector,
    "aftc_oracle": AFTCOracleVector}
"""Oracles with a form over copies, by name."""

__all__ = ["ORACLE_VECTORS", "AFTCOracleVector", "PFTCOracleVector", "SMCOracleVector",
           "TrueFaultCancellationRows"]
