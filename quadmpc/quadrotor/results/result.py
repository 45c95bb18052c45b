"""The result object of one closed-loop run: :class:`SimResult` and :class:`ExitStatus`."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from quadmpc.engine._arrays import _float_array, _to_jsonable
from quadmpc.quadrotor.results.metrics import compute_metrics
from quadmpc.engine.records import ExitStatus, UpdateRecords
from quadmpc.engine.violations import input_bound_violations

__all__ = ["SAMPLE_FIELDS", "ExitStatus", "SimResult"]


#: (field name, trailing shape) of the per-sample arrays of SimResult.
SAMPLE_FIELDS: tuple[tuple[str, tuple[int, ...]], ...] = (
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
        for name, tail in SAMPLE_FIELDS[1:]:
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

    @property
    def violations(self) -> dict[str, float]:
        """Largest violation of each finite side of the force box over the commanded forces, N (≥ 0), by
        name: ``u_min[j]`` (u_j ≥ u_min,j), ``u_max[j]`` (u_j ≤ u_max,j); empty without a box. Past the
        simulator's ``constraint_tolerance`` the status is ``constraint_violated``."""
        if self.u_min is None and self.u_max is None:
            return {}
        inf = np.full(3, np.inf)
        lo = -inf if self.u_min is None else self.u_min
        hi = inf if self.u_max is None else self.u_max
        finite = np.all(np.isfinite(self.u), axis=1)
        return input_bound_violations(self.u[finite], lo.tolist(), hi.tolist())

    def summary(self, **metric_kwargs: Any) -> dict[str, Any]:
        """JSON-serialisable summary.

        Returns
        -------
        dict
            ``{"status": str, "message": str, "metrics": dict, "violations": dict, "info": dict}``
            with the metrics of :func:`compute_metrics` (``metric_kwargs`` are
            passed on) and the force box's largest violations (:attr:`violations`, N).
        """
        return {
            "status": self.status.value,
            "message": self.message,
            "metrics": compute_metrics(self, **metric_kwargs),
            "violations": self.violations,
            "info": self.info,
        }

    def equals(self, other: "SimResult") -> bool:
        """Exact equality of every field (arrays bitwise, NaN equal to NaN)."""
        if not isinstance(other, SimResult):
            return False
        for name, _ in SAMPLE_FIELDS:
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
