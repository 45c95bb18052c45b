"""The control loop's record buffer: cheap per-update appends, frozen into :class:`UpdateRecords`."""

from __future__ import annotations

import numpy as np

from quadmpc.engine.records import RECORD_FIELDS, UpdateRecords

__all__ = ["RecordBuffer"]

# Structured dtype of the RecordBuffer: one row assignment per update is the
# cheapest way found to write seven scalars into preallocated numpy storage.
_RECORD_DTYPE = np.dtype(
    [
        ("t", np.float64),
        ("residual_norm", np.float64),
        ("iterations", np.int64),
        ("fallback", np.int64),
        ("horizon", np.int64),
        ("update_ns", np.int64),
        ("solver_ns", np.int64),
    ]
)


class RecordBuffer:
    """Growable, preallocated builder of :class:`UpdateRecords`.

    ``append`` writes one row into a preallocated structured array (no numpy
    allocation per call, about 0.4 µs); the storage doubles when full, so the
    amortised cost stays constant. ``freeze`` copies the filled part out.

    Parameters
    ----------
    capacity : int, default 1024
        Initial number of rows, ``>= 1``.
    """

    __slots__ = ("_data", "_n")

    def __init__(self, capacity: int = 1024) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise ValueError(f"RecordBuffer capacity must be an integer >= 1, got {capacity!r}")
        self._data = np.zeros(int(capacity), dtype=_RECORD_DTYPE)
        self._n = 0

    def __len__(self) -> int:
        return self._n

    @property
    def capacity(self) -> int:
        """Rows currently allocated."""
        return int(self._data.shape[0])

    def append(
        self,
        t: float,
        residual_norm: float,
        iterations: int,
        fallback: int,
        horizon: int,
        update_ns: int,
        solver_ns: int,
    ) -> None:
        """Record one update (see :class:`UpdateRecords` for units and codes)."""
        n = self._n
        if n == self._data.shape[0]:
            self._grow()
        self._data[n] = (t, residual_norm, iterations, fallback, horizon, update_ns, solver_ns)
        self._n = n + 1

    def _grow(self) -> None:
        # Doubling keeps append amortised O(1); allocation happens only here.
        bigger = np.zeros(2 * self._data.shape[0], dtype=_RECORD_DTYPE)
        bigger[: self._n] = self._data[: self._n]
        self._data = bigger

    def clear(self) -> None:
        """Forget all rows (keeps the allocated storage)."""
        self._n = 0

    def freeze(self) -> UpdateRecords:
        """Copy the recorded rows into an immutable :class:`UpdateRecords`."""
        rows = self._data[: self._n]
        return UpdateRecords(**{name: rows[name] for name in RECORD_FIELDS})
