"""Simulation results: data containers, metrics (SPEC §9) and file formats.

This module is data only (numpy + the standard library); it imports no solver
and no CasADi, so results can be loaded, analysed and plotted anywhere.

Contents
--------
ExitStatus
    Why a simulation stopped.
UpdateRecords, RecordBuffer
    Per-controller-update diagnostics (residual norm, iterations, fallback
    code, horizon, wall time) and a preallocated builder for the control loop.
SimResult
    One closed-loop run sampled at the controller instants.
compute_metrics
    The metrics of SPEC §9, defined once here and used everywhere.
save_npz, load_npz, save_csv, save_summary_json
    Exact binary round trip, a spreadsheet-friendly table and a JSON summary.
    All writes are atomic (:mod:`quadmpc.io`).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Union

import numpy as np

from quadmpc.io import atomic_path, atomic_write_text, strict_json

__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_MASS",
    "DEFAULT_GRAVITY",
    "DEFAULT_Q",
    "DEFAULT_R",
    "FALLBACK_CODES",
    "ExitStatus",
    "RecordBuffer",
    "SimResult",
    "UpdateRecords",
    "compute_metrics",
    "load_npz",
    "save_csv",
    "save_npz",
    "save_summary_json",
]

PathLike = Union[str, "os.PathLike[str]"]

#: Vehicle mass used by the metrics when ``info`` gives none, kg (SPEC §1).
DEFAULT_MASS = 1.12
#: Gravitational acceleration used by the metrics when ``info`` gives none, m/s².
DEFAULT_GRAVITY = 9.81
#: Diagonal of the state weight Q of the closed-loop cost (SPEC §4).
DEFAULT_Q: tuple[float, ...] = (100.0, 100.0, 320.0, 300.0, 340.0, 160.0)
#: Diagonal of the input weight R of the closed-loop cost (SPEC §4).
DEFAULT_R: tuple[float, ...] = (1.0, 1.0, 1.0)

#: Meaning of the :attr:`UpdateRecords.fallback` codes.
FALLBACK_CODES: tuple[tuple[int, str], ...] = (
    (0, "none"),
    (1, "Lyapunov check failed: auxiliary law zeta_aux applied"),
    (2, "non-finite state or input: safe law applied"),
    (3, "diverged residual: safe law applied"),
)

# Version of the npz layout written by save_npz (bump on incompatible change).
_NPZ_FORMAT_VERSION = 1


class ExitStatus(str, enum.Enum):
    """Why a simulation stopped. The values are stable strings (used in files)."""

    #: The run reached its planned duration.
    OK = "ok"
    #: The position error exceeded the divergence limit.
    DIVERGED = "diverged"
    #: ``|θ|`` came close to π/2, where the ZYX Euler model is singular.
    ATTITUDE_SINGULAR = "attitude_singular"
    #: The plant state became NaN or infinite.
    NON_FINITE_STATE = "non_finite_state"
    #: The controller raised an exception.
    CONTROLLER_ERROR = "controller_error"
    #: The run was interrupted (e.g. KeyboardInterrupt) before its end.
    INTERRUPTED = "interrupted"

    def __str__(self) -> str:  # "ok" rather than "ExitStatus.OK" in messages
        return self.value


# --------------------------------------------------------------------------- helpers
def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _float_array(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """Read-only float64 copy of ``value`` with the exact ``shape`` (-1 = any)."""
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array, got {type(value).__name__}") from None
    if arr.ndim != len(shape) or any(s != -1 and a != s for a, s in zip(arr.shape, shape)):
        want = "(" + ", ".join("K" if s == -1 else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    return _readonly(arr)


def _int_array(value: Any, name: str) -> np.ndarray:
    """Read-only int64 1-D copy of ``value``; floats must be integral."""
    arr = np.asarray(value)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            raise ValueError(f"{name} must hold integers, got non-integral values")
    elif arr.dtype.kind not in "iub" and arr.size:
        raise ValueError(f"{name} must hold integers, got dtype {arr.dtype}")
    return _readonly(np.array(arr, dtype=np.int64, copy=True))


def _to_jsonable(obj: Any, where: str = "info") -> Any:
    """Convert ``obj`` to plain JSON types (dict/list/str/int/float/bool/None).

    numpy scalars and arrays, tuples, enums, paths and dataclasses are
    converted; mapping keys become strings. Anything else raises ValueError
    naming where it was found, so a non-serialisable ``info`` fails when the
    result is built rather than when it is saved.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, enum.Enum):
        return _to_jsonable(obj.value, where)
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return _to_jsonable(obj.tolist(), where)
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: _to_jsonable(getattr(obj, f.name), f"{where}.{f.name}")
            for f in dataclasses.fields(obj)
            if not f.name.startswith("_")
        }
    if isinstance(obj, Mapping):
        return {str(k): _to_jsonable(v, f"{where}[{k!r}]") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_jsonable(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise ValueError(f"{where} is not JSON-serialisable: {type(obj).__name__} {obj!r}")


# ---------------------------------------------------------------------- UpdateRecords
_RECORD_FIELDS: tuple[str, ...] = (
    "t",
    "residual_norm",
    "iterations",
    "fallback",
    "horizon",
    "update_ns",
    "solver_ns",
)
_RECORD_FLOAT_FIELDS = frozenset({"t", "residual_norm"})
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


@dataclass(frozen=True, eq=False)
class UpdateRecords:
    """Diagnostics of every controller update, one entry per ``step`` call.

    All arrays have shape (n,), are read-only copies, and share the same n.

    Parameters
    ----------
    t : array_like of float
        Time of the update, s.
    residual_norm : array_like of float
        Optimality residual norm ‖F‖ after the update (mixed units of the
        cost gradient); NaN when the controller has no residual.
    iterations : array_like of int
        Inner iterations used (GMRES, Newton or IPOPT), ``>= 0``.
    fallback : array_like of int
        Fallback code: 0 none, 1 Lyapunov check → auxiliary law ζ_aux,
        2 non-finite state/input → safe law, 3 diverged residual → safe law
        (see :data:`FALLBACK_CODES`).
    horizon : array_like of int
        Prediction horizon N in use, 0 when not applicable.
    update_ns : array_like of int
        Wall time of the whole update (``perf_counter_ns``), ns.
    solver_ns : array_like of int
        Wall time inside the native kernel / solver, ns; equal to
        ``update_ns`` where the two are not separate.
    """

    t: np.ndarray
    residual_norm: np.ndarray
    iterations: np.ndarray
    fallback: np.ndarray
    horizon: np.ndarray
    update_ns: np.ndarray
    solver_ns: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for name in _RECORD_FIELDS:
            value = getattr(self, name)
            if name in _RECORD_FLOAT_FIELDS:
                arr = _float_array(value, f"UpdateRecords.{name}", (-1,))
            else:
                arr = _int_array(value, f"UpdateRecords.{name}")
            if n is None:
                n = arr.shape[0]
            elif arr.shape[0] != n:
                raise ValueError(
                    f"UpdateRecords.{name} has {arr.shape[0]} entries, expected {n} "
                    "(all record arrays must have the same length)"
                )
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @classmethod
    def empty(cls) -> "UpdateRecords":
        """Records of zero updates (for controllers or runs without any)."""
        return cls(**{name: np.zeros(0) for name in _RECORD_FIELDS})

    @classmethod
    def concatenate(cls, parts: Iterable["UpdateRecords"]) -> "UpdateRecords":
        """Join several record sets end to end (e.g. a run resumed in pieces)."""
        parts = list(parts)
        if not parts:
            return cls.empty()
        return cls(**{name: np.concatenate([getattr(p, name) for p in parts]) for name in _RECORD_FIELDS})

    @property
    def update_us(self) -> np.ndarray:
        """Wall time of each update, µs (float), shape (n,)."""
        return self.update_ns / 1e3

    @property
    def solver_us(self) -> np.ndarray:
        """Solver / kernel time of each update, µs (float), shape (n,)."""
        return self.solver_ns / 1e3

    def as_dict(self) -> dict[str, np.ndarray]:
        """The arrays by field name (views of the read-only storage)."""
        return {name: getattr(self, name) for name in _RECORD_FIELDS}

    def equals(self, other: "UpdateRecords") -> bool:
        """Exact equality of every array (NaN equal to NaN)."""
        if not isinstance(other, UpdateRecords):
            return False
        return all(
            np.array_equal(getattr(self, n), getattr(other, n), equal_nan=n in _RECORD_FLOAT_FIELDS)
            for n in _RECORD_FIELDS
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
        return UpdateRecords(**{name: rows[name] for name in _RECORD_FIELDS})


# -------------------------------------------------------------------------- SimResult
# (field name, trailing shape) of the per-sample arrays of SimResult.
_SAMPLE_FIELDS: tuple[tuple[str, tuple[int, ...]], ...] = (
    ("t", ()),
    ("x", (12,)),
    ("u", (3,)),
    ("thrust", ()),
    ("torque", (3,)),
    ("ref_p", (3,)),
    ("ref_v", (3,)),
    ("ref_a", (3,)),
    ("ref_yaw", ()),
    ("euler_d", (3,)),
    ("f_ext", (3,)),
)


@dataclass(frozen=True, eq=False)
class SimResult:
    """One closed-loop run, sampled at the K controller instants.

    Row k of every array refers to controller instant ``t[k]``: the plant
    state measured there, the input the controller returned for the interval
    that starts there, and the reference at ``t[k]``. Arrays are stored as
    read-only float64 copies.

    Parameters
    ----------
    t : array_like, shape (K,)
        Controller instants, s, finite and non-decreasing.
    x : array_like, shape (K, 12)
        Plant state ``[p, v, Θ, Θ̇]``: position m, velocity m/s, ZYX Euler
        angles (φ, θ, ψ) rad, Euler rates rad/s. For the point-mass plant
        Θ and Θ̇ are zeros.
    u : array_like, shape (K, 3)
        Commanded total force in the world frame, N.
    ref_p, ref_v, ref_a : array_like, shape (K, 3)
        Reference position m, velocity m/s, acceleration m/s².
    thrust : array_like, shape (K,), optional
        Collective thrust f, N. Default: ``‖u‖`` row-wise (exact for the
        point-mass plant, where the thrust is the commanded force).
    torque : array_like, shape (K, 3), optional
        Body torque τ, N·m, mean over the outer period. Default zeros.
    ref_yaw : array_like, shape (K,), optional
        Reference yaw ψ_d, rad. Default zeros.
    euler_d : array_like, shape (K, 3), optional
        Desired attitude (φ_d, θ_d, ψ_d) from the inner loop, rad. Default
        zeros.
    f_ext : array_like, shape (K, 3), optional
        External (disturbance) force on the plant, N. Default zeros.
    records : UpdateRecords, default empty
        Per-update controller diagnostics.
    status : ExitStatus or str, default ExitStatus.OK
        Why the run stopped (a string value such as ``"diverged"`` is
        converted).
    message : str, default ""
        Human-readable detail of the status.
    info : dict, default {}
        Run description (controller name, plant, N, kmax, trajectory, wind,
        duration, settings...). Converted to plain JSON types on
        construction; ValueError if impossible. The metrics read
        ``info["mass"]`` / ``info["gravity"]`` (or ``info["params"][...]``),
        ``info["dt"]`` and ``info["disturbance"]["gusts"]`` when present.
    sim_wall_s : float, default NaN
        Wall-clock duration of the whole simulation, s (``>= 0`` or NaN).
    u_min, u_max : array_like, shape (3,), optional
        Input box bounds, N (None: unbounded on that side); ``u_min <= u_max``.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    ref_p: np.ndarray
    ref_v: np.ndarray
    ref_a: np.ndarray
    thrust: np.ndarray | None = None
    torque: np.ndarray | None = None
    ref_yaw: np.ndarray | None = None
    euler_d: np.ndarray | None = None
    f_ext: np.ndarray | None = None
    records: UpdateRecords = field(default_factory=UpdateRecords.empty)
    status: ExitStatus = ExitStatus.OK
    message: str = ""
    info: dict = field(default_factory=dict)
    sim_wall_s: float = float("nan")
    u_min: np.ndarray | None = None
    u_max: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = _float_array(self.t, "SimResult.t", (-1,))
        K = t.shape[0]
        if not np.all(np.isfinite(t)):
            raise ValueError("SimResult.t must be finite")
        if K > 1 and np.any(np.diff(t) < 0):
            raise ValueError("SimResult.t must be non-decreasing")
        object.__setattr__(self, "t", t)
        u = _float_array(self.u, "SimResult.u", (K, 3))
        defaults = {
            "thrust": lambda: np.linalg.norm(u, axis=1),
            "torque": lambda: np.zeros((K, 3)),
            "ref_yaw": lambda: np.zeros(K),
            "euler_d": lambda: np.zeros((K, 3)),
            "f_ext": lambda: np.zeros((K, 3)),
        }
        for name, tail in _SAMPLE_FIELDS[1:]:
            value = getattr(self, name)
            if value is None:
                value = defaults[name]()
            object.__setattr__(self, name, _float_array(value, f"SimResult.{name}", (K,) + tail))
        if not isinstance(self.records, UpdateRecords):
            raise ValueError(
                f"SimResult.records must be an UpdateRecords, got {type(self.records).__name__}"
            )
        try:
            status = ExitStatus(self.status)
        except ValueError:
            raise ValueError(
                f"SimResult.status must be one of {[s.value for s in ExitStatus]}, got {self.status!r}"
            ) from None
        object.__setattr__(self, "status", status)
        if not isinstance(self.message, str):
            raise ValueError(f"SimResult.message must be a str, got {type(self.message).__name__}")
        if not isinstance(self.info, Mapping):
            raise ValueError(f"SimResult.info must be a dict, got {type(self.info).__name__}")
        object.__setattr__(self, "info", _to_jsonable(self.info, "SimResult.info"))
        try:
            wall = float(self.sim_wall_s)
        except (TypeError, ValueError):
            raise ValueError(f"SimResult.sim_wall_s must be a float, got {self.sim_wall_s!r}") from None
        if wall < 0 or math.isinf(wall):
            raise ValueError(f"SimResult.sim_wall_s must be >= 0 s and finite (or NaN), got {wall!r}")
        object.__setattr__(self, "sim_wall_s", wall)
        for name in ("u_min", "u_max"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _float_array(value, f"SimResult.{name}", (3,)))
        if self.u_min is not None and self.u_max is not None and np.any(self.u_min > self.u_max):
            raise ValueError(
                f"SimResult.u_min must be <= u_max componentwise, got {self.u_min} and {self.u_max}"
            )

    # ------------------------------------------------------------ derived views
    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def p(self) -> np.ndarray:
        """Position, m, shape (K, 3)."""
        return self.x[:, 0:3]

    @property
    def v(self) -> np.ndarray:
        """Velocity, m/s, shape (K, 3)."""
        return self.x[:, 3:6]

    @property
    def euler(self) -> np.ndarray:
        """ZYX Euler angles (φ, θ, ψ), rad, shape (K, 3)."""
        return self.x[:, 6:9]

    @property
    def euler_rate(self) -> np.ndarray:
        """Euler-angle rates, rad/s, shape (K, 3)."""
        return self.x[:, 9:12]

    @property
    def position_error(self) -> np.ndarray:
        """``p − p_r``, m, shape (K, 3)."""
        return self.p - self.ref_p

    @property
    def velocity_error(self) -> np.ndarray:
        """``v − v_r``, m/s, shape (K, 3)."""
        return self.v - self.ref_v

    @property
    def attitude_error(self) -> np.ndarray:
        """``Θ_d − Θ`` wrapped to [−π, π), rad, shape (K, 3)."""
        return (self.euler_d - self.euler + np.pi) % (2.0 * np.pi) - np.pi

    # ------------------------------------------------------------------ outputs
    def metrics(self, **kwargs: Any) -> dict[str, Any]:
        """Shortcut for :func:`compute_metrics` ``(self, **kwargs)``."""
        return compute_metrics(self, **kwargs)

    def summary(self, **metric_kwargs: Any) -> dict[str, Any]:
        """JSON-serialisable summary.

        Returns
        -------
        dict
            ``{"status": str, "message": str, "metrics": dict, "info": dict}``
            with the metrics of :func:`compute_metrics` (``metric_kwargs`` are
            passed on).
        """
        return {
            "status": self.status.value,
            "message": self.message,
            "metrics": compute_metrics(self, **metric_kwargs),
            "info": self.info,
        }

    def equals(self, other: "SimResult") -> bool:
        """Exact equality of every field (arrays bitwise, NaN equal to NaN)."""
        if not isinstance(other, SimResult):
            return False
        for name, _ in _SAMPLE_FIELDS:
            if not np.array_equal(getattr(self, name), getattr(other, name), equal_nan=True):
                return False
        for name in ("u_min", "u_max"):
            a, b = getattr(self, name), getattr(other, name)
            if (a is None) != (b is None) or (a is not None and not np.array_equal(a, b)):
                return False
        same_wall = self.sim_wall_s == other.sim_wall_s or (
            math.isnan(self.sim_wall_s) and math.isnan(other.sim_wall_s)
        )
        return (
            self.records.equals(other.records)
            and self.status is other.status
            and self.message == other.message
            and json.dumps(self.info, sort_keys=True) == json.dumps(other.info, sort_keys=True)
            and same_wall
        )


# ---------------------------------------------------------------------------- metrics
def _info_number(info: Mapping[str, Any], key: str) -> float | None:
    """``info[key]`` or ``info["params"][key]`` as a float, if present."""
    for source in (info, info.get("params") if isinstance(info.get("params"), Mapping) else None):
        if source is not None and isinstance(source.get(key), (int, float)) and not isinstance(
            source.get(key), bool
        ):
            return float(source[key])
    return None


def _first_number(*candidates: float | None) -> float:
    """The first candidate that is not None, as a float."""
    return float(next(c for c in candidates if c is not None))


def _weight_matrix(w: Any, n: int, name: str) -> np.ndarray:
    """A weight given as a diagonal (n,) or a matrix (n, n), as (n, n)."""
    arr = np.asarray(w, dtype=float)
    if arr.shape == (n,):
        return np.diag(arr)
    if arr.shape == (n, n):
        return arr
    raise ValueError(f"{name} must have shape ({n},) (diagonal) or ({n}, {n}), got {arr.shape}")


def _gust_intervals(gusts: Any, info: Mapping[str, Any]) -> list[tuple[float, float]]:
    """(start, duration) pairs from an argument or from ``info``.

    Accepts a Disturbance-like object (with ``.gusts``), GustEvent-like objects
    (``.start``, ``.duration``), mappings with those keys, or pairs.
    """
    if gusts is None:
        dist = info.get("disturbance")
        if isinstance(dist, Mapping) and "gusts" in dist:
            gusts = dist["gusts"]
        elif "gusts" in info:
            gusts = info["gusts"]
        else:
            return []
    if hasattr(gusts, "gusts"):
        gusts = gusts.gusts
    out = []
    for g in gusts:
        if hasattr(g, "start") and hasattr(g, "duration"):
            out.append((float(g.start), float(g.duration)))
        elif isinstance(g, Mapping):
            out.append((float(g["start"]), float(g["duration"])))
        else:
            start, duration = g[0], g[1]
            out.append((float(start), float(duration)))
    return sorted(out)


def _stat(values: np.ndarray, fn: Any) -> float:
    """``fn(values)`` as a float, NaN for an empty array."""
    return float(fn(values)) if values.size else float("nan")


def compute_metrics(
    result: SimResult,
    q: Any = None,
    r: Any = None,
    *,
    mass: float | None = None,
    gravity: float | None = None,
    after_s: float = 5.0,
    dt: float | None = None,
    gusts: Any = None,
    gust_window_s: float = 2.0,
    pre_gust_s: float = 1.0,
    recovery_floor_m: float = 5e-3,
    bound_tol: float = 1e-9,
) -> dict[str, Any]:
    """Metrics of a run (SPEC §9), as plain JSON-serialisable Python types.

    Rows with a non-finite value are ignored, so a run that stopped early
    (``status != OK``) still gets metrics over its finite part. A metric with
    no data is ``float("nan")`` (written as ``null`` by
    :func:`save_summary_json`).

    Parameters
    ----------
    result : SimResult
    q : array_like, shape (6,) or (6, 6), optional
        State weight of the closed-loop cost; default diag(100, 100, 320,
        300, 340, 160) (SPEC §4).
    r : array_like, shape (3,) or (3, 3), optional
        Input weight; default identity.
    mass : float, optional
        Mass for the feed-forward force ``u_r = m (a_r + g e3)``, kg. Default
        ``info["mass"]`` (or ``info["params"]["mass"]``), else 1.12.
    gravity : float, optional
        m/s²; default from ``info`` likewise, else 9.81.
    after_s : float, default 5.0
        Start of the window of ``rmse_after_5s_m``, s (samples with
        ``t >= after_s − 1e-9``, the slack absorbing rounding of ``k·Δt``).
    dt : float, optional
        Length of the last sample's interval in the cost, s. Default
        ``info["dt"]``, else the previous interval.
    gusts : Disturbance, sequence of GustEvent / mappings / (start, duration), optional
        Gusts to analyse; default ``info["disturbance"]["gusts"]`` or
        ``info["gusts"]`` if present, else none.
    gust_window_s : float, default 2.0
        Window after each gust onset in which the peak deviation is taken, s.
    pre_gust_s : float, default 1.0
        Window before the onset defining the pre-gust error, s.
    recovery_floor_m : float, default 5e-3
        Lowest recovery threshold, m.
    bound_tol : float, default 1e-9
        Tolerance of the bound-violation count, N.

    Returns
    -------
    dict
        ``rmse_m``
            ``sqrt(mean ‖p − p_r‖²)`` over the controller instants, m.
        ``rmse_after_5s_m``
            The same over ``t >= after_s``, m.
        ``max_error_m``
            ``max ‖p − p_r‖``, m.
        ``closed_loop_cost``
            ``Σ_k [½ e_kᵀ Q e_k + ½ (u_k − u_r,k)ᵀ R (u_k − u_r,k)] Δt_k`` with
            ``e = [p − p_r; v − v_r]``, ``Δt_k = t_{k+1} − t_k`` (left
            Riemann sum: ``u_k`` acts on ``[t_k, t_{k+1})``).
        ``median_update_us``, ``p95_update_us``, ``p99_update_us``, ``max_update_us``
            Statistics of ``records.update_ns`` in µs (``numpy.percentile``,
            linear interpolation); ``median_solver_us`` and ``p99_solver_us``
            likewise for ``records.solver_ns``.
        ``mean_residual_norm``, ``max_residual_norm``
            Over the finite ‖F‖ records.
        ``fallbacks``, ``fallback_rate``, ``fallbacks_by_code``
            Number and fraction of updates with a nonzero fallback code, and
            the count per code (string keys).
        ``bound_violations``
            Samples (with finite u) where some component of u lies outside
            ``[u_min − tol, u_max + tol]``; 0 without bounds.
        ``mean_horizon``
            Mean N over the records with N > 0.
        ``gust_start_s``, ``gust_pre_error_m``, ``gust_peak_deviation_m``, ``gust_recovery_time_s``
            One entry per gust (sorted by onset ``s``, end ``e = s + duration``):
            the pre-gust error is ``max ‖p − p_r‖`` over ``[s − pre_gust_s, s)``
            (0 without samples); the peak deviation is ``max ‖p − p_r‖`` over
            ``[s, s + gust_window_s]``; with the threshold
            ``max(2 × pre-gust error, recovery_floor_m)`` the recovery time is
            ``t_k − e`` for the first sample ``t_k >= e`` after which the
            error stays below the threshold up to the next gust's onset (or
            the end of the run): a settling time, resolved to the controller
            period. 0 when the error is already below at ``e``; NaN if it has
            not settled by then.
        ``status``, ``sim_wall_s``, ``n_samples``, ``n_updates``, ``duration_s``
            Run bookkeeping.
    """
    info = result.info
    nan = float("nan")
    m = _first_number(mass, _info_number(info, "mass"), DEFAULT_MASS)
    g = _first_number(gravity, _info_number(info, "gravity"), DEFAULT_GRAVITY)
    Q = _weight_matrix(DEFAULT_Q if q is None else q, 6, "q")
    R = _weight_matrix(DEFAULT_R if r is None else r, 3, "r")
    t = result.t
    K = t.shape[0]

    # Position error at the controller instants, ignoring non-finite rows.
    err = np.linalg.norm(result.position_error, axis=1)
    ok = np.isfinite(err)
    err_ok = err[ok]
    late = ok & (t >= after_s - 1e-9)
    rmse = math.sqrt(float(np.mean(err_ok**2))) if err_ok.size else nan
    rmse_late = math.sqrt(float(np.mean(err[late] ** 2))) if late.any() else nan
    max_err = float(np.max(err_ok)) if err_ok.size else nan

    # Closed-loop cost: stage cost weighted by the interval each input acts on.
    e_x = np.hstack([result.position_error, result.velocity_error])
    u_r = m * (result.ref_a + np.array([0.0, 0.0, g]))
    du = result.u - u_r
    with np.errstate(invalid="ignore", over="ignore"):
        stage = 0.5 * np.einsum("ki,ij,kj->k", e_x, Q, e_x) + 0.5 * np.einsum("ki,ij,kj->k", du, R, du)
    last_dt = dt if dt is not None else _info_number(info, "dt")
    if K >= 2:
        dts = np.append(np.diff(t), t[-1] - t[-2] if last_dt is None else last_dt)
    else:
        dts = np.full(K, nan if last_dt is None else last_dt)
    weighted = stage * dts
    cost_ok = np.isfinite(weighted)
    cost = float(np.sum(weighted[cost_ok])) if cost_ok.any() else nan

    # Controller timing and solver diagnostics.
    rec = result.records
    n_upd = len(rec)
    upd_us = rec.update_ns.astype(np.float64) / 1e3
    sol_us = rec.solver_ns.astype(np.float64) / 1e3
    res = rec.residual_norm[np.isfinite(rec.residual_norm)]
    nonzero_fb = rec.fallback != 0
    codes, counts = np.unique(rec.fallback[nonzero_fb], return_counts=True)
    horizons = rec.horizon[rec.horizon > 0]

    # Input bounds (the simulator's own bounds, not the controller's claim).
    u_ok = np.all(np.isfinite(result.u), axis=1)
    violating = np.zeros(K, dtype=bool)
    if result.u_min is not None:
        violating |= np.any(result.u < result.u_min - bound_tol, axis=1)
    if result.u_max is not None:
        violating |= np.any(result.u > result.u_max + bound_tol, axis=1)
    violations = int(np.count_nonzero(violating & u_ok))

    # Gust response.
    intervals = _gust_intervals(gusts, info)
    t_end = float(t[ok][-1]) if ok.any() else nan
    starts_all = [s for s, _ in intervals]
    g_start, g_pre, g_peak, g_rec = [], [], [], []
    for s, d in intervals:
        e_end = s + d
        pre_mask = ok & (t >= s - pre_gust_s) & (t < s)
        pre = float(np.max(err[pre_mask])) if pre_mask.any() else 0.0
        peak_mask = ok & (t >= s) & (t <= s + gust_window_s)
        peak = float(np.max(err[peak_mask])) if peak_mask.any() else nan
        threshold = max(2.0 * pre, recovery_floor_m)
        later = [s2 for s2 in starts_all if s2 >= e_end and s2 > s]
        horizon_end = min(later) if later else t_end
        win = ok & (t >= e_end - 1e-12) & (t <= horizon_end)
        t_win, err_win = t[win], err[win]
        if t_win.size == 0:
            recovery = nan
        else:
            above = np.nonzero(err_win >= threshold)[0]
            if above.size == 0:
                recovery = 0.0
            elif above[-1] == t_win.size - 1:
                recovery = nan  # still above the threshold at the end of the window
            else:
                recovery = max(float(t_win[above[-1] + 1] - e_end), 0.0)
        g_start.append(float(s))
        g_pre.append(pre)
        g_peak.append(peak)
        g_rec.append(recovery)

    return {
        "status": result.status.value,
        "rmse_m": rmse,
        "rmse_after_5s_m": rmse_late,
        "max_error_m": max_err,
        "closed_loop_cost": cost,
        "median_update_us": _stat(upd_us, np.median),
        "p95_update_us": _stat(upd_us, lambda a: np.percentile(a, 95)),
        "p99_update_us": _stat(upd_us, lambda a: np.percentile(a, 99)),
        "max_update_us": _stat(upd_us, np.max),
        "median_solver_us": _stat(sol_us, np.median),
        "p99_solver_us": _stat(sol_us, lambda a: np.percentile(a, 99)),
        "mean_residual_norm": _stat(res, np.mean),
        "max_residual_norm": _stat(res, np.max),
        "fallbacks": int(np.count_nonzero(nonzero_fb)),
        "fallback_rate": float(np.count_nonzero(nonzero_fb) / n_upd) if n_upd else nan,
        "fallbacks_by_code": {str(int(c)): int(n) for c, n in zip(codes, counts)},
        "bound_violations": violations,
        "mean_horizon": _stat(horizons.astype(np.float64), np.mean),
        "gust_start_s": g_start,
        "gust_pre_error_m": g_pre,
        "gust_peak_deviation_m": g_peak,
        "gust_recovery_time_s": g_rec,
        "sim_wall_s": result.sim_wall_s,
        "n_samples": int(K),
        "n_updates": int(n_upd),
        "duration_s": float(t[-1] - t[0]) if K else 0.0,
    }


# ------------------------------------------------------------------------- file I/O
def save_npz(result: SimResult, path: PathLike) -> Path:
    """Save ``result`` to a compressed ``.npz`` file, atomically.

    Every array is stored bitwise, the records as ``records_<field>``, the
    status and message as strings and ``info`` as a JSON string, so that
    :func:`load_npz` returns an identical result (``SimResult.equals``). No
    pickled objects are written.

    Parameters
    ----------
    result : SimResult
    path : str or os.PathLike
        Destination (conventionally ``*.npz``; no suffix is appended).

    Returns
    -------
    pathlib.Path
    """
    arrays: dict[str, np.ndarray] = {name: getattr(result, name) for name, _ in _SAMPLE_FIELDS}
    for name in _RECORD_FIELDS:
        arrays[f"records_{name}"] = getattr(result.records, name)
    arrays["status"] = np.array(result.status.value)
    arrays["message"] = np.array(result.message)
    arrays["info_json"] = np.array(json.dumps(result.info, sort_keys=True))
    arrays["sim_wall_s"] = np.array(result.sim_wall_s)
    arrays["format_version"] = np.array(_NPZ_FORMAT_VERSION)
    for name in ("u_min", "u_max"):
        if getattr(result, name) is not None:
            arrays[name] = getattr(result, name)
    target = Path(path)
    with atomic_path(target) as tmp:
        # A file object, not a name: np.savez would append ".npz" to a name.
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
    return target


def load_npz(path: PathLike) -> SimResult:
    """Load a result written by :func:`save_npz`.

    Raises
    ------
    ValueError
        If the file is not a quadmpc result or has an unknown format version.
    """
    with np.load(Path(path), allow_pickle=False) as data:
        if "format_version" not in data.files:
            raise ValueError(f"{path} is not a quadmpc result file (no format_version)")
        version = int(data["format_version"])
        if version != _NPZ_FORMAT_VERSION:
            raise ValueError(
                f"{path} has result format version {version}; this quadmpc reads "
                f"version {_NPZ_FORMAT_VERSION}"
            )
        records = UpdateRecords(**{name: data[f"records_{name}"] for name in _RECORD_FIELDS})
        return SimResult(
            **{name: data[name] for name, _ in _SAMPLE_FIELDS},
            records=records,
            status=ExitStatus(str(data["status"])),
            message=str(data["message"]),
            info=json.loads(str(data["info_json"])),
            sim_wall_s=float(data["sim_wall_s"]),
            u_min=data["u_min"] if "u_min" in data.files else None,
            u_max=data["u_max"] if "u_max" in data.files else None,
        )


#: Column names of :func:`save_csv`, with units in the names.
CSV_COLUMNS: tuple[str, ...] = (
    "t_s",
    "x_m", "y_m", "z_m",
    "vx_m_s", "vy_m_s", "vz_m_s",
    "phi_rad", "theta_rad", "psi_rad",
    "phi_dot_rad_s", "theta_dot_rad_s", "psi_dot_rad_s",
    "ux_N", "uy_N", "uz_N",
    "thrust_N",
    "tau_x_Nm", "tau_y_Nm", "tau_z_Nm",
    "ref_x_m", "ref_y_m", "ref_z_m",
    "ref_vx_m_s", "ref_vy_m_s", "ref_vz_m_s",
    "ref_ax_m_s2", "ref_ay_m_s2", "ref_az_m_s2",
    "ref_yaw_rad",
    "phi_d_rad", "theta_d_rad", "psi_d_rad",
    "fext_x_N", "fext_y_N", "fext_z_N",
    "residual_norm", "iterations", "fallback", "horizon", "update_ns", "solver_ns",
)  # fmt: skip


def save_csv(result: SimResult, path: PathLike) -> Path:
    """Save the per-sample table of ``result`` as CSV, atomically.

    One header line (:data:`CSV_COLUMNS`, units in the names) and one row per
    controller instant. Floats are written with ``repr`` (shortest exact
    decimal), so the table reloads bitwise. The record columns of row k are
    those of update k; they are empty where the run has fewer updates than
    samples.

    Parameters
    ----------
    result : SimResult
    path : str or os.PathLike

    Returns
    -------
    pathlib.Path
    """
    K = len(result)
    float_cols = np.column_stack(
        [
            result.t, result.x, result.u, result.thrust, result.torque,
            result.ref_p, result.ref_v, result.ref_a, result.ref_yaw,
            result.euler_d, result.f_ext,
        ]
    ) if K else np.zeros((0, 36))  # fmt: skip
    rec = result.records
    n_rec = min(len(rec), K)
    lines = [",".join(CSV_COLUMNS)]
    for k in range(K):
        fields = [repr(v) for v in float_cols[k].tolist()]
        if k < n_rec:
            fields.append(repr(float(rec.residual_norm[k])))
            fields.extend(
                str(int(getattr(rec, n)[k]))
                for n in ("iterations", "fallback", "horizon", "update_ns", "solver_ns")
            )
        else:
            fields.extend([""] * 6)
        lines.append(",".join(fields))
    return atomic_write_text(path, "\n".join(lines) + "\n")


def save_summary_json(result: SimResult, path: PathLike, **metric_kwargs: Any) -> Path:
    """Write :meth:`SimResult.summary` as strict JSON (NaN → null), atomically.

    Parameters
    ----------
    result : SimResult
    path : str or os.PathLike
    **metric_kwargs
        Passed to :func:`compute_metrics`.

    Returns
    -------
    pathlib.Path
    """
    text = json.dumps(strict_json(result.summary(**metric_kwargs)), indent=2, allow_nan=False)
    return atomic_write_text(path, text + "\n")
