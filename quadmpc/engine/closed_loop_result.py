"""What a closed-loop run of an engine OCP is judged by and gives back: its settings and its result.

:class:`ClosedLoopSettings` states the tolerance a run's constraints are
judged by, when an update's input is applied and how the controller is
initialised; :class:`ExampleResult` is the run: trajectories, cost, the
largest violation of every constraint, the per-update records and the
status. :func:`quadmpc.engine.closed_loop.run_closed_loop` makes them.
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType
from typing import ClassVar, Mapping

import numpy as np

from quadmpc.engine.records import ExitStatus, UpdateRecords
from quadmpc.engine.validation import Flag, OneOf, Real, Spec, check_fields
from quadmpc.engine.violations import verdict

__all__ = ["INPUT_TIMINGS", "ClosedLoopSettings", "ExampleResult"]

#: When the input of an update is applied (:attr:`ClosedLoopSettings.input_timing`).
INPUT_TIMINGS = ("after_update", "before_update")


@dataclasses.dataclass(frozen=True)
class ClosedLoopSettings:
    """How :func:`run_closed_loop` flies a problem and judges the run.

    Parameters
    ----------
    violation_tolerance : float
        Largest violation of any constraint (each finite input bound, in the
        input's unit; each inequality ``h_k`` of the description, in ``h_k``'s
        unit) that a run may show and still be ``ok``; past it the status is
        ``constraint_violated``, naming the constraint. Default 1e-3, range
        [0, 1e6].
    input_timing : {"after_update", "before_update"}
        ``after_update`` (default): the input of the update at t_k is applied
        over [t_k, t_{k+1}) (no computation delay). ``before_update``: the
        input held before the update at t_k is applied (the update's own
        result is applied from t_{k+1}, one period of computation delay, as
        a real-time loop or autogenu's simulator does); over the first period
        the first input of the plan that ``reset`` made (``initial_input()``;
        for a controller without one, the input of its first update).
    reset_newton : bool
        Run the controller's Newton initialisation at reset (default True);
        False starts from the controller's initial guess as it is (no forced
        Newton iteration; the engine's ``reset(newton=False)``); a controller
        whose reset has no ``newton`` option (IPOPT, which solves every update
        to convergence) is reset as usual.
    """

    violation_tolerance: float = 1e-3
    input_timing: str = "after_update"
    reset_newton: bool = True

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "violation_tolerance": Real(lo=0.0, hi=1e6),
        "input_timing": OneOf(INPUT_TIMINGS),
        "reset_newton": Flag(),
    })

    def __post_init__(self):
        check_fields(self, **self.FIELD_SPECS)

    def replace(self, **changes) -> "ClosedLoopSettings":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)



@dataclasses.dataclass(frozen=True, eq=False)
class ExampleResult:
    """One closed-loop run of an example.

    Attributes
    ----------
    example : str
        Example name.
    solver : str
        ``"cgmres"`` (the engine) or ``"ipopt"``.
    t : ndarray, shape (K + 1,)
        Controller instants and the end time, s.
    x : ndarray, shape (K + 1, nx)
        Plant state at ``t`` (units of the description's x).
    u : ndarray, shape (K, nu)
        Input applied over [t_k, t_{k+1}).
    stage_cost : ndarray, shape (K,)
        ``Δt · L(x_k, u_k, ps(t_k), pg)``.
    cost : float
        Closed-loop cost, the sum of ``stage_cost``.
    h_max : ndarray, shape (K,) or None
        Largest value of any inequality ``h`` over the plant's RK4 substeps of
        period k (≤ 0: satisfied); None for an OCP without ``h``.
    violations : dict of str -> float
        Largest violation over the run of every constraint, ≥ 0, by name
        (:mod:`quadmpc.engine.violations`): each finite input bound
        ``u_min[j]``/``u_max[j]`` over the applied inputs (input's unit), each
        inequality ``h[k]`` over the initial state and every plant RK4 substep
        (``h_k``'s unit).
    violation_tolerance : float
        The tolerance the status was judged by (:class:`ClosedLoopSettings`).
    records : UpdateRecords
        Per-update controller records (residual, iterations, fallback, time).
    status : ExitStatus
        Why the run stopped; ``constraint_violated`` when it reached its end
        with a violation past ``violation_tolerance``.
    message : str
        Detail of the status.
    info : dict
        Description of the run (solver settings, N, δ, Δt, …), JSON-ready.
    wall_s : float
        Wall time of the whole run, s.
    """

    example: str
    solver: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    stage_cost: np.ndarray
    cost: float
    h_max: np.ndarray | None
    records: UpdateRecords
    status: ExitStatus
    message: str
    info: dict
    wall_s: float
    violations: Mapping[str, float] = dataclasses.field(default_factory=dict)
    violation_tolerance: float = ClosedLoopSettings.violation_tolerance

    @property
    def ok(self) -> bool:
        """The run reached its planned duration within the constraints' tolerance."""
        return self.status is ExitStatus.OK

    @property
    def max_violation(self) -> float:
        """Largest violation of any constraint over the run (unit of that constraint), 0 when none."""
        return verdict(self.violations, self.violation_tolerance)[1]

    @property
    def violates(self) -> bool:
        """Some constraint was exceeded by more than :attr:`violation_tolerance`."""
        return verdict(self.violations, self.violation_tolerance)[2]

    @property
    def fallback_count(self) -> int:
        """Updates that applied a fallback input (record code ≠ 0)."""
        return int(np.count_nonzero(self.records.fallback))

    def summary(self) -> dict:
        """Scalars of the run (JSON-ready)."""
        upd = self.records.update_us
        out = {
            "example": self.example, "solver": self.solver, "status": self.status.value, "message": self.message,
            "closed_loop_cost": self.cost, "updates": int(len(self.records)),
            "fallbacks": self.fallback_count,
            "median_update_us": float(np.median(upd)) if upd.size else None,
            "max_update_us": float(np.max(upd)) if upd.size else None,
            "final_state": self.x[-1].tolist(), "wall_s": self.wall_s,
        }
        if self.h_max is not None:
            out["max_h"] = float(np.max(self.h_max)) if self.h_max.size else None
        worst, _, _ = verdict(self.violations, self.violation_tolerance)
        out.update({"violations": dict(self.violations), "max_violation": self.max_violation,
                    "worst_constraint": worst, "violation_tolerance": self.violation_tolerance})
        return out

    def to_dict(self) -> dict:
        """The whole run as plain JSON types (arrays as lists)."""
        out = self.summary()
        out.update({"info": self.info, "t": self.t.tolist(), "x": self.x.tolist(), "u": self.u.tolist(),
                    "stage_cost": self.stage_cost.tolist(),
                    "records": {k: v.tolist() for k, v in self.records.as_dict().items()}})
        if self.h_max is not None:
            out["h_max"] = self.h_max.tolist()
        return out
