"""Validation of reference parameters: finite, bounded numbers and vectors."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MAX_MAGNITUDE", "MIN_KNOT_SPACING"]

# Every scalar parameter of a reference (m, s, rad/s, m/s) is bounded in
# magnitude so that p, v and a = ω²A stay finite in double precision.
MAX_MAGNITUDE = 1e6
MIN_KNOT_SPACING = 1e-3


def _finite(name: str, value: object, valid: str = "a finite number in [-1e6, 1e6]") -> float:
    """Return ``value`` as a float, raising ValueError unless finite and |value| ≤ 1e6."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {valid}, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(number) or abs(number) > MAX_MAGNITUDE:
        raise ValueError(f"{name} must be {valid}, got {value!r}")
    return number


def _positive(name: str, value: object) -> float:
    number = _finite(name, value, "a finite number in (0, 1e6]")
    if number <= 0.0:
        raise ValueError(f"{name} must be a finite number in (0, 1e6], got {value!r}")
    return number


def _nonnegative(name: str, value: object) -> float:
    number = _finite(name, value, "a finite number in [0, 1e6]")
    if number < 0.0:
        raise ValueError(f"{name} must be a finite number in [0, 1e6], got {value!r}")
    return number


def _vector(name: str, value: object, n: int, check=_finite) -> tuple[float, ...]:
    """Return ``value`` as a tuple of ``n`` floats, each validated by ``check``."""
    try:
        items = tuple(np.asarray(value, dtype=object).reshape(-1))
    except (TypeError, ValueError):
        items = ()
    if np.ndim(value) != 1 or len(items) != n:
        raise ValueError(
            f"{name} must be a sequence of {n} finite numbers, got {value!r}"
        )
    return tuple(check(f"{name}[{i}]", item) for i, item in enumerate(items))
