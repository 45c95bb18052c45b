"""What every example shares: the closed-loop run of an engine OCP on an RK4 plant, and its result.

An example is an :class:`~quadmpc.engine.description.OcpDescription` plus a
:class:`ClosedLoopProblem`: the plant (the same continuous dynamics
integrated by classic RK4 with ``substeps`` steps per control period), the
initial state, the run length, how the per-stage parameters are sampled and
the global parameters. :func:`run_closed_loop` flies it with any controller
that has the engine's calls (``reset(t0, x0, p_stage, p_global, U0=None,
u_prev=None)``, ``update(t, x, p_stage, p_global) -> step with .u and
.fallback``): the C/GMRES engine or :class:`quadmpc.engine.ipopt.IpoptOcpController`.

Closed-loop cost (the comparison metric of the examples): the stage
cost ``L(x_k, u_k, ps(t_k), pg)`` of the description (no barrier, no
smoothing term) at the controller instants t_k, times the control period Δt,
summed over the run.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import time
from typing import Any, Callable

import casadi as ca
import numpy as np

from quadmpc.engine.closed_loop_result import INPUT_TIMINGS, ClosedLoopSettings, ExampleResult
from quadmpc.engine.description import OcpDescription
from quadmpc.engine.interrupt import interrupt_probe, raise_if_interrupted
from quadmpc.engine.progress import Heartbeat
from quadmpc.engine.clock import UpdateClock
from quadmpc.engine.recording import RecordBuffer
from quadmpc.engine.records import ExitStatus, UpdateRecords
from quadmpc.engine.validation import check_start_time
from quadmpc.engine.violations import ViolationTracker, bound_names

__all__ = ["SOLVERS", "INPUT_TIMINGS", "ClosedLoopProblem", "ClosedLoopSettings", "ExampleResult", "run_closed_loop",
           "closed_loop_cost_function", "make_controller", "simulate", "EngineController", "EngineStep",
           "settings_dict"]

#: Solvers an example can be flown with: the C/GMRES engine (fused native update, or its numpy twin) and
#: IPOPT on the same OCP, solved to convergence at every update.
SOLVERS = ("cgmres", "cgmres-python", "ipopt")
#: What ``quadmpc example NAME`` flies by default: the fused engine and its optimality reference.
DEFAULT_SOLVERS = ("cgmres", "ipopt")
#: A run is stopped as diverged when a state exceeds this magnitude (units of the state).
DIVERGENCE_LIMIT = 1e6
@dataclasses.dataclass(frozen=True, eq=False)
class ClosedLoopProblem:
    """A closed-loop run of an example OCP (no solver in it).

    Parameters
    ----------
    description : OcpDescription
        The OCP the controller solves.
    x0 : tuple of nx float
        Initial plant state.
    duration : float
        Run length in s, > 0; the run has ``round(duration / dt)`` control periods.
    dt : float
        Control period Δt in s, > 0 (the plant is held at the input over it).
    stage_parameters : callable
        ``stage_parameters(times) -> (len(times), n_ps)`` array: the per-stage
        parameters at the given times (s); for an OCP without any, return an
        ``(len(times), 0)`` array.
    p_global : tuple of n_pg float
        Global parameters, held for the run.
    substeps : int
        RK4 steps of the plant per control period, default 10, ≥ 1.
    u_prev : tuple of nu float or None
        u_{−1} at the start (the smoothing term's first reference), default None
        = the controller's own default.
    """

    description: OcpDescription
    x0: tuple
    duration: float
    dt: float
    stage_parameters: Callable[[np.ndarray], np.ndarray]
    p_global: tuple = ()
    substeps: int = 10
    u_prev: tuple | None = None

    def __post_init__(self):
        d = self.description
        if not isinstance(d, OcpDescription):
            raise ValueError("ClosedLoopProblem.description must be an OcpDescription")
        x0 = np.asarray(self.x0, dtype=float).reshape(-1)
        if x0.shape != (d.nx,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"ClosedLoopProblem.x0 must be nx = {d.nx} finite numbers, got {self.x0!r}")
        object.__setattr__(self, "x0", tuple(float(v) for v in x0))
        pg = np.asarray(self.p_global, dtype=float).reshape(-1)
        if pg.shape != (d.n_pg,) or not np.all(np.isfinite(pg)):
            raise ValueError(f"ClosedLoopProblem.p_global must be n_pg = {d.n_pg} finite numbers, got {self.p_global!r}")
        # The description's derived entries (e.g. 1/m) follow the others, as in the engine.
        object.__setattr__(self, "p_global", tuple(float(v) for v in d.complete_globals(pg)))
        for name in ("duration", "dt"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"ClosedLoopProblem.{name} must be a finite number > 0 s, got {v!r}")
            object.__setattr__(self, name, float(v))
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or not 1 <= self.substeps <= 10000:
            raise ValueError(f"ClosedLoopProblem.substeps must be an integer in [1, 10000], got {self.substeps!r}")
        if self.u_prev is not None:
            up = np.asarray(self.u_prev, dtype=float).reshape(-1)
            if up.shape != (d.nu,) or not np.all(np.isfinite(up)):
                raise ValueError(f"ClosedLoopProblem.u_prev must be nu = {d.nu} finite numbers, got {self.u_prev!r}")
            object.__setattr__(self, "u_prev", tuple(float(v) for v in up))
        if not callable(self.stage_parameters):
            raise ValueError("ClosedLoopProblem.stage_parameters must be callable: times (n,) -> (n, n_ps)")

    @property
    def steps(self) -> int:
        """Number of control periods of the run."""
        return max(1, int(round(self.duration / self.dt)))

    def parameters_at(self, times) -> np.ndarray:
        """Stage rows at ``times`` (n,) s, (n, n_ps): ``stage_parameters(times)``, checked to be
        (n, p_stage's size) and finite, then the times themselves when the description has a time symbol."""
        times = np.asarray(times, dtype=float).reshape(-1)
        P = np.asarray(self.stage_parameters(times), dtype=float)
        n_ps = self.description.p_stage.numel()
        if n_ps == 0 and P.size == 0:
            P = np.zeros((times.size, 0))
        if P.shape != (times.size, n_ps) or not np.all(np.isfinite(P)):
            raise ValueError(f"stage_parameters must return a finite ({times.size}, {n_ps}) array, got {P.shape}")
        if self.description.time_index is not None:
            P = np.column_stack([P, times])
        return P


def closed_loop_cost_function(description: OcpDescription) -> ca.Function:
    """``L(x, u, p_stage, p_global)`` of the description, the closed-loop cost's integrand."""
    d = description
    return ca.Function("L", [d.x, d.u, d.stage_symbols, d.p_global], [d.stage_cost])


def _rk4(f: ca.Function, x: np.ndarray, u: np.ndarray, ps: np.ndarray, pg: np.ndarray, h: float,
         time_index: int | None = None, t: float = 0.0) -> np.ndarray:
    """One classic RK4 step; with ``time_index`` the stage row's time entry follows the step (t, t + h/2, t + h)."""
    if time_index is None:
        k1 = np.asarray(f(x, u, ps, pg)).reshape(-1)
        k2 = np.asarray(f(x + 0.5 * h * k1, u, ps, pg)).reshape(-1)
        k3 = np.asarray(f(x + 0.5 * h * k2, u, ps, pg)).reshape(-1)
        k4 = np.asarray(f(x + h * k3, u, ps, pg)).reshape(-1)
        return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    p0, pm, p1 = (np.array(ps, dtype=float) for _ in range(3))
    p0[time_index], pm[time_index], p1[time_index] = t, t + 0.5 * h, t + h
    k1 = np.asarray(f(x, u, p0, pg)).reshape(-1)
    k2 = np.asarray(f(x + 0.5 * h * k1, u, pm, pg)).reshape(-1)
    k3 = np.asarray(f(x + 0.5 * h * k2, u, pm, pg)).reshape(-1)
    k4 = np.asarray(f(x + h * k3, u, p1, pg)).reshape(-1)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _checked_input(u, nu: int, what: str) -> np.ndarray:
    uk = np.asarray(u, dtype=float).reshape(-1)
    if uk.shape != (nu,) or not np.all(np.isfinite(uk)):
        raise RuntimeError(f"the controller returned a non-finite or mis-sized {what} {uk.tolist()}")
    return uk


def run_closed_loop(problem: ClosedLoopProblem, controller: Any, example: str, solver: str,
                    info: dict | None = None, settings: ClosedLoopSettings | None = None) -> ExampleResult:
    """Fly ``problem`` with ``controller`` (engine calls, see the module docstring).

    The plant integrates the description's own ``f`` (with the run's global
    parameters, the per-stage parameters held at their value at t_k; a
    description's time symbol follows the substep) by RK4,
    ``problem.substeps`` steps per period. The per-stage parameters handed to
    the controller at t_k are sampled at its stage times
    ``t_k + i δ(t_k)``, i = 0 … N.

    Parameters
    ----------
    settings : ClosedLoopSettings, optional
        The violation tolerance, the applied-input timing and the reset's
        Newton initialisation; default ``ClosedLoopSettings()``.

    Returns
    -------
    ExampleResult
        Status ``ok``, ``constraint_violated`` (the run reached its end, but a
        constraint was exceeded by more than ``settings.violation_tolerance``;
        the message names it and when), ``diverged`` (a state beyond
        :data:`DIVERGENCE_LIMIT`), ``non_finite_state`` or ``controller_error``
        (the controller raised; the message says what). The largest violation
        of every constraint is in ``violations`` whatever the status.
    """
    cl = settings if settings is not None else ClosedLoopSettings()
    if not isinstance(cl, ClosedLoopSettings):
        raise ValueError(f"settings must be a ClosedLoopSettings, got {type(cl).__name__}")
    d = problem.description
    pg = np.asarray(problem.p_global, dtype=float)
    f = ca.Function("f", [d.x, d.u, d.stage_symbols, d.p_global], [d.f])
    Lf = closed_loop_cost_function(d)
    hf = ca.Function("h", [d.x, d.u, d.stage_symbols, d.p_global], [d.h]) if d.h is not None else None
    ti = d.time_index
    N, K, dt = d.horizon, problem.steps, problem.dt
    t = np.zeros(K + 1)
    x = np.zeros((K + 1, d.nx))
    u = np.zeros((K, d.nu))
    stage = np.zeros(K)
    h_max = np.zeros(K) if hf is not None else None
    x[0] = problem.x0
    bounds = tuple(zip(d.u_min, d.u_max))
    b_names = bound_names(d.u_min, d.u_max)
    h_names = tuple(f"h[{k}]" for k in range(d.nh))
    tracker = ViolationTracker(b_names + h_names)
    status, message = ExitStatus.OK, ""
    wall0 = time.perf_counter()

    def stage_params(tk: float) -> np.ndarray:
        delta = d.delta(tk)
        return problem.parameters_at(np.array([tk + i * delta for i in range(N + 1)]))

    wants_rate = "p_stage_rate" in inspect.signature(controller.update).parameters

    def stage_rate(tk: float) -> np.ndarray:
        # d/dt of the samples at t + iδ(t) (δ fixed or growing), central difference over 1e-6 s.
        h = 1e-6
        return (stage_params(tk + h) - stage_params(max(tk - h, 0.0))) / (tk + h - max(tk - h, 0.0))

    def note_input(uk: np.ndarray, tk: float) -> None:
        vals = []
        for j, (lo, hi) in enumerate(bounds):
            if math.isfinite(lo):
                vals.append(lo - uk[j])
            if math.isfinite(hi):
                vals.append(uk[j] - hi)
        tracker.add_many(b_names, vals, tk)

    def h_rows(xs: np.ndarray, uk: np.ndarray, ps: np.ndarray, ts: float) -> np.ndarray:
        if ti is not None:
            ps = np.array(ps, dtype=float)
            ps[ti] = ts
        hv = np.asarray(hf(xs, uk, ps, pg), dtype=float).reshape(-1)
        tracker.add_many(h_names, hv, ts)
        return hv

    h0 = np.zeros(0)
    before = cl.input_timing == "before_update"
    u_prev = None if problem.u_prev is None else np.asarray(problem.u_prev)
    k_done = 0
    interrupted = interrupt_probe()  # once per step: one attribute read (sim.simulate does the same)
    # A long run says how far it is, a line a second after its first (a short one says nothing).
    beat = Heartbeat(f"flying example {example} with {solver}, {K:,} steps")
    try:
        takes_newton = "newton" in inspect.signature(controller.reset).parameters
        reset_kw = {} if cl.reset_newton or not takes_newton else {"newton": False}
        controller.reset(0.0, x[0], stage_params(0.0), pg, u_prev=u_prev, **reset_kw)
        pending = None
        if before and callable(getattr(controller, "initial_input", None)):
            pending = _checked_input(controller.initial_input(), d.nu, "initial input")
        for k in range(K):
            if interrupted():
                raise KeyboardInterrupt("interrupted")  # a Ctrl-C that CasADi swallowed in the previous step
            beat(k, K)  # a clock read: nothing beside an update that takes milliseconds
            tk = k * dt
            t[k] = tk
            P = stage_params(tk)
            if wants_rate:
                step = controller.update(tk, x[k], P, pg, p_stage_rate=stage_rate(tk))
            else:
                step = controller.update(tk, x[k], P, pg)
            un = _checked_input(step.u, d.nu, "input")
            if before:
                uk, pending = (un if pending is None else pending), un
            else:
                uk = un
            u[k] = uk
            note_input(uk, tk)
            stage[k] = dt * float(Lf(x[k], uk, P[0], pg))
            xs, hs = x[k].copy(), dt / problem.substeps
            hk = -math.inf
            if hf is not None and k == 0:
                h0 = h_rows(xs, uk, P[0], tk)  # the initial state: infeasible there is a violation at t_0
            for i in range(problem.substeps):
                xs = _rk4(f, xs, uk, P[0], pg, hs, ti, tk + i * hs)
                if hf is not None:
                    hk = max(hk, float(np.max(h_rows(xs, uk, P[0], tk + (i + 1) * hs))))
            if h_max is not None:
                h_max[k] = hk
            x[k + 1] = xs
            t[k + 1] = (k + 1) * dt
            k_done = k + 1
            if not np.all(np.isfinite(xs)):
                status, message = ExitStatus.NON_FINITE_STATE, f"non-finite plant state at t = {t[k + 1]:.3f} s"
                break
            if np.max(np.abs(xs)) > DIVERGENCE_LIMIT:
                status, message = ExitStatus.DIVERGED, f"a state exceeded {DIVERGENCE_LIMIT:g} at t = {t[k + 1]:.3f} s"
                break
    except (RuntimeError, ValueError, ArithmeticError) as exc:
        raise_if_interrupted()  # CasADi may turn a Ctrl-C into a RuntimeError: not a controller error
        status, message = ExitStatus.CONTROLLER_ERROR, f"{type(exc).__name__}: {exc}"
    raise_if_interrupted()
    violated = tracker.message(cl.violation_tolerance)
    infeasible = [f"{name} = {v:.4g}" for name, v in zip(h_names, h0) if v > cl.violation_tolerance]
    if infeasible:
        violated += f"; infeasible at the initial state: {', '.join(infeasible)} > 0"
    if violated:
        if status is ExitStatus.OK:
            status, message = ExitStatus.CONSTRAINT_VIOLATED, violated
        else:
            message = f"{message}; {violated}"
    wall = time.perf_counter() - wall0
    n = k_done
    return ExampleResult(
        example=example, solver=solver, t=t[: n + 1], x=x[: n + 1], u=u[:n], stage_cost=stage[:n],
        cost=float(np.sum(stage[:n])), h_max=None if h_max is None else h_max[:n], records=controller.records(),
        status=status, message=message, info=dict(info or {}), wall_s=wall, violations=dict(tracker.worst),
        violation_tolerance=cl.violation_tolerance,
    )


class EngineController:
    """The C/GMRES engine (:class:`quadmpc.engine.solver.Engine`) behind the examples' controller calls.

    ``reset`` runs the engine's Newton initialisation along the ε sequence;
    ``update`` copies the parameters into the engine's buffers and makes one
    fused native update (or, with ``python=True``, one update of the numpy
    twin). Every update leaves a record (‖F‖, GMRES iterations, fallback code,
    N, update wall time, time inside the kernel).

    Parameters
    ----------
    description : OcpDescription
        The OCP.
    settings : EngineSettings
        The engine's runtime settings (``dt`` is the control period).
    library : NativeLibrary, optional
        The compiled engine of ``description`` (default built or reused from the cache).
    python : bool
        Use the numpy twin instead of the fused native update, default False.
    """

    name = "cgmres"

    def __init__(self, description: OcpDescription, settings, library=None, python: bool = False):
        from quadmpc.engine.solver import Engine

        self.engine = Engine(description, settings, library=library)
        self.description = description
        self.settings = self.engine.settings
        self.python = bool(python)
        self._oi = self.engine.oi
        self._records = RecordBuffer()
        self._clock = UpdateClock(f"{type(self).__name__}.update")
        self.reset_info = None

    def describe(self) -> dict:
        """JSON-serialisable description of the solver and its settings."""
        s = self.settings
        return {"controller": self.name, "solver": "cgmres", "path": "python" if self.python else "fused",
                "N": self.engine.N, "dt": self.engine.dt, "zeta": self.engine.zeta,
                **{f.name: getattr(s, f.name) for f in dataclasses.fields(s) if f.name not in ("dt", "zeta")}}

    def reset(self, t0: float, x0, p_stage, p_global, U0=None, u_prev=None, newton: bool = True) -> None:
        """Newton along the ε sequence at (t0, x0), or with ``newton=False`` the guess as it is (see
        :meth:`Engine.reset`); clears the records."""
        t0 = check_start_time(t0)  # before U0: a swapped call names t0
        U0 = None if U0 is None else np.asarray(U0, dtype=float).reshape(-1)
        self.reset_info = self.engine.reset(t0, x0, p_stage, p_global, U0=U0, u_prev=u_prev, newton=newton)
        self._records.clear()
        self._clock.start(t0, self.engine.dt)

    def initial_input(self) -> np.ndarray:
        """The first input of the plan the reset made, clipped into the box (nu,), for a run that applies
        an update's input one period late (:attr:`ClosedLoopSettings.input_timing`)."""
        e = self.engine
        return np.clip(e.U[: e.nu], e._lo, e._hi)

    def update(self, t: float, x, p_stage, p_global, p_stage_rate=None):
        """One update at (t, x); a step with ``u`` (nu,), ``fallback``, ``residual_norm``, ``iterations``.

        ``p_stage_rate`` (N + 1, n_ps): time rates of the stage parameters, used by the engine's predictor
        (``EngineSettings.predictor``); default None leaves the previous rates (zeros after construction).
        ``t`` must lie on the grid ``t0 + k·dt``, not before the last update's
        (:class:`~quadmpc.engine.clock.UpdateClock`: a ValueError otherwise).
        """
        self._clock.check(t)
        t_start = time.perf_counter_ns()
        e, oi = self.engine, self._oi
        n = e.N + 1
        # The engine's buffers are written in place (shape-checked here, cheaper than Engine.set_parameters).
        for name, val, buf in (("p_stage", p_stage, e.p_stage), ("p_stage_rate", p_stage_rate, e.p_stage_rate)):
            if val is not None:
                if np.shape(val) != (n, buf.shape[1]):
                    raise ValueError(f"{name} must have shape (N+1, n_ps) = ({n}, {buf.shape[1]}), got {np.shape(val)}")
                buf[:n] = val
        if np.shape(p_global) != e.p_global.shape:
            raise ValueError(f"p_global must have n_pg = {e.p_global.size} entries, got shape {np.shape(p_global)}")
        e.p_global[:] = p_global
        out = e.update_python(t, x) if self.python else e.update(t, x)
        u = out[e._u_slice].copy()  # the input; the fb multipliers follow it in the engine's output
        update_ns = time.perf_counter_ns() - t_start
        kernel_ns = update_ns if self.python else int(out[oi["kernel_ns"]])
        step = EngineStep(u=u, fallback=int(out[oi["fallback"]]), residual_norm=float(out[oi["residual_norm"]]),
                          iterations=int(out[oi["iterations"]]), update_ns=update_ns, solver_ns=kernel_ns)
        self._records.append(float(t), step.residual_norm, step.iterations, step.fallback, e.N, update_ns, kernel_ns)
        return step

    def records(self) -> UpdateRecords:
        """Per-update records since the last ``reset``."""
        return self._records.freeze()


@dataclasses.dataclass(frozen=True)
class EngineStep:
    """One update of :class:`EngineController`: input (nu,), fallback code, ‖F‖, GMRES iterations, ns timings."""

    u: np.ndarray
    fallback: int
    residual_norm: float
    iterations: int
    update_ns: int
    solver_ns: int


def make_controller(problem: ClosedLoopProblem, solver: str, ipopt=None, engine=None, library=None):
    """The controller of ``solver`` for ``problem`` (its description, at its control period).

    Parameters
    ----------
    problem : ClosedLoopProblem
        The run.
    solver : str
        One of :data:`SOLVERS`: ``cgmres`` (the engine, fused native update), ``cgmres-python`` (its numpy
        twin) or ``ipopt``.
    ipopt : IpoptOcpSettings, optional
        IPOPT settings (default hard bounds and the tolerances of :class:`IpoptOcpSettings`).
    engine : EngineSettings, optional
        Engine settings (default ``EngineSettings()``).
    library : NativeLibrary, optional
        A compiled engine of the description to reuse.

    In both cases ``dt`` is set to the run's control period.
    """
    from quadmpc.engine.ipopt import IpoptOcpController
    from quadmpc.engine.ipopt_settings import IpoptOcpSettings
    from quadmpc.engine.settings import EngineSettings

    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if solver == "ipopt":
        settings = (ipopt if ipopt is not None else IpoptOcpSettings()).replace(dt=problem.dt)
        return IpoptOcpController(problem.description, settings)
    settings = (engine if engine is not None else EngineSettings()).replace(dt=problem.dt)
    ctl = EngineController(problem.description, settings, library=library, python=solver == "cgmres-python")
    ctl.name = solver
    return ctl


def simulate(module, settings=None, solver: str = "cgmres", ipopt=None, engine=None, library=None,
             closed_loop: ClosedLoopSettings | None = None) -> ExampleResult:
    """Fly an example module (see :mod:`quadmpc.examples`) with ``solver``; its :class:`ExampleResult`.

    ``engine`` defaults to the module's ``engine_settings(settings)`` when it has one, ``closed_loop`` to
    its ``closed_loop_settings(settings)`` (else ``ClosedLoopSettings()``). ``info`` records the
    example's settings, the solver's description, N, δ, Δt and the violation tolerance.
    """
    s = settings if settings is not None else module.default_settings()
    pr = module.problem(s)
    if engine is None and hasattr(module, "engine_settings"):
        engine = module.engine_settings(s)
    if closed_loop is None:
        closed_loop = (module.closed_loop_settings(s) if hasattr(module, "closed_loop_settings")
                       else ClosedLoopSettings())
    ctl = make_controller(pr, solver, ipopt=ipopt, engine=engine, library=library)
    d = pr.description
    info = {"example": module.NAME, "settings": settings_dict(s), "solver": ctl.describe(), "N": d.horizon,
            "step": d.step, "dt": pr.dt, "duration": pr.duration, "discretization": d.discretization,
            "nx": d.nx, "nu": d.nu, "nh": d.nh, "violation_tolerance": closed_loop.violation_tolerance,
            "input_timing": closed_loop.input_timing}
    return run_closed_loop(pr, ctl, module.NAME, solver, info=info, settings=closed_loop)


def settings_dict(settings) -> dict:
    """A settings dataclass as plain JSON types (nested dataclasses and references by their fields/key)."""
    out = {}
    for f in dataclasses.fields(settings):
        v = getattr(settings, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = v.key() if hasattr(v, "key") else {g.name: getattr(v, g.name) for g in dataclasses.fields(v)}
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out
