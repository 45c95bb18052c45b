"""Analytic reference curves: Lissajous, hover, step, circle, figure-eight, helix."""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import ClassVar, Mapping

import casadi as ca

from quadmpc.quadrotor.references.base import Reference, Symbolic
from quadmpc.quadrotor.references.checks import FINITE, NONNEGATIVE, POINT, POSITIVE
from quadmpc.engine.validation import Spec, Vector

__all__ = ["Circle", "Figure8", "Helix", "Hover", "Lissajous", "Step"]


def _smoothstep5(s: Symbolic) -> Symbolic:
    """Quintic smoothstep ``10 s³ − 15 s⁴ + 6 s⁵``: 0→1 on [0, 1] with zero 1st and 2nd derivatives at both ends (C²)."""
    return s**3 * (10 + s * (-15 + 6 * s))


def _around(center: tuple, radius: float, omega: float, climb: float, t: Symbolic) -> Symbolic:
    """``c + [r cos ωt, r sin ωt, w t]``: the circle of :class:`Circle` (``w = 0``) and the helix of :class:`Helix`.

    ``w = 0`` (an int) keeps ``c_z + 0 t`` in the expression, so that its type (SX/MX) and its dependence
    on t are those of the other components.
    """
    cx, cy, cz = center
    wt = omega * t
    return ca.vertcat(cx + radius * ca.cos(wt), cy + radius * ca.sin(wt), cz + climb * t)


# --------------------------------------------------------------------------
# analytic references


@dataclass(frozen=True)
class Lissajous(Reference):
    """The paper's reference, ``p(t) = [A1 sin ω1 t, A2 sin ω2 t, h]``, yaw 0.

    Defaults give ``[0.5 sin 0.3t, 0.3 sin 0.6t, 0.4]`` (paper §4.1).

    Parameters
    ----------
    amplitude : tuple of 2 float
        ``(A1, A2)`` in m. Default (0.5, 0.3). Valid range: finite, >= 0.
    frequency : tuple of 2 float
        Angular frequencies ``(ω1, ω2)`` in rad/s. Default (0.3, 0.6).
        Valid range: finite, >= 0.
    altitude : float
        Constant height ``h`` in m. Default 0.4. Valid range: finite.
    """

    amplitude: tuple[float, float] = (0.5, 0.3)
    frequency: tuple[float, float] = (0.3, 0.6)
    altitude: float = 0.4

    #: Valid values of each field (see :mod:`quadmpc.quadrotor.references.checks`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "amplitude": Vector(NONNEGATIVE, 2),
        "frequency": Vector(NONNEGATIVE, 2),
        "altitude": FINITE,
    })

    def position_casadi(self, t: Symbolic) -> Symbolic:
        (a1, a2), (w1, w2) = self.amplitude, self.frequency
        return ca.vertcat(a1 * ca.sin(w1 * t), a2 * ca.sin(w2 * t), self.altitude + 0 * t)


@dataclass(frozen=True)
class Hover(Reference):
    """Constant position, yaw 0.

    Parameters
    ----------
    position : tuple of 3 float
        Hover point in m. Default (0, 0, 1). Valid range: finite.
    """

    position: tuple[float, float, float] = (0.0, 0.0, 1.0)

    #: Valid values of each field (see :mod:`quadmpc.quadrotor.references.checks`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({"position": POINT})

    def position_casadi(self, t: Symbolic) -> Symbolic:
        # 0*t keeps the expression's type (SX/MX) and its dependence on t.
        return ca.vertcat(*(c + 0 * t for c in self.position))


