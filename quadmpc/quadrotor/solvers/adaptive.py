"""The adaptive-horizon rule of the C/GMRES controller (Algorithm 2's N_min, N_max, ΔN).

The rule and its thresholds: docs/interpretations.md, "Adaptive horizon".

N grows by ΔN when the position error exceeds ``grow_error`` or ‖F‖ exceeds
``grow_residual``, and shrinks by ΔN after ``calm_updates`` consecutive
updates with the error below ``shrink_error``. :meth:`AdaptiveHorizon.next_horizon`
is that decision alone; the controller
(:class:`quadmpc.quadrotor.solvers.cgmres.CgmresController`) resamples its
iterate onto the new horizon and refines it.
"""

from __future__ import annotations

import dataclasses
import math
from types import MappingProxyType
from typing import ClassVar, Mapping

from quadmpc.engine.validation import FieldError, Int, Real, Spec, check_fields

__all__ = ["ADAPTIVE_HORIZON", "AdaptiveHorizon"]

#: The horizons the rule may move between: 1 ≤ n_min ≤ n_max ≤ 100. The cap is
#: the rule's own (the engine takes N up to 500): one engine library is built
#: for n_max, and every change of N refines the iterate by dense Newton on the
#: 3N × 3N Jacobian inside an update.
ADAPTIVE_HORIZON = Int(lo=1, hi=100)


@dataclasses.dataclass(frozen=True)
class AdaptiveHorizon:
    """Rule moving N within [n_min, n_max] by ``delta`` (paper Algorithm 2).

    Parameters
    ----------
    n_min, n_max : int
        Horizon range, default 5 and 15; each in :data:`ADAPTIVE_HORIZON`
        ([1, 100]) and n_min ≤ n_max.
    delta : int
        Step ΔN, default 5, ≥ 1; (n_max − n_min) must be a multiple of it.
    grow_error : float
        Position error ‖p − p_r‖ (m) above which N grows, default 0.05, > 0.
    grow_residual : float
        ‖F‖ above which N grows, default 1.0, > 0.
    shrink_error : float
        Error (m) below which an update counts as calm, default 0.005, in (0, grow_error].
    calm_updates : int
        Consecutive calm updates before N shrinks, default 20, ≥ 1.
    newton_iterations : int
        Dense Newton refinements after a change of N, default 3, in [0, 50].
    """

    n_min: int = 5
    n_max: int = 15
    delta: int = 5
    grow_error: float = 0.05
    grow_residual: float = 1.0
    shrink_error: float = 0.005
    calm_updates: int = 20
    newton_iterations: int = 3

    #: Valid values of each field on its own (see :mod:`quadmpc.engine.validation`); the rules between
    #: fields (n_min ≤ n_max, ΔN divides n_max − n_min, shrink_error ≤ grow_error) follow in __post_init__.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "n_min": ADAPTIVE_HORIZON,
        "n_max": ADAPTIVE_HORIZON,
        "delta": Int(lo=1),
        "grow_error": Real(lo=0.0, lo_open=True, unit="m"),
        "grow_residual": Real(lo=0.0, lo_open=True),
        "shrink_error": Real(lo=0.0, lo_open=True, unit="m"),
        "calm_updates": Int(lo=1),
        "newton_iterations": Int(lo=0, hi=50),
    })

    def __post_init__(self):
        check_fields(self, **self.FIELD_SPECS)
        check_fields(self, n_max=Int(lo=self.n_min, hi=ADAPTIVE_HORIZON.hi),
                     shrink_error=Real(lo=0.0, hi=self.grow_error, lo_open=True, unit="m"))
        if (self.n_max - self.n_min) % self.delta:
            raise FieldError("AdaptiveHorizon.delta", f"AdaptiveHorizon.delta must divide n_max - n_min = "
                             f"{self.n_max - self.n_min}, got {self.delta}")

    def horizons(self) -> tuple:
        """Every N of the rule, n_min to n_max in steps of delta."""
        return tuple(range(self.n_min, self.n_max + 1, self.delta))

    def next_horizon(self, N: int, error: float, residual: float, calm: int) -> tuple:
        """The horizon after an update with position error ``error`` (m) and ‖F‖ ``residual`` at horizon N.

        Non-finite values count as neither large nor calm.

        Parameters
        ----------
        N : int
            The current horizon.
        error, residual : float
            The last update's position error (m) and residual norm.
        calm : int
            Consecutive calm updates before this one.

        Returns
        -------
        (int, int)
            The new horizon (N when unchanged) and the new count of calm updates.
        """
        if (math.isfinite(error) and error > self.grow_error) or (math.isfinite(residual)
                                                                  and residual > self.grow_residual):
            return min(N + self.delta, self.n_max), 0
        if math.isfinite(error) and error < self.shrink_error:
            calm += 1
            if calm >= self.calm_updates:
                return max(N - self.delta, self.n_min), 0
            return N, calm
        return N, 0
