"""Reference trajectories (SPEC §3).

Every reference is a frozen dataclass deriving from :class:`Reference`. A
subclass only writes its position ``p(t)`` (and optionally its yaw) as a
CasADi expression; velocity and acceleration come from automatic
differentiation of that expression, so they are analytic and consistent with
``p`` by construction.

Units: t in s, positions in m, velocities in m/s, accelerations in m/s², yaw
in rad, forces in N. World frame z-up.
"""

from __future__ import annotations

import abc
import csv
import dataclasses
import functools
import math
import os
import types
from dataclasses import dataclass
from typing import Any, Mapping, Union

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from quadmpc.params import VehicleParams

__all__ = [
    "REFERENCE_NAMES",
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

Symbolic = Union[ca.SX, ca.MX]

REFERENCE_NAMES = ("lissajous", "hover", "step", "circle", "figure8", "helix")

# Name of the cached_property slot in the instance __dict__; dropped when
# pickling because a compiled casadi.Function is cache, not state.
_FUNCTION_ATTR = "_function"


# --------------------------------------------------------------------------
# validation helpers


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


def _format(value: object) -> str:
    """Deterministic text of a field value for :meth:`Reference.key`.

    ``repr`` of a Python float is the shortest string that round-trips, i.e.
    full precision; numpy scalars are converted first because their repr
    changed between numpy versions.
    """
    if isinstance(value, (bool, type(None), str)):
        return repr(value)
    if isinstance(value, (int, np.integer)):
        return repr(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (tuple, list)):
        return "(" + ",".join(_format(item) for item in value) + ")"
    return repr(value)


# --------------------------------------------------------------------------
# base class


@dataclass(frozen=True, eq=False)
class ReferenceSample:
    """Reference evaluated at one or several times.

    Attributes
    ----------
    t : numpy.ndarray, shape () or (n,)
        Times, s.
    p : numpy.ndarray, shape (3,) or (n, 3)
        Position, m.
    v : numpy.ndarray, shape (3,) or (n, 3)
        Velocity, m/s.
    a : numpy.ndarray, shape (3,) or (n, 3)
        Acceleration, m/s².
    yaw : numpy.ndarray, shape () or (n,)
        Desired yaw ψ_d, rad.
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    yaw: np.ndarray

    @property
    def x(self) -> np.ndarray:
        """Outer-loop reference state ``[p; v]``, shape (6,) or (n, 6), m and m/s."""
        return np.concatenate([self.p, self.v], axis=-1)


class Reference(abc.ABC):
    """Abstract reference trajectory ``t ↦ (p, v, a, ψ)``.

    Subclasses are frozen dataclasses and implement :meth:`position_casadi`
    (and optionally :meth:`yaw_casadi`) with CasADi operations valid for both
    SX and MX. Everything else (derivatives, numeric evaluation, content key,
    feed-forward force) is provided here.
    """

    # ------------------------------------------------------------------ API
    @abc.abstractmethod
    def position_casadi(self, t: Symbolic) -> Symbolic:
        """Reference position as a CasADi expression.

        Parameters
        ----------
        t : SX or MX, shape (1, 1)
            Time, s.

        Returns
        -------
        SX or MX, shape (3, 1)
            Position, m, world frame.
        """

    def yaw_casadi(self, t: Symbolic) -> Symbolic:
        """Desired yaw as a CasADi expression (default 0).

        Parameters
        ----------
        t : SX or MX, shape (1, 1)
            Time, s.

        Returns
        -------
        SX or MX, shape (1, 1)
            Yaw ψ_d, rad.
        """
        return 0 * t

    @functools.cached_property
    def _function(self) -> ca.Function:
        # Built once per instance on a pure SX symbol: ca.jacobian needs a
        # symbol, and calling this Function accepts SX, MX, expressions of t
        # (e.g. t0 + i δ inside an OCP) and numbers alike.
        t = ca.SX.sym("t")
        p = ca.reshape(self.position_casadi(t), 3, 1)
        v = ca.jacobian(p, t)
        a = ca.jacobian(v, t)
        yaw = ca.reshape(self.yaw_casadi(t), 1, 1)
        return ca.Function(
            f"reference_{type(self).__name__.lower()}",
            [t],
            [p, v, a, yaw],
            ["t"],
            ["p", "v", "a", "yaw"],
        )

    def casadi(self, t: Any) -> tuple[Any, Any, Any, Any]:
        """Reference position, velocity, acceleration and yaw as CasADi expressions.

        ``v`` and ``a`` are obtained by automatic differentiation of
        :meth:`position_casadi` with respect to the scalar ``t``.

        Parameters
        ----------
        t : SX, MX or float, shape (1, 1)
            Time, s. Any scalar expression is allowed (not only a symbol).

        Returns
        -------
        p, v, a : SX, MX or DM, shape (3, 1)
            Position (m), velocity (m/s), acceleration (m/s²).
        yaw : SX, MX or DM, shape (1, 1)
            Desired yaw, rad.
        """
        p, v, a, yaw = self._function(t)
        return p, v, a, yaw

    def function(self) -> ca.Function:
        """The SX ``casadi.Function`` ``t -> (p, v, a, yaw)`` (cached per instance)."""
        return self._function

    def evaluate(self, t: Any) -> ReferenceSample:
        """Evaluate the reference numerically.

        Parameters
        ----------
        t : float or array_like, shape () or (n,)
            Time(s), s. Python floats, numpy scalars and 1-D arrays are
            accepted.

        Returns
        -------
        ReferenceSample
            For scalar ``t``: ``p, v, a`` of shape (3,) and 0-d ``t``, ``yaw``.
            For ``t`` of shape (n,): ``p, v, a`` of shape (n, 3), ``yaw`` (n,).

        Raises
        ------
        ValueError
            If ``t`` is not finite or has more than one dimension.
        """
        times = _times(t)
        if times.ndim == 0:
            p, v, a, yaw = (np.asarray(out, dtype=float) for out in self._function(float(times)))
            return ReferenceSample(
                t=times, p=p.reshape(3), v=v.reshape(3), a=a.reshape(3), yaw=yaw.reshape(())
            )
        n = times.shape[0]
        if n == 0:
            empty = np.zeros((0, 3))
            return ReferenceSample(t=times, p=empty, v=empty.copy(), a=empty.copy(), yaw=np.zeros(0))
        # A 1-by-n row makes CasADi evaluate the scalar-input Function n
        # times in one call (horizontal repetition), giving 3-by-n outputs.
        p, v, a, yaw = (np.asarray(out, dtype=float) for out in self._function(times.reshape(1, n)))
        return ReferenceSample(t=times, p=p.T.copy(), v=v.T.copy(), a=a.T.copy(), yaw=yaw.reshape(n))

    def feedforward_force(self, t: Any, params: VehicleParams) -> np.ndarray:
        """Feed-forward world force ``u_r = m (a_r + g e3)``.

        Parameters
        ----------
        t : float or array_like, shape () or (n,)
            Time(s), s.
        params : VehicleParams
            Mass (kg) and gravity (m/s²).

        Returns
        -------
        numpy.ndarray, shape (3,) or (n, 3)
            Force, N.
        """
        a = self.evaluate(t).a
        return params.mass * (a + np.array([0.0, 0.0, params.gravity]))

    def key(self) -> str:
        """Stable text identifying the reference: class name and all fields.

        Floats are written at full precision, so two references have the same
        key exactly when they have the same parameters. Used in content
        hashes of generated code.
        """
        parts = [
            f"{item.name}={_format(getattr(self, item.name))}"
            for item in dataclasses.fields(self)  # type: ignore[arg-type]
        ]
        return f"{type(self).__name__}(" + ",".join(parts) + ")"

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop(_FUNCTION_ATTR, None)
        return state


def _times(t: Any) -> np.ndarray:
    """Validate evaluation times: finite, 0-d or 1-d; returns a float array."""
    try:
        times = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"t must be a finite number or 1-D array of finite numbers (s), got {t!r}") from None
    if times.ndim > 1:
        raise ValueError(f"t must be a scalar or a 1-D array (s), got shape {times.shape}")
    if not np.all(np.isfinite(times)):
        raise ValueError("t must be finite (s); got a NaN or infinite time")
    return times


def _smoothstep5(s: Symbolic) -> Symbolic:
    """Quintic smoothstep ``10 s³ − 15 s⁴ + 6 s⁵``: 0→1 on [0, 1] with zero 1st and 2nd derivatives at both ends (C²)."""
    return s**3 * (10 + s * (-15 + 6 * s))


# --------------------------------------------------------------------------
# analytic references


@dataclass(frozen=True)
class Lissajous(Reference):
    """The paper's reference, ``p(t) = [A1 sin ω1 t, A2 sin ω2 t, h]``, yaw 0.

    Defaults give ``[0.5 sin 0.3t, 0.3 sin 0.6t, 0.4]`` (paper §4.1, SPEC §3).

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _vector("amplitude", self.amplitude, 2, _nonnegative))
        object.__setattr__(self, "frequency", _vector("frequency", self.frequency, 2, _nonnegative))
        object.__setattr__(self, "altitude", _finite("altitude", self.altitude))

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vector("position", self.position, 3))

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _vector("start", self.start, 3))
        object.__setattr__(self, "end", _vector("end", self.end, 3))
        object.__setattr__(self, "t_step", _finite("t_step", self.t_step))
        object.__setattr__(self, "rise_time", _positive("rise_time", self.rise_time))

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive("radius", self.radius))
        object.__setattr__(self, "omega", _finite("omega", self.omega))
        object.__setattr__(self, "center", _vector("center", self.center, 3))

    def position_casadi(self, t: Symbolic) -> Symbolic:
        cx, cy, cz = self.center
        wt = self.omega * t
        return ca.vertcat(cx + self.radius * ca.cos(wt), cy + self.radius * ca.sin(wt), cz + 0 * t)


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

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _vector("amplitude", self.amplitude, 2, _nonnegative))
        object.__setattr__(self, "omega", _finite("omega", self.omega))
        object.__setattr__(self, "altitude", _finite("altitude", self.altitude))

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive("radius", self.radius))
        object.__setattr__(self, "omega", _finite("omega", self.omega))
        object.__setattr__(self, "climb_rate", _finite("climb_rate", self.climb_rate))
        object.__setattr__(self, "center", _vector("center", self.center, 3))

    def position_casadi(self, t: Symbolic) -> Symbolic:
        cx, cy, cz = self.center
        wt = self.omega * t
        return ca.vertcat(
            cx + self.radius * ca.cos(wt),
            cy + self.radius * ca.sin(wt),
            cz + self.climb_rate * t,
        )


