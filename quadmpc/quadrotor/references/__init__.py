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

The public names are importable from ``quadmpc.quadrotor.references``.

Units: t in s, positions in m, velocities in m/s, accelerations in m/s², yaw
in rad, forces in N. World frame z-up.
"""

from quadmpc.quadrotor.references.analytic import Circle, Figure8, Helix, Hover, Lissajous, Step
from quadmpc.quadrotor.references.base import Reference, ReferenceSample
from quadmpc.quadrotor.references.factory import make_reference
from quadmpc.quadrotor.references.waypoints import SPLINE_BOUNDARIES, CsvReference

__all__ = [
    "SPLINE_BOUNDARIES",
    "ReferenceSample",
    "Reference",
    "Lissajous",
    "Hover",
    "Step",
    "Circle",
    "Figure8",
    "Helix",
    "CsvReference",
    "make_reference",
]
