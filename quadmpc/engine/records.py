"""Per-controller-update diagnostics: :class:`UpdateRecords` and the fallback codes.

Data only (numpy); the control loop fills them through
:class:`quadmpc.engine.recording.RecordBuffer`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from quadmpc.engine._arrays import _float_array, _int_array

__all__ = [
    "FALLBACK_CODES", "FALLBACK_DIVERGED", "FALLBACK_LYAPUNOV", "FALLBACK_NONE", "FALLBACK_NONFINITE",
    "RECORD_FIELDS", "ExitStatus", "UpdateRecords",
]

# The fallback codes of :attr:`UpdateRecords.fallback`, stated once: the engine's C
# (``QE_O_FALLBACK`` in codegen/templates/engine.c) writes the same numbers.
FALLBACK_NONE = 0
FALLBACK_LYAPUNOV = 1
FALLBACK_NONFINITE = 2
FALLBACK_DIVERGED = 3

#: Meaning of the :attr:`UpdateRecords.fallback` codes.
FALLBACK_CODES: tuple[tuple[int, str], ...] = (
    (FALLBACK_NONE, "none"),
    (FALLBACK_LYAPUNOV, "Lyapunov check failed: auxiliary law zeta_aux applied"),
    (FALLBACK_NONFINITE, "non-finite state or input: safe law applied"),
    (FALLBACK_DIVERGED, "diverged residual: safe law applied"),
)

#: Names of the :class:`UpdateRecords` arrays, in file and CSV order.
RECORD_FIELDS: tuple[str, ...] = (
    "t",
    "residual_norm",
    "iterations",
    "fallback",
    "horizon",
    "update_ns",
    "solver_ns",
)
_RECORD_FLOAT_FIELDS = frozenset({"t", "residual_norm"})


class ExitStatus(str, enum.Enum):
    """Why a simulation stopped. The values are stable strings (used in files)."""

    #: The run reached its planned duration.
    OK = "ok"
    #: The position error exceeded the divergence limit.
    DIVERGED = "diverged"
    #: ``|θ|`` came close to π/2, where the ZYX Euler model is singular.
    ATTITUDE_SINGULAR = "attitude_singular"
    #: The plant state became NaN or infinite.
    NON_FINITE_STATE = "non_finite_state"
    #: The controller raised an exception.
    CONTROLLER_ERROR = "controller_error"
    #: The run was interrupted (e.g. KeyboardInterrupt) before its end.
    INTERRUPTED = "interrupted"
    #: The run reached its end, but a constraint (an input bound, an inequality h_k of the OCP, the
    #: quadrotor's force box) was exceeded by more than the run's stated tolerance; the message names it.
    CONSTRAINT_VIOLATED = "constraint_violated"

    def __str__(self) -> str:  # "ok" rather than "ExitStatus.OK" in messages
        return self.value

    @property
    def reached_end(self) -> bool:
        """The run flew its planned duration (``ok``, or ``constraint_violated``: to the end, but past a bound)."""
        return self in (ExitStatus.OK, ExitStatus.CONSTRAINT_VIOLATED)



@dataclass(frozen=True, eq=False)
class UpdateRecords:
    """Diagnostics of every controller update, one entry per ``step`` call.

    All arrays have shape (n,), are read-only copies, and share the same n.

    Parameters
    ----------
    t : array_like of float
        Time of the update, s.
    residual_norm : array_like of float
        Optimality residual norm ‖F‖ after the update (mixed units of the
        cost gradient); NaN when the controller has no residual.
    iterations : array_like of int
        Inner iterations used (GMRES, Newton or IPOPT), ``>= 0``.
    fallback : array_like of int
        Fallback code: 0 none, 1 Lyapunov check → auxiliary law ζ_aux,
        2 non-finite state/input → safe law, 3 diverged residual → safe law
        (see :data:`FALLBACK_CODES`).
    horizon : array_like of int
        Prediction horizon N in use, 0 when not applicable.
    update_ns : array_like of int
        Wall time of the whole update (``perf_counter_ns``), ns.
    solver_ns : array_like of int
        Wall time inside the native kernel / solver, ns; equal to
        ``update_ns`` where the two are not separate.
    """

    t: np.ndarray
    residual_norm: np.ndarray
    iterations: np.ndarray
    fallback: np.ndarray
    horizon: np.ndarray
    update_ns: np.ndarray
    solver_ns: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for name in RECORD_FIELDS:
            value = getattr(self, name)
            if name in _RECORD_FLOAT_FIELDS:
                arr = _float_array(value, f"UpdateRecords.{name}", (-1,))
            else:
                arr = _int_array(value, f"UpdateRecords.{name}")
            if n is None:
                n = arr.shape[0]
            elif arr.shape[0] != n:
                raise ValueError(
                    f"UpdateRecords.{name} has {arr.shape[0]} entries, expected {n} "
                    "(all record arrays must have the same length)"
                )
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @classmethod
    def empty(cls) -> "UpdateRecords":
        """Records of zero updates (for controllers or runs without any)."""
        return cls(**{name: np.zeros(0) for name in RECORD_FIELDS})

    @classmethod
    def concatenate(cls, parts: Iterable["UpdateRecords"]) -> "UpdateRecords":
        """Join several record sets end to end (e.g. a run resumed in pieces)."""
        parts = list(parts)
        if not parts:
            return cls.empty()
        return cls(**{name: np.concatenate([getattr(p, name) for p in parts]) for name in RECORD_FIELDS})

    @property
    def update_us(self) -> np.ndarray:
        """Wall time of each update, µs (float), shape (n,)."""
        return self.update_ns / 1e3

    @property
    def solver_us(self) -> np.ndarray:
        """Solver / kernel time of each update, µs (float), shape (n,)."""
        return self.solver_ns / 1e3

    def as_dict(self) -> dict[str, np.ndarray]:
        """The arrays by field name (views of the read-only storage)."""
        return {name: getattr(self, name) for name in RECORD_FIELDS}

    def equals(self, other: "UpdateRecords") -> bool:
        """Exact equality of every array (NaN equal to NaN)."""
        if not isinstance(other, UpdateRecords):
            return False
        return all(
            np.array_equal(getattr(self, n), getattr(other, n), equal_nan=n in _RECORD_FLOAT_FIELDS)
            for n in RECORD_FIELDS
        )