# --------------------------------------------------------------------------
# user waypoints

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
        try:
            times = np.asarray(self.times, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"times must be a 1-D sequence of finite numbers (s), got {self.times!r}") from None
        if times.ndim != 1 or times.shape[0] < 2:
            raise ValueError(f"times must be a 1-D sequence of at least 2 times (s), got shape {times.shape}")
        if not np.all(np.isfinite(times)):
            raise ValueError("times must be finite (s); found NaN or infinite values")
        # A spline through knots closer than 1 ms has unbounded derivatives.
        if not np.all(np.diff(times) >= MIN_KNOT_SPACING):
            bad = int(np.argmax(~(np.diff(times) >= MIN_KNOT_SPACING)))
            raise ValueError(
                f"times must be strictly increasing by at least {MIN_KNOT_SPACING} s; times[{bad + 1}] = "
                f"{times[bad + 1]!r} follows times[{bad}] = {times[bad]!r}"
            )
        if np.max(np.abs(times)) > MAX_MAGNITUDE:
            raise ValueError(f"times must lie in [-1e6, 1e6] s, got up to {np.max(np.abs(times))!r}")
        try:
            positions = np.asarray(self.positions, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"positions must be an (n, 3) array of finite numbers (m), got {self.positions!r}") from None
        if positions.shape != (times.shape[0], 3):
            raise ValueError(
                f"positions must have shape (n, 3) = ({times.shape[0]}, 3) to match times (m), "
                f"got {positions.shape}"
            )
        if not np.all(np.isfinite(positions)):
            raise ValueError("positions must be finite (m); found NaN or infinite values")
        yaws = None
        if self.yaws is not None:
            try:
                yaws_arr = np.asarray(self.yaws, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"yaws must be a 1-D sequence of finite numbers (rad) or None, got {self.yaws!r}") from None
            if yaws_arr.shape != times.shape:
                raise ValueError(
                    f"yaws must have shape ({times.shape[0]},) to match times (rad), got {yaws_arr.shape}"
                )
            if not np.all(np.isfinite(yaws_arr)):
                raise ValueError("yaws must be finite (rad); found NaN or infinite values")
            yaws = tuple(float(y) for y in yaws_arr)
        if self.boundary not in SPLINE_BOUNDARIES:
            raise ValueError(f"boundary must be one of {SPLINE_BOUNDARIES}, got {self.boundary!r}")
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
        try:
            with open(name, newline="", encoding="utf-8") as handle:
                lines = [
                    line for line in handle if line.strip() and not line.lstrip().startswith("#")
                ]
        except OSError as exc:
            raise ValueError(f"{name}: cannot read reference CSV ({exc.strerror or exc})") from None
        if not lines:
            raise ValueError(f"{name}: empty reference CSV, expected a header with t,x,y,z")
        reader = csv.reader(lines)
        header = [column.strip().lower() for column in next(reader)]
        missing = [column for column in ("t", "x", "y", "z") if column not in header]
        if missing:
            raise ValueError(
                f"{name}: missing column(s) {', '.join(missing)}; header must contain t,x,y,z "
                f"(optional yaw), got {','.join(header)}"
            )
        wanted = ["t", "x", "y", "z"] + (["yaw"] if "yaw" in header else [])
        index = {column: header.index(column) for column in wanted}
        rows: list[list[float]] = []
        for line_number, row in enumerate(reader, start=2):
            values = []
            for column in wanted:
                try:
                    values.append(float(row[index[column]]))
                except (IndexError, ValueError):
                    cell = row[index[column]] if index[column] < len(row) else "<missing>"
                    raise ValueError(
                        f"{name}: data row {line_number - 1}: column {column} is not a number: {cell!r}"
                    ) from None
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"{name}: data row {line_number - 1}: NaN or infinite value")
            rows.append(values)
        if len(rows) < 2:
            raise ValueError(f"{name}: need at least 2 waypoint rows, got {len(rows)}")
        data = np.asarray(rows)
        try:
            return cls(
                times=tuple(data[:, 0]),
                positions=tuple(map(tuple, data[:, 1:4])),
                yaws=tuple(data[:, 4]) if "yaw" in index else None,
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


# --------------------------------------------------------------------------
# factory

# Read-only view: the registry is configuration, not mutable module state.
_REFERENCE_CLASSES: Mapping[str, type] = types.MappingProxyType({
    "lissajous": Lissajous,
    "hover": Hover,
    "step": Step,
    "circle": Circle,
    "figure8": Figure8,
    "helix": Helix,
})


def make_reference(name: str, **kwargs: Any) -> Reference:
    """Build a named reference.

    Parameters
    ----------
    name : str
        One of :data:`REFERENCE_NAMES` (case-insensitive).
    **kwargs
        Parameters of the reference class (see each class).

    Returns
    -------
    Reference

    Raises
    ------
    ValueError
        For an unknown name (the message lists the valid names), an unknown
        keyword, or an invalid parameter.
    """
    key = str(name).strip().lower()
    if key not in _REFERENCE_CLASSES:
        raise ValueError(f"unknown reference {name!r}; valid names are {', '.join(REFERENCE_NAMES)}")
    cls = _REFERENCE_CLASSES[key]
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(kwargs) - set(valid))
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(unknown)} for reference {key!r}; "
            f"valid parameters are {', '.join(valid)}"
        )
    return cls(**kwargs)
