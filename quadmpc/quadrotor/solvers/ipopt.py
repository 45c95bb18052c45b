"""The paper's Table 1 baseline "Hamiltonian-based NMPC": the OCP solved to convergence by IPOPT.

Interpretation (docs/interpretations.md)
----------------------------------------
Ma et al. compare their improved C/GMRES with a "Hamiltonian-based NMPC"
that solves the optimal control problem exactly at every update. Here it is
the *same* discretised OCP as the C/GMRES controller — the condensed cost
``J(U; x0, t0, u_prev)`` of :meth:`quadmpc.quadrotor.ocp.Ocp.cost_expr` with the same
weights, control-increment smoothing ρ, control-cost mode, discretisation
(Euler or RK4), horizon N, shooting interval δ and reference — but with the
input box as **hard bounds** ``u_min ≤ u_i ≤ u_max`` (problem P1: barrier
weight ε = 0 in the cost, whatever ``ocp.barrier`` says). It is solved to
convergence by IPOPT through CasADi: the decision variable is
``U = [u_0; …; u_{N−1}]`` (3N,), the parameters are ``p = [x0; t0; u_prev]``
(10,), and the ``nlpsol`` is built once, at construction. Because J is the
condensed cost, its gradient is exactly the C/GMRES residual
``F(U, x0, t0, u_prev, ε = 0)``; this controller is therefore also the
optimality reference for C/GMRES.

A client of the engine's IPOPT
------------------------------
The IPOPT settings (tolerances, iteration limit, warm start, shift, control
period, name) are the engine's :class:`~quadmpc.engine.ipopt_settings.IpoptOcpSettings`,
held in :attr:`IpoptSettings.solver` and validated there; the ``nlpsol``
options, the accepted statuses and the number rule of the update time are the
engine's too (:mod:`quadmpc.engine.ipopt_settings`). What stays here is the
baseline's own NLP: the *condensed* single-shooting P1 in U alone (the engine's
:class:`~quadmpc.engine.ipopt.IpoptOcpSolver` is multiple shooting), whose
gradient is exactly the C/GMRES residual, and its KKT 2-norm record; both are
what the paper's Table 1 numbers were made with.

Warm start rule
---------------
The first update after :meth:`IpoptController.reset` (and the first after a
solver failure or a non-finite state) is a *cold* solve from the reference feed-forward
``ocp.feedforward(t)`` with IPOPT's default initialisation. Every later
update starts from the previous solution: when the control period Δt is an
integer multiple k·δ of the shooting interval (k ≥ 1, to 1e-9 relative) and
``shift`` is on, the solution is shifted by k stages
(``[u_k, …, u_{N−1}, u_{N−1}, …]``, the last input repeated) — with the
default Δt = δ, by one stage; otherwise it is reused unshifted. IPOPT's
result is projected into the original box (``honor_original_bounds``), and
the applied first input is clipped to it as well. With
``warm_start_duals`` the bound multipliers ``lam_x`` are shifted the same
way and passed as ``lam_x0`` to a second solver instance built with
``warm_start_init_point = yes``, small bound pushes (1e-9) and
``mu_init = warm_mu_init``, so that IPOPT does not push a warm iterate back
to the centre of the box.

Records
-------
``residual_norm`` is the KKT stationarity norm of P1 at the returned
solution, ``‖∇_U J(U*) + λ_x‖₂`` (N) with ``λ_x`` IPOPT's bound
multipliers (CasADi's sign convention: ``∇f + λ_x = 0`` at a KKT point),
evaluated by one CasADi call on the solver's outputs; when no bound is
active (λ_x = 0) it is exactly ``‖F(U*, x0, t0, u_prev, 0)‖``, the C/GMRES
residual. ``iterations`` is IPOPT's ``iter_count``; ``update_ns`` is the
Python wall time of the whole :meth:`IpoptController.step`
(``time.perf_counter_ns``); ``solver_ns`` is IPOPT's own wall time,
``stats()["t_wall_total"]`` (available in CasADi 3.8 with
``record_time = True``; the ``t_wall_nlp_*`` entries are the function
evaluations inside it; CasADi's own call overhead, a few tenths of a ms,
is in ``update_ns`` only; 0 when IPOPT did not run). A non-finite state or time gives the hover force
clipped to the box and fallback code 2; an IPOPT failure (status other than
``Solve_Succeeded`` / ``Solved_To_Acceptable_Level``, or a non-finite
solution) gives the previously applied input, clipped to the box, and
fallback code 3. The returned input is always finite and inside the box.
"""

