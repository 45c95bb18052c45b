"""User waypoints: :class:`CsvReference`, timed waypoints (from a CSV file) through a C² cubic spline."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from typing import Any, Union

import casadi as ca
import numpy as np

from quadmpc.quadrotor.references.base import Reference, Symbolic
from quadmpc.quadrotor.references.checks import MAX_MAGNITUDE, MIN_KNOT_SPACING
from quadmpc.quadrotor.references.csv_file import read_waypoints
from quadmpc.engine.validation import OneOf, real_array

__all__ = ["SPLINE_BOUNDARIES", "CsvReference"]

SPLINE_BOUNDARIES = ("clamped", "natural")


@dataclass(frozen=True)
class CsvReference(Reference):
    """Timed waypoints interpolated by a C² cubic spline.

    Position (and yaw, if given) follow a cubic spline through the waypoints
    (coefficients from :class:`scipy.interpolate.CubicSpline`), expressed in
    CasADi as a piecewise polynomial. Before the first and after the last
    waypoint the end position is held. With the default ``"clamped"``
    boundary (zero velocity at both ends) the held pieces join the spline
    with continuous velocity; ``"natural"`` (zero acceleration at the ends)
    leaves a velocity jump there.

    Parameters
    ----------
    times : sequence of float, shape (n,)
        Waypoint times, s. Valid range: n >= 2, in [-1e6, 1e6], increasing by at least 1 ms.
    positions : sequence of (x, y, z), shape (n, 3)
        Waypoint positions, m. Valid range: finite.
    yaws : sequence of float, shape (n,), or None
        Waypoint yaw, rad (None: yaw 0). Interpolated as given (not
        unwrapped). Valid range: finite.
    boundary : {"clamped", "natural"}
        Spline end condition. Default "clamped".

    Notes
    -----
    Fields are stored as (nested) tuples of floats so the instance is
    hashable and :meth:`key` is stable.
    """

    times: tuple[float, ...]
    positions: tuple[tuple[float, float, float], ...]
    yaws: tuple[float, ...] | None = None
    boundary: str = "clamped"

    def __post_init__(self) -> None:
        times = real_array("times", self.times, "a 1-D sequence of finite numbers (s)")
        if times.ndim != 1 or times.shape[0] < 2:
            raise ValueError(f"times must be a 1-D sequence of at least 2 times (s), got shape {times.shape}")
        if not np.all(np.isfinite(times)):
            raise ValueError("times must be finite (s); found NaN or infinite values")
        # A spline through knots closer than 1 ms has unbounded derivatives.
        if not np.all(np.diff(times) >= MIN_KNOT_SPACING):
            bad = int(np.argmax(~(np.diff(times) >= MIN_KNOT_SPACING)))
            raise ValueError(
                f"times must be strictly increasing by at least {MIN_KNOT_SPACING} s; times[{bad + 1}] = "
                f"{float(times[bad + 1]):g} follows times[{bad}] = {float(times[bad]):g}"
            )
        if np.max(np.abs(times)) > MAX_MAGNITUDE:
            raise ValueError(f"times must lie in [-1e6, 1e6] s, got up to {float(np.max(np.abs(times))):g}")
        positions = real_array("positions", self.positions, "an (n, 3) array of finite numbers (m)")
        if positions.shape != (times.shape[0], 3):
            raise ValueError(
                f"positions must have shape (n, 3) = ({times.shape[0]}, 3) to match times (m), "
                f"got {positions.shape}"
            )
        if not np.all(np.isfinite(positions)):
            raise ValueError("positions must be finite (m); found NaN or infinite values")
        yaws = None
        if self.yaws is not None:
            yaws_arr = real_array("yaws", self.yaws, "a 1-D sequence of finite numbers (rad) or None")
            if yaws_arr.shape != times.shape:
                raise ValueError(
                    f"yaws must have shape ({times.shape[0]},) to match times (rad), got {yaws_arr.shape}"
                )
            if not np.all(np.isfinite(yaws_arr)):
                raise ValueError("yaws must be finite (rad); found NaN or infinite values")
            yaws = tuple(float(y) for y in yaws_arr)
        OneOf(SPLINE_BOUNDARIES).check("boundary", self.boundary)
        object.__setattr__(self, "times", tuple(float(x) for x in times))
        object.__setattr__(self, "positions", tuple(tuple(float(c) for c in row) for row in positions))
        object.__setattr__(self, "yaws", yaws)

    @classmethod
    def from_file(cls, path: Union[str, os.PathLike], boundary: str = "clamped") -> "CsvReference":
        """Read timed waypoints from a CSV file.

        The header must contain the columns ``t, x, y, z`` (s, m) and may
        contain ``yaw`` (rad); other columns are ignored, column order is
        free, names are case-insensitive. Blank lines and lines starting with
        ``#`` are skipped.

        Parameters
        ----------
        path : str or os.PathLike
            CSV file.
        boundary : {"clamped", "natural"}
            Spline end condition.

        Returns
        -------
        CsvReference

        Raises
        ------
        ValueError
            Naming the file and the problem: missing or unreadable file,
            missing column, unparsable or NaN value, fewer than 2 rows,
            non-increasing times.
        """
        name = os.fspath(path)
        data = read_waypoints(name)
        try:
            return cls(
                times=tuple(data.times.tolist()),
                positions=tuple(map(tuple, data.positions.tolist())),
                yaws=None if data.yaws is None else tuple(data.yaws.tolist()),
                boundary=boundary,
            )
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None

    @functools.cached_property
    def _segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-interval polynomial data.

        Returns ``(base, coefficients)``: ``base`` (n+1,) the time origin of
        each piece, ``coefficients`` (n+1, 4, d) with ``d`` = 3 or 4 (yaw).
        Piece 0 holds the first waypoint, pieces 1..n−1 are the spline
        intervals, piece n holds the last waypoint.
        """
        times = np.asarray(self.times)
        values = np.asarray(self.positions)
        if self.yaws is not None:
            values = np.column_stack([values, np.asarray(self.yaws)])
        # Imported here: scipy.interpolate costs ~0.4 s to import, needed only for CSV references.
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(times, values, axis=0, bc_type=self.boundary)
        d = values.shape[1]
        n = times.shape[0]
        coefficients = np.zeros((n + 1, 4, d))
        coefficients[0, 3] = values[0]
        coefficients[1:n] = np.transpose(spline.c, (1, 0, 2))
        coefficients[n, 3] = values[-1]
        base = np.concatenate([[times[0]], times[:-1], [times[-1]]])
        return base, coefficients

    def _piecewise(self, t: Symbolic) -> Symbolic:
        base, coefficients = self._segments
        n = len(self.times)
        # Number of knots at or before t selects the piece; comparisons have
        # zero derivative, so AD differentiates only the selected polynomial.
        index = 0
        for knot in self.times:
            index = index + (t >= knot)
        cases = [
            ca.DM(np.concatenate([[base[k]], coefficients[k].reshape(-1)])) for k in range(n)
        ]
        default = ca.DM(np.concatenate([[base[n]], coefficients[n].reshape(-1)]))
        if isinstance(t, ca.MX):
            cases = [ca.MX(c) for c in cases]
            default = ca.MX(default)
        else:
            cases = [ca.SX(c) for c in cases]
            default = ca.SX(default)
        selected = ca.conditional(index, cases, default)
        d = coefficients.shape[2]
        tau = t - selected[0]
        c = [selected[1 + k * d: 1 + (k + 1) * d] for k in range(4)]
        # Horner; scipy orders coefficients from the cubic term down.
        return ((c[0] * tau + c[1]) * tau + c[2]) * tau + c[3]

    def position_casadi(self, t: Symbolic) -> Symbolic:
        return self._piecewise(t)[0:3]

    def yaw_casadi(self, t: Symbolic) -> Symbolic:
        if self.yaws is None:
            return 0 * t
        return self._piecewise(t)[3]

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state.pop("_segments", None)
        return state
