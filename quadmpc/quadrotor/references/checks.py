"""The valid ranges of reference parameters (specs of :mod:`quadmpc.engine.validation`).

Every scalar parameter of a reference (m, s, rad/s, m/s) is bounded in
magnitude so that p, v and a = ω²A stay finite in double precision.
"""

from __future__ import annotations

from quadmpc.engine.validation import Real, Vector

__all__ = ["FINITE", "MAX_MAGNITUDE", "MIN_KNOT_SPACING", "NONNEGATIVE", "POINT", "POSITIVE"]

#: Largest magnitude of any reference parameter.
MAX_MAGNITUDE = 1e6
#: Smallest spacing of CSV waypoint times, s.
MIN_KNOT_SPACING = 1e-3

#: A finite number in [-1e6, 1e6].
FINITE = Real(lo=-MAX_MAGNITUDE, hi=MAX_MAGNITUDE)
#: A finite number in (0, 1e6].
POSITIVE = Real(lo=0.0, hi=MAX_MAGNITUDE, lo_open=True)
#: A finite number in [0, 1e6].
NONNEGATIVE = Real(lo=0.0, hi=MAX_MAGNITUDE)
#: A point (x, y, z), m, each coordinate in [-1e6, 1e6].
POINT = Vector(FINITE, 3)