from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np

from quadmpc.engine.interrupt import sigint_guard
from quadmpc.engine.ipopt_settings import SUCCESS_STATUSES, IpoptOcpSettings, nlpsol_options, time_or_nan
from quadmpc.engine.validation import Flag, InstanceOf, OneOf, Real, check_fields
from quadmpc.quadrotor.controller import (
    FALLBACK_DIVERGED,
    FALLBACK_NONE,
    FALLBACK_NONFINITE,
    Controller,
    validate_reset,
)
from quadmpc.quadrotor.ocp import Ocp

#: The engine's IPOPT settings the baseline holds by default: the engine's defaults but ``max_iter`` 200,
#: the limit the paper's Table 1 runs were made with (see :class:`IpoptSettings`).
TABLE1_SOLVER = IpoptOcpSettings(max_iter=200)
#: The fields of :class:`~quadmpc.engine.ipopt_settings.IpoptOcpSettings` the baseline uses (it is always
#: problem P1, hard bounds: ``bounds`` and ``eps`` are not among them).
SOLVER_FIELDS = ("dt", "tol", "acceptable_tol", "acceptable_iter", "max_iter", "warm_start", "warm_mu_init",
                 "shift", "print_level", "name")


def _solver_field(name: str) -> property:
    """Read access to the field ``name`` of the held engine settings (``IpoptSettings.<name>``)."""
    return property(lambda self: getattr(self.solver, name),
                    doc=f"``solver.{name}`` (:class:`~quadmpc.engine.ipopt_settings.IpoptOcpSettings`).")


