"""Reference trajectories (the paper's lissajous of §4.1 and others).

Every reference is a frozen dataclass deriving from :class:`Reference`. A
subclass only writes its position ``p(t)`` (and optionally its yaw) as a
CasADi expression; velocity and acceleration come from automatic
differentiation of that expression, so they are analytic and consistent with
``p`` by construction.

Modules
-------
:mod:`quadmpc.quadrotor.references.base`
    :class:`Reference` (the base class) and :class:`ReferenceSample`.
:mod:`quadmpc.quadrotor.references.analytic`
    The analytic curves :class:`Lissajous`, :class:`Hover`, :class:`Step`,
    :class:`Circle`, :class:`Figure8`, :class:`Helix`.
:mod:`quadmpc.quadrotor.references.waypoints`
    :class:`CsvReference`: timed waypoints (CSV) through a cubic spline.
:mod:`quadmpc.quadrotor.references.factory`
    :data:`REFERENCE_NAMES` and :func:`make_reference`.
:mod:`quadmpc.quadrotor.references.checks`
    Validation of the parameters.
:mod:`quadmpc.quadrotor.references.csv_file`
    Reading and checking a waypoint CSV (numpy only, no CasADi).

The public names are importable from ``quadmpc.quadrotor.references``; each
loads on first use, so that the light modules (``checks``, ``csv_file``) can
be imported without CasADi.

Units: t in s, positions in m, velocities in m/s, accelerations in m/s², yaw
in rad, forces in N. World frame z-up.
"""

from __future__ import annotations

import importlib
from types import MappingProxyType
from typing import Any

#: Public name -> the module that defines it (imported on first access).
_LAZY = MappingProxyType({
    "SPLINE_BOUNDARIES": "quadmpc.quadrotor.references.waypoints",
    "ReferenceSample": "quadmpc.quadrotor.references.base",
    "Reference": "quadmpc.quadrotor.references.base",
    "Lissajous": "quadmpc.quadrotor.references.analytic",
    "Hover": "quadmpc.quadrotor.references.analytic",
    "Step": "quadmpc.quadrotor.references.analytic",
    "Circle": "quadmpc.quadrotor.references.analytic",
    "Figure8": "quadmpc.quadrotor.references.analytic",
    "Helix": "quadmpc.quadrotor.references.analytic",
    "CsvReference": "quadmpc.quadrotor.references.waypoints",
    "make_reference": "quadmpc.quadrotor.references.factory",
})

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'quadmpc.quadrotor.references' has no attribute {name!r}")


def __dir__() -> list:
    return sorted(__all__)
