"""What every example's settings share: the horizon, the sampling, the run length and the initial state.

Each example's frozen ``*Settings`` dataclass derives from :class:`ExampleSettings`
and validates its own physical fields together with these
(:meth:`ExampleSettings.check`), so the ranges of the common fields and the
rule ``dt <= step`` are stated once.
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType
from typing import Any

from quadmpc.engine.validation import Int, OneOf, Real, Spec, Vector, check_fields

__all__ = ["POSITIVE", "ExampleSettings", "timing_specs"]

#: Keyword arguments of :class:`~quadmpc.engine.validation.Real` for a strictly positive number.
POSITIVE = MappingProxyType({"lo": 0.0, "lo_open": True})


def timing_specs(nx: int) -> dict[str, Spec]:
    """Specs of the common fields for a state of ``nx`` entries.

    horizon N in [1, 500]; step δ (s) and dt Δt (s) in (0, 1]; duration (s) in
    (0, 1e4]; discretization ``euler`` or ``rk4``; x0 (nx,) with every entry in
    [-1e3, 1e3].
    """
    return {
        "horizon": Int(lo=1, hi=500),
        "step": Real(hi=1.0, unit="s", **POSITIVE),
        "dt": Real(hi=1.0, unit="s", **POSITIVE),
        "duration": Real(hi=1e4, unit="s", **POSITIVE),
        "discretization": OneOf(("euler", "rk4")),
        "x0": Vector(Real(lo=-1e3, hi=1e3), nx),
    }


class ExampleSettings:
    """Mixin of the examples' frozen settings dataclasses (no fields of its own)."""

    def check(self, nx: int, **specs: Any) -> None:
        """Validate the example's own ``specs`` and the common fields (state of ``nx`` entries); ``dt <= step``."""
        check_fields(self, **specs, **timing_specs(nx))
        if self.dt > self.step * (1 + 1e-9):
            raise ValueError(f"{type(self).__name__}.dt must be in (0, step] = (0, {self.step:g}] s, got {self.dt!r}")

    def replace(self, **changes: Any):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