@dataclasses.dataclass(frozen=True, init=False)
class IpoptSettings:
    """Settings of the IPOPT baseline (paper Table 1, "Hamiltonian-based NMPC").

    The IPOPT settings proper are the engine's, held in ``solver`` (an
    :class:`~quadmpc.engine.ipopt_settings.IpoptOcpSettings`, validated by it);
    they may also be given by name, ``IpoptSettings(ocp, max_iter=50)``, and
    are read back as ``settings.max_iter`` etc. Only what is the baseline's
    own is declared here: the OCP, the dual warm start and CasADi's JIT.

    Parameters
    ----------
    ocp : Ocp
        The OCP (cost, smoothing, weights, discretisation, horizon N, δ,
        reference, box); default ``Ocp()``. The barrier weight is 0: the box is a hard bound.
    solver : IpoptOcpSettings, optional
        The engine's IPOPT settings, with ``bounds = "hard"``; default
        :data:`TABLE1_SOLVER`. Their meaning here:

        * ``dt``: control period Δt in s, None (default) = ``ocp.step``
          (resolved at construction); range (0, 10];
        * ``tol`` (1e-10), ``acceptable_tol`` (1e-8), ``acceptable_iter`` (15),
          ``print_level`` (0, silent): IPOPT's options of those names;
        * ``max_iter``: IPOPT iterations per update, default **200** here
          (the engine's general default is 500). The decision: the paper's
          Table 1 runs were made with 200, and reaching the limit is a solver
          failure (fallback code 3) that is part of the recorded results; the
          condensed single-shooting P1 of the point mass converges in 5-30
          iterations, so 200 only bounds a failing solve. The engine keeps
          500 for multiple shooting of unstable models (the cart-pole);
        * ``warm_start``: start every update but the first from the previous
          solution (default True); False: always a cold start from ``ocp.feedforward(t)``;
        * ``warm_mu_init``: IPOPT ``mu_init`` of the warm solver, default 1e-6;
        * ``shift``: shift the warm start by Δt/δ stages when Δt is an
          integer multiple of δ (default True); otherwise reuse it unshifted;
        * ``name``: registry name reported in results, default ``"ipopt"``.
    warm_start_duals : bool
        With ``warm_start``, also pass the previous bound multipliers as
        ``lam_x0`` to a solver with ``warm_start_init_point = yes``
        (default True).
    jit : bool
        Let CasADi compile the NLP functions (f, ∇f, ∇²L) with the system C
        compiler (``jit = True``, ``compiler = "shell"``, ``-O2``), default
        False. Costs a few seconds at construction and saves the function
        evaluations inside IPOPT (about 0.2 ms of 2.5 ms per solve at N = 15).
    **solver_fields
        Fields of ``solver`` to change (those of :data:`SOLVER_FIELDS`).
    """

    ocp: Ocp
    solver: IpoptOcpSettings
    warm_start_duals: bool
    jit: bool

    def __init__(self, ocp: Ocp | None = None, solver: IpoptOcpSettings | None = None,
                 warm_start_duals: bool = True, jit: bool = False, **solver_fields):
        unknown = sorted(set(solver_fields) - set(SOLVER_FIELDS))
        if unknown:
            raise TypeError(f"IpoptSettings got unexpected keyword arguments {unknown}; "
                            f"the IPOPT settings it takes by name are {list(SOLVER_FIELDS)}")
        object.__setattr__(self, "ocp", Ocp() if ocp is None else ocp)
        object.__setattr__(self, "solver", TABLE1_SOLVER if solver is None else solver)
        object.__setattr__(self, "warm_start_duals", warm_start_duals)
        object.__setattr__(self, "jit", jit)
        check_fields(self, ocp=InstanceOf(Ocp), solver=InstanceOf(IpoptOcpSettings),
                     warm_start_duals=Flag(), jit=Flag())
        held = self.solver.replace(**solver_fields) if solver_fields else self.solver
        OneOf(("hard",)).check("IpoptSettings.solver.bounds", held.bounds)  # the baseline is P1
        if held.dt is None:  # the control period defaults to δ, fixed now (as a later replace(ocp=...) keeps it)
            held = held.replace(dt=Real(lo=0.0, hi=10.0, lo_open=True, unit="s").check("IpoptSettings.dt",
                                                                                     self.ocp.step))
        object.__setattr__(self, "solver", held)

    dt = _solver_field("dt")
    tol = _solver_field("tol")
    acceptable_tol = _solver_field("acceptable_tol")
    acceptable_iter = _solver_field("acceptable_iter")
    max_iter = _solver_field("max_iter")
    warm_start = _solver_field("warm_start")
    warm_mu_init = _solver_field("warm_mu_init")
    shift = _solver_field("shift")
    print_level = _solver_field("print_level")
    name = _solver_field("name")

    @property
    def shift_stages(self) -> int:
        """Stages the warm start is shifted by: Δt/δ if an integer ≥ 1 (and ``shift``), else 0."""
        if not self.shift:
            return 0
        ratio = self.dt / self.ocp.step
        k = round(ratio)
        return int(k) if k >= 1 and abs(ratio - k) <= 1e-9 * max(1.0, ratio) else 0

    def replace(self, **changes) -> "IpoptSettings":
        """A copy with some fields (or fields of ``solver``, by name) changed, validated again."""
        return dataclasses.replace(self, **changes)

    def ipopt_options(self, warm: bool) -> dict:
        """The ``nlpsol`` options of the cold (``warm=False``) or warm solver."""
        s = self.solver
        # Hard bounds (honor_original_bounds) and no inequality constraints, hence no slacks to push.
        opts = nlpsol_options(s.print_level, s.tol, s.acceptable_tol, s.acceptable_iter, s.max_iter, warm=warm,
                              warm_mu_init=s.warm_mu_init, interior=False, warm_slacks=False)
        if self.jit:
            opts.update({"jit": True, "compiler": "shell", "jit_temp_suffix": True,
                         "jit_options": {"flags": ["-O2"], "verbose": False}})
        return opts