@dataclass(frozen=True)
class Step(Reference):
    """Smooth step from ``start`` to ``end``, yaw 0.

    Holds ``start`` until ``t_step``, moves along a quintic (C²) smoothstep
    during ``[t_step, t_step + rise_time]``, then holds ``end``. Peak speed
    is ``1.875 ‖end − start‖ / rise_time``.

    Parameters
    ----------
    start : tuple of 3 float
        Initial position, m. Default (0, 0, 0.4). Valid range: finite.
    end : tuple of 3 float
        Final position, m. Default (1, 0, 0.4). Valid range: finite.
    t_step : float
        Start of the transition, s. Default 1.0. Valid range: finite.
    rise_time : float
        Duration of the transition, s. Default 1.0. Valid range: finite, > 0.
    """

    start: tuple[float, float, float] = (0.0, 0.0, 0.4)
    end: tuple[float, float, float] = (1.0, 0.0, 0.4)
    t_step: float = 1.0
    rise_time: float = 1.0

    #: Valid values of each field (see :mod:`quadmpc.quadrotor.references.checks`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "start": POINT,
        "end": POINT,
        "t_step": FINITE,
        "rise_time": POSITIVE,
    })

    def position_casadi(self, t: Symbolic) -> Symbolic:
        s = (t - self.t_step) / self.rise_time
        blend = ca.if_else(s <= 0, 0 * s, ca.if_else(s >= 1, 1 + 0 * s, _smoothstep5(s)))
        start = ca.DM(self.start)
        return start + (ca.DM(self.end) - start) * blend


@dataclass(frozen=True)
class Circle(Reference):
    """Horizontal circle ``c + r [cos ωt, sin ωt, 0]``, yaw 0.

    Parameters
    ----------
    radius : float
        Radius ``r``, m. Default 0.5. Valid range: finite, > 0.
    omega : float
        Angular rate ``ω``, rad/s (sign sets the direction). Default 0.5.
        Valid range: finite.
    center : tuple of 3 float
        Centre ``c``, m. Default (0, 0, 0.4). Valid range: finite.
    """

    radius: float = 0.5
    omega: float = 0.5
    center: tuple[float, float, float] = (0.0, 0.0, 0.4)

    #: Valid values of each field (see :mod:`quadmpc.quadrotor.references.checks`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "radius": POSITIVE,
        "omega": FINITE,
        "center": POINT,
    })

    def position_casadi(self, t: Symbolic) -> Symbolic:
        return _around(self.center, self.radius, self.omega, 0, t)


@dataclass(frozen=True)
class Figure8(Reference):
    """Horizontal figure eight ``[A sin ωt, B sin 2ωt, h]``, yaw 0.

    A Lissajous 1:2 curve (Gerono-lemniscate-like); crosses the origin at
    ``t = kπ/ω``.

    Parameters
    ----------
    amplitude : tuple of 2 float
        ``(A, B)`` in m. Default (0.5, 0.25). Valid range: finite, >= 0.
    omega : float
        Angular rate ``ω``, rad/s. Default 0.4. Valid range: finite.
    altitude : float
        Height ``h``, m. Default 0.4. Valid range: finite.
    """

    amplitude: tuple[float, float] = (0.5, 0.25)
    omega: float = 0.4
    altitude: float = 0.4

    #: Valid values of each field (see :mod:`quadmpc.quadrotor.references.checks`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "amplitude": Vector(NONNEGATIVE, 2),
        "omega": FINITE,
        "altitude": FINITE,
    })

    def position_casadi(self, t: Symbolic) -> Symbolic:
        a, b = self.amplitude
        wt = self.omega * t
        return ca.vertcat(a * ca.sin(wt), b * ca.sin(2 * wt), self.altitude + 0 * t)


@dataclass(frozen=True)
class Helix(Reference):
    """Climbing helix ``c + [r cos ωt, r sin ωt, w t]``, yaw 0.

    Parameters
    ----------
    radius : float
        Radius ``r``, m. Default 0.5. Valid range: finite, > 0.
    omega : float
        Angular rate ``ω``, rad/s. Default 0.5. Valid range: finite.
    climb_rate : float
        Vertical speed ``w``, m/s (negative descends). Default 0.05. Valid
        range: finite.
    center : tuple of 3 float
        Centre at ``t = 0``, m. Default (0, 0, 0.2). Valid range: finite.
    """

    radius: float = 0.5
    omega: float = 0.5
    climb_rate: float = 0.05
    center: tuple[float, float, float] = (0.0, 0.0, 0.2)

    #: Valid values of each field (see :mod:`quadmpc.quadrotor.references.checks`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "radius": POSITIVE,
        "omega": FINITE,
        "climb_rate": FINITE,
        "center": POINT,
    })

    def position_casadi(self, t: Symbolic) -> Symbolic:
        return _around(self.center, self.radius, self.omega, self.climb_rate, t)
