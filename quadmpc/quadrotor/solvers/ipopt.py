"""The paper's Table 1 baseline "Hamiltonian-based NMPC": the OCP solved to convergence by IPOPT.

Interpretation (SPEC §7)
------------------------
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

from quadmpc.quadrotor.controller import (
    FALLBACK_DIVERGED,
    FALLBACK_NONE,
    FALLBACK_NONFINITE,
    Controller,
    validate_state,
)
from quadmpc.engine.ipopt import nlpsol_options
from quadmpc.engine.interrupt import sigint_guard
from quadmpc.quadrotor.ocp import Ocp

#: IPOPT return statuses accepted as a solution.
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


@dataclasses.dataclass(frozen=True)
class IpoptSettings:
    """Settings of the IPOPT baseline (SPEC §7, "Hamiltonian-based NMPC").

    Parameters
    ----------
    ocp : Ocp
        The OCP (cost, smoothing, weights, discretisation, horizon N, δ,
        reference, box). The barrier weight is 0: the box is a hard bound.
    dt : float or None
        Control period Δt in s; default None = ``ocp.step`` (0.1 s); range (0, 10].
    tol : float
        IPOPT ``tol``, the desired (scaled) overall NLP error, default 1e-10;
        range [1e-14, 1e-2].
    acceptable_tol : float
        IPOPT ``acceptable_tol``: a point is "acceptable" below it, default
        1e-8; range [tol, 1].
    acceptable_iter : int
        IPOPT ``acceptable_iter``: consecutive acceptable iterates before
        stopping with ``Solved_To_Acceptable_Level``, default 15 (IPOPT's
        default); range [0, 1000] (0 disables the acceptable exit).
    max_iter : int
        IPOPT ``max_iter`` per update, default 200; range [1, 10000].
        Reaching it is a solver failure (fallback code 3).
    warm_start : bool
        Start every update but the first from the previous solution
        (default True); False: always a cold start from ``ocp.feedforward(t)``.
    warm_start_duals : bool
        With ``warm_start``, also pass the previous bound multipliers as
        ``lam_x0`` to a solver with ``warm_start_init_point = yes``
        (default True).
    warm_mu_init : float
        IPOPT ``mu_init`` of the warm solver (initial barrier parameter),
        default 1e-6; range [1e-12, 1] (IPOPT's cold default is 0.1).
    shift : bool
        Shift the warm start by Δt/δ stages when Δt is an integer multiple of
        δ (default True); otherwise, or when False, reuse it unshifted.
    print_level : int
        IPOPT ``print_level``, default 0 (silent); range [0, 12].
    jit : bool
        Let CasADi compile the NLP functions (f, ∇f, ∇²L) with the system C
        compiler (``jit = True``, ``compiler = "shell"``, ``-O2``), default
        False. Costs a few seconds at construction and saves the function
        evaluations inside IPOPT (about 0.2 ms of 2.5 ms per solve at N = 15).
    name : str
        Registry name reported in results, default ``"ipopt"``.
    """

    ocp: Ocp = dataclasses.field(default_factory=Ocp)
    dt: float | None = None
    tol: float = 1e-10
    acceptable_tol: float = 1e-8
    acceptable_iter: int = 15
    max_iter: int = 200
    warm_start: bool = True
    warm_start_duals: bool = True
    warm_mu_init: float = 1e-6
    shift: bool = True
    print_level: int = 0
    jit: bool = False
    name: str = "ipopt"

    def __post_init__(self):
        if not isinstance(self.ocp, Ocp):
            raise ValueError("IpoptSettings.ocp must be an Ocp")
        dt = self.ocp.step if self.dt is None else self.dt
        if not (_is_number(dt) and math.isfinite(dt) and 0 < dt <= 10):
            raise ValueError(f"IpoptSettings.dt must be in (0, 10] s, got {self.dt!r}")
        object.__setattr__(self, "dt", float(dt))
        if not (_is_number(self.tol) and 1e-14 <= self.tol <= 1e-2):
            raise ValueError(f"IpoptSettings.tol must be in [1e-14, 1e-2], got {self.tol!r}")
        object.__setattr__(self, "tol", float(self.tol))
        if not (_is_number(self.acceptable_tol) and self.tol <= self.acceptable_tol <= 1.0):
            raise ValueError(f"IpoptSettings.acceptable_tol must be in [tol, 1] = [{self.tol:g}, 1], "
                             f"got {self.acceptable_tol!r}")
        object.__setattr__(self, "acceptable_tol", float(self.acceptable_tol))
        if not (_is_int(self.acceptable_iter) and 0 <= self.acceptable_iter <= 1000):
            raise ValueError(f"IpoptSettings.acceptable_iter must be an integer in [0, 1000], "
                             f"got {self.acceptable_iter!r}")
        if not (_is_int(self.max_iter) and 1 <= self.max_iter <= 10000):
            raise ValueError(f"IpoptSettings.max_iter must be an integer in [1, 10000], got {self.max_iter!r}")
        for name in ("warm_start", "warm_start_duals", "shift", "jit"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"IpoptSettings.{name} must be a bool, got {getattr(self, name)!r}")
            object.__setattr__(self, name, bool(getattr(self, name)))
        if not (_is_number(self.warm_mu_init) and 1e-12 <= self.warm_mu_init <= 1.0):
            raise ValueError(f"IpoptSettings.warm_mu_init must be in [1e-12, 1], got {self.warm_mu_init!r}")
        object.__setattr__(self, "warm_mu_init", float(self.warm_mu_init))
        if not (_is_int(self.print_level) and 0 <= self.print_level <= 12):
            raise ValueError(f"IpoptSettings.print_level must be an integer in [0, 12], got {self.print_level!r}")
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("IpoptSettings.name must be a non-empty string")

    @property
    def shift_stages(self) -> int:
        """Stages the warm start is shifted by: Δt/δ if an integer ≥ 1 (and ``shift``), else 0."""
        if not self.shift:
            return 0
        ratio = self.dt / self.ocp.step
        k = round(ratio)
        return int(k) if k >= 1 and abs(ratio - k) <= 1e-9 * max(1.0, ratio) else 0

    def replace(self, **changes) -> "IpoptSettings":
        return dataclasses.replace(self, **changes)

    def ipopt_options(self, warm: bool) -> dict:
        """The ``nlpsol`` options of the cold (``warm=False``) or warm solver."""
        opts = nlpsol_options(self.print_level, self.tol, self.acceptable_tol, self.acceptable_iter,
                              self.max_iter, warm=warm, warm_mu_init=self.warm_mu_init,
                              interior=False, warm_slacks=False)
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
            "discretization": s.ocp.discretization,
            "control_cost": s.ocp.control_cost,
            "u_min": list(s.ocp.u_min),
            "u_max": list(s.ocp.u_max),
            "residual_norm": "KKT stationarity ||grad J(U*) + lam_x||_2",
            "solver_ns": "ipopt stats t_wall_total",
        }

    def reset(self, x0, t0: float = 0.0) -> None:
        """Prepare a run from ``x0`` (6,) at ``t0`` (s): guess ``ocp.feedforward(t0)``, u_prev = hover."""
        validate_state(x0)
        if not (_is_number(t0) and math.isfinite(t0)):
            raise ValueError(f"t0 must be finite, got {t0!r}")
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
            raise RuntimeError("call reset(x0, t0) before step()")
        t_start = time.perf_counter_ns()
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (6,) or not np.all(np.isfinite(x)) or not (_is_number(t) and math.isfinite(t)):
            u = self._hover.copy()
            self._u_prev = u.copy()
            self._have_solution = False  # the next solve is cold
            self.last_status = "non-finite state"
            self._records.append(t if _is_number(t) else math.nan, math.nan, 0, FALLBACK_NONFINITE,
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
