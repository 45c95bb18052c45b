"""The largest violation of every constraint over a closed-loop run, and the verdict past a tolerance.

A constraint is named once, here, for every result that reports it: an input
bound ``u_min[j]`` (``u_j ≥ u_min,j``) or ``u_max[j]`` (``u_j ≤ u_max,j``), an
inequality ``h[k]`` of the description (``h_k ≤ 0``), or an application's own
(the quadrotor's force box uses the input-bound names). A violation is the
amount by which the constraint is exceeded, in the constraint's own unit
(the input's for a bound, ``h_k``'s for an inequality), 0 when it holds.

A formulation that is soft by design (the engine's relaxed-log barrier on
``h``) can exceed its constraints; a result that does so by more than its
tolerance says so in its status (``constraint_violated``), never ``ok``.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Mapping

import numpy as np

__all__ = ["ViolationTracker", "bound_names", "input_bound_violations", "verdict"]


def bound_names(u_min, u_max) -> tuple:
    """Names of the finite input bounds, ``("u_min[0]", "u_max[0]", …)``, lower then upper per entry."""
    out = []
    for j, (lo, hi) in enumerate(zip(u_min, u_max)):
        if math.isfinite(lo):
            out.append(f"u_min[{j}]")
        if math.isfinite(hi):
            out.append(f"u_max[{j}]")
    return tuple(out)


def input_bound_violations(u, u_min, u_max) -> dict:
    """Largest violation of each finite input bound over the inputs ``u`` (K, nu), in the input's unit.

    Parameters
    ----------
    u : (K, nu) array
        Applied inputs.
    u_min, u_max : sequences of nu float
        The box (±inf or None entries: no bound).

    Returns
    -------
    dict of str -> float
        By :func:`bound_names` name, ≥ 0 (0 for K = 0).
    """
    u = np.asarray(u, dtype=float).reshape(len(u), -1) if len(u) else np.zeros((0, len(tuple(u_min))))
    out = {}
    for j, (lo, hi) in enumerate(zip(u_min, u_max)):
        col = u[:, j]
        if lo is not None and math.isfinite(lo):
            out[f"u_min[{j}]"] = float(max(0.0, np.max(lo - col))) if col.size else 0.0
        if hi is not None and math.isfinite(hi):
            out[f"u_max[{j}]"] = float(max(0.0, np.max(col - hi))) if col.size else 0.0
    return out


def verdict(violations: Mapping[str, float], tolerance: float) -> tuple:
    """The worst constraint and whether it is past ``tolerance``: ``(name, value, violated)``; the name is None
    when every constraint held (value 0)."""
    if not violations:
        return None, 0.0, False
    name = max(violations, key=lambda k: violations[k])
    value = float(violations[name])
    if not value > 0.0:
        return None, 0.0, False
    return name, value, bool(value > tolerance or not math.isfinite(value))


class ViolationTracker:
    """Accumulates the largest violation of each named constraint and the time it happened.

    Parameters
    ----------
    names : sequence of str
        Every constraint tracked (each starts at 0).
    """

    def __init__(self, names):
        self._worst = {n: 0.0 for n in names}
        self._when = {n: math.nan for n in names}

    def add(self, name: str, value: float, t: float) -> None:
        """Note a violation ``value`` (unit of the constraint; ≤ 0 is none) of ``name`` at time ``t`` (s)."""
        v = float(value)
        if math.isnan(v):
            v = math.inf  # a constraint that cannot be evaluated is not held
        if v > self._worst[name]:
            self._worst[name] = v
            self._when[name] = float(t)

    def add_many(self, names, values, t: float) -> None:
        """:meth:`add` for several constraints at once."""
        for n, v in zip(names, values):
            self.add(n, v, t)

    @property
    def worst(self) -> Mapping[str, float]:
        """Largest violation by name (read-only view)."""
        return MappingProxyType(self._worst)

    def when(self, name: str) -> float:
        """Time of ``name``'s largest violation, s (NaN: never violated)."""
        return self._when[name]

    def message(self, tolerance: float) -> str:
        """The status message of a run past ``tolerance``, naming the worst constraint; "" when none is."""
        name, value, bad = verdict(self._worst, tolerance)
        if not bad:
            return ""
        return (f"constraint {name} exceeded by {value:.4g} (tolerance {tolerance:g}) at t = "
                f"{self._when[name]:.3f} s")