class IpoptController(Controller):
    """IPOPT-solved NMPC (the paper's "Hamiltonian-based NMPC") through the controller interface.

    Parameters
    ----------
    settings : IpoptSettings, optional
        Everything; validated at construction. Default ``IpoptSettings()``.
    """

    def __init__(self, settings: IpoptSettings | None = None):
        super().__init__()
        self.settings = settings if settings is not None else IpoptSettings()
        if not isinstance(self.settings, IpoptSettings):
            raise ValueError("settings must be an IpoptSettings")
        s = self.settings
        ocp = s.ocp
        self.name = s.name
        self._N = ocp.horizon
        self._nu = ocp.nu
        self._configure(self.settings.dt, ocp.u_min, ocp.u_max, ocp.params.hover_force)
        self._lbx = ca.DM(np.tile(self._u_min, self._N))
        self._ubx = ca.DM(np.tile(self._u_max, self._N))
        self._k_shift = s.shift_stages

        # P1: no barrier in the cost (ε = 0; barrier=False also keeps 0·ln(0) out of
        # the derivatives at an active bound); the box is a hard bound of the NLP.
        p1 = ocp.replace(barrier=False)
        U, x0, t0, up, _ = p1.symbols()
        p = ca.vertcat(x0, t0, up)
        J = p1.cost_expr(U, x0, t0, up, 0.0)
        nlp = {"x": U, "p": p, "f": J}
        self._cold = ca.nlpsol("solver", "ipopt", nlp, s.ipopt_options(warm=False))
        self._warm = (ca.nlpsol("solver_warm", "ipopt", nlp, s.ipopt_options(warm=True))
                      if s.warm_start and s.warm_start_duals else self._cold)
        lam = ca.SX.sym("lam_x", self._nu)
        self._kkt = ca.Function("kkt", [U, p, lam], [ca.norm_2(ca.gradient(J, U) + lam)],
                                ["U", "p", "lam_x"], ["kkt"])

        self._U = np.zeros(self._nu)
        self._lam = np.zeros(self._nu)
        self._u_prev = self._hover.copy()
        self._have_solution = False
        self._ready = False
        self.last_status = ""

    # ------------------------------------------------------------ interface
    @property
    def horizon(self) -> int:
        """N."""
        return self._N

    @property
    def last_solution(self) -> np.ndarray:
        """The last IPOPT solution U* (3N,), N (a copy; the feed-forward guess before the first solve)."""
        return self._U.copy()

    @property
    def last_multipliers(self) -> np.ndarray:
        """Bound multipliers λ_x (3N,) of the last solution (CasADi sign: ∇J + λ_x = 0), a copy."""
        return self._lam.copy()

    def describe(self) -> dict:
        s = self.settings
        return {
            "controller": self.name,
            "solver": "ipopt",
            "N": s.ocp.horizon,
            "step": s.ocp.step,
            "dt": s.dt,
            "tol": s.tol,
            "acceptable_tol": s.acceptable_tol,
            "acceptable_iter": s.acceptable_iter,
            "max_iter": s.max_iter,
            "warm_start": s.warm_start,
            "warm_start_duals": s.warm_start_duals,
            "warm_mu_init": s.warm_mu_init,
            "shift_stages": self._k_shift,
            "jit": s.jit,
            "bounds": "hard",
            "rho": s.ocp.rho,
            **s.ocp.vehicle_settings(),
            "discretization": s.ocp.discretization,
            "control_cost": s.ocp.control_cost,
            "u_min": list(s.ocp.u_min),
            "u_max": list(s.ocp.u_max),
            "residual_norm": "KKT stationarity ||grad J(U*) + lam_x||_2",
            "solver_ns": "ipopt stats t_wall_total",
        }

    def reset(self, t0: float, x0) -> None:
        """Prepare a run at ``t0`` (s) from ``x0`` (6,): guess ``ocp.feedforward(t0)``, u_prev = hover."""
        t0, _ = validate_reset(t0, x0)
        self._records.clear()
        self._U = self.settings.ocp.feedforward(float(t0))
        self._lam = np.zeros(self._nu)
        self._u_prev = self._hover.copy()
        self._have_solution = False
        self.last_status = ""
        self._ready = True

    def step(self, t: float, x) -> np.ndarray:
        """Solve P1 at ``(t, x)`` and return the first input (3,), N, clipped to the box."""
        if not self._ready:
            raise RuntimeError("call reset(t0, x0) before step()")
        t_start = time.perf_counter_ns()
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (6,) or not np.all(np.isfinite(x)) or not math.isfinite(time_or_nan(t)):
            u = self._hover.copy()
            self._u_prev = u.copy()
            self._have_solution = False  # the next solve is cold
            self.last_status = "non-finite state"
            self._records.append(time_or_nan(t), math.nan, 0, FALLBACK_NONFINITE,
                                 self._N, time.perf_counter_ns() - t_start, 0)
            return u

        warm = self._have_solution and self.settings.warm_start
        if warm:
            U0, lam0 = self._shifted(self._U), self._shifted(self._lam)
            solver = self._warm
        else:
            U0, lam0 = self.settings.ocp.feedforward(float(t)), np.zeros(self._nu)
            solver = self._cold
        # Plain lists: CasADi converts them faster than numpy arrays or ca.DM(array).
        p = [*x.tolist(), float(t), *self._u_prev.tolist()]
        ok = True
        try:
            # CasADi swallows a Ctrl-C during the solve; the guard re-raises it here.
            with sigint_guard():
                sol = solver(x0=U0.tolist(), p=p, lbx=self._lbx, ubx=self._ubx, lam_x0=lam0.tolist())
            stats = solver.stats()
        except RuntimeError as exc:  # CasADi raises only on internal errors (error_on_fail is False)
            sol, stats, ok = None, {"return_status": f"exception: {exc}"}, False
        status = str(stats.get("return_status", ""))
        iters = int(stats.get("iter_count", 0))
        solver_ns = int(round(float(stats.get("t_wall_total", 0.0)) * 1e9))
        residual = math.nan
        if ok and status in SUCCESS_STATUSES:
            U = np.array(sol["x"].elements())
            lam = np.array(sol["lam_x"].elements())
            ok = bool(np.all(np.isfinite(U)) and np.all(np.isfinite(lam)))
            if ok:
                residual = float(self._kkt(sol["x"], p, sol["lam_x"]))
        else:
            ok = False
        if ok:
            self._U = U
            self._lam = lam
            self._have_solution = True
            u = np.clip(U[:3], self._u_min, self._u_max)
            fallback = FALLBACK_NONE
        else:
            u = np.clip(self._u_prev, self._u_min, self._u_max)
            self._have_solution = False  # restart cold at the next update
            fallback = FALLBACK_DIVERGED
        self._u_prev = u.copy()
        self.last_status = status
        update_ns = time.perf_counter_ns() - t_start
        # IPOPT's t_wall_total comes from CasADi's own clock, not perf_counter: on a
        # loaded machine it was seen to exceed the enclosing update by a few µs. The
        # solver's share of an update cannot exceed the update, so bound it.
        self._records.append(float(t), residual, iters, fallback, self._N,
                             update_ns, min(solver_ns, update_ns))
        return u

    # ------------------------------------------------------------ pieces
    def _shifted(self, V: np.ndarray) -> np.ndarray:
        """V (3N,) shifted by the warm-start rule (last stage repeated)."""
        k = min(self._k_shift, self._N - 1)
        if k == 0:
            return V.copy()
        return np.concatenate((V[3 * k:], np.tile(V[-3:], k)))
