"""The engine's names and ranges that a command line offers before any work: no CasADi, no numpy.

The modules that use these values import them from here, so each is stated
once and ``quadmpc <command> --help`` (which declares its options from them)
loads nothing numerical.
"""

from __future__ import annotations

__all__ = ["CONSTRAINT_FORMULATIONS", "DISCRETIZATIONS", "HORIZON_RANGE"]

#: Prediction models of :class:`~quadmpc.engine.description.OcpDescription` (``discretization``).
DISCRETIZATIONS: tuple[str, ...] = ("euler", "rk4")
#: Valid range of the horizon N and of its buffer size N_max (inclusive).
HORIZON_RANGE: tuple[int, int] = (1, 500)
#: How an :class:`~quadmpc.engine.description.OcpDescription` enforces its inequalities
#: (``constraint_formulation``): the ε log barrier, or multipliers with the Fischer–Burmeister condition.
CONSTRAINT_FORMULATIONS: tuple[str, ...] = ("barrier", "fb")
