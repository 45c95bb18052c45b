"""IPOPT on an engine :class:`~quadmpc.engine.description.OcpDescription`: the same OCP solved to convergence.

This is the optimality reference of the general C/GMRES engine. It is built
from the description's *own* per-stage functions — the one-step model
``qe_step`` (Euler or RK4 of ``f`` with the same δ, or the growing horizon's
δ(t) from :meth:`OcpDescription.delta`), the δ-weighted stage cost
``qe_stage_cost`` and the terminal cost ``qe_terminal_cost`` — so the
discretisation and the costs cannot drift apart from what the engine solves.
The ``nlpsol`` is built once, at construction, and solved to convergence at
every control update, warm started from the previous solution.

The discretised OCP (stages i = 0 … N−1; ``x_0`` the measured state,
``u_{−1}`` the input applied at the previous update, ``ps_i`` the per-stage
parameters, ``pg`` the global ones)::

    min  Σ_i δ [ L(x_i, u_i, ps_i, pg) + ½ρ‖u_i − u_{i−1}‖² + ε B(u_i) + ε B_h(x_i, u_i, ps_i, pg) ]
         + φ(x_N, ps_N, pg)
    s.t. x_{i+1} = Φ(x_i, u_i, ps_i, pg; δ)

Bounds: two modes, the setting :attr:`~quadmpc.engine.ipopt_settings.IpoptOcpSettings.bounds`.

* ``"hard"`` (default; problem P1, the true constrained optimum): ε = 0 in
  the cost (no barrier terms at all), the input box ``u_min ≤ u_i ≤ u_max``
  and the inequalities ``h(x_i, u_i, ps_i, pg) ≤ 0`` (i = 0 … N−1, as in the
  engine) are hard constraints. The C/GMRES engine solves the barrier
  problem P2 at ε_min; its solution tends to this one as ε → 0.
* ``"barrier"`` (problem P2 at a fixed ε, :attr:`IpoptOcpSettings.eps`): the
  cost above with the engine's barrier terms, i.e. *exactly* the function
  whose gradient the C/GMRES residual F is. The box stays an IPOPT bound with
  ``bound_relax_factor = 0`` (iterates strictly inside, so ``ln`` is always
  defined); ``B_h`` is the engine's relaxed logarithm, defined everywhere,
  so ``h`` needs no constraint. With ``description.barrier = False`` the
  engine only clips, and so the barrier mode has no box either.

Multiple shooting: the decision vector is ``w = [u_0; …; u_{N−1}; x_1; …; x_N]``
and the continuity conditions are equality constraints. The optimum is that
of the condensed problem whose gradient the C/GMRES residual is; multiple
shooting only keeps IPOPT's Newton systems sparse (N = 100, 12 states) and
well conditioned for unstable models (the cart-pole).

Tolerances: IPOPT ``tol = 1e-10`` (scaled NLP error), ``acceptable_tol =
1e-8`` (15 acceptable iterates). A solve ending in another status than
``Solve_Succeeded`` / ``Solved_To_Acceptable_Level`` is a failure: record
fallback code 3, the previously applied input (clipped to the box) is applied
and the next solve is cold. A non-finite state gives the description's safe
input and fallback code 2. The returned input is always finite and inside the box.
"""

from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np

from quadmpc.engine.description import OcpDescription
from quadmpc.engine.interrupt import sigint_guard
from quadmpc.engine.clock import UpdateClock
from quadmpc.engine.recording import RecordBuffer
from quadmpc.engine.records import UpdateRecords
from quadmpc.engine.records import FALLBACK_DIVERGED, FALLBACK_NONE, FALLBACK_NONFINITE
from quadmpc.engine.ipopt_settings import SUCCESS_STATUSES, IpoptOcpSettings, time_or_nan
from quadmpc.engine.validation import Real, check_start_time

__all__ = [
    "IpoptSolution",
    "IpoptStep",
    "IpoptOcpSolver",
    "IpoptOcpController",
]


@dataclasses.dataclass(frozen=True)
class IpoptSolution:
    """One IPOPT solve of the OCP.

    Attributes
    ----------
    U : ndarray, shape (N, nu)
        Optimal inputs u_0 … u_{N−1} (units of the description's u).
    X : ndarray, shape (N + 1, nx)
        Predicted states x_0 … x_N.
    cost : float
        Objective at the solution (with the barrier in ``barrier`` mode).
    status : str
        IPOPT return status.
    iterations : int
        IPOPT iterations.
    kkt : float
        ∞-norm of the gradient of the Lagrangian at the solution (NaN on failure).
    solver_s : float
        IPOPT wall time (``t_wall_total``), s.
    success : bool
        ``status`` is in :data:`SUCCESS_STATUSES` and the solution is finite.
    """

    U: np.ndarray
    X: np.ndarray
    cost: float
    status: str
    iterations: int
    kkt: float
    solver_s: float
    success: bool


@dataclasses.dataclass(frozen=True)
class IpoptStep:
    """What one closed-loop update of :class:`IpoptOcpController` returns.

    Attributes
    ----------
    u : ndarray, shape (nu,)
        Input to apply (finite, inside the box).
    fallback : int
        0 none, 2 non-finite state (safe input), 3 IPOPT failed (previous input).
    residual_norm : float
        KKT ∞-norm of the solve (NaN without a solution).
    iterations : int
        IPOPT iterations.
    status : str
        IPOPT return status ("" when IPOPT did not run).
    update_ns, solver_ns : int
        Wall time of the update and inside IPOPT (``t_wall_total``), ns.
    """

    u: np.ndarray
    fallback: int
    residual_norm: float
    iterations: int
    status: str
    update_ns: int
    solver_ns: int


class IpoptOcpSolver:
    """The OCP of a description as an IPOPT ``nlpsol`` (built once; nothing is compiled to C).

    Parameters
    ----------
    description : OcpDescription
        The OCP.
    settings : IpoptOcpSettings, optional
        Default ``IpoptOcpSettings()`` (hard bounds).
    """

    def __init__(self, description: OcpDescription, settings: IpoptOcpSettings | None = None):
        if not isinstance(description, OcpDescription):
            raise ValueError("description must be a quadmpc.engine.OcpDescription")
        self.settings = settings if settings is not None else IpoptOcpSettings()
        if not isinstance(self.settings, IpoptOcpSettings):
            raise ValueError("settings must be an IpoptOcpSettings")
        if description.constraint_formulation != "barrier":
            # The same OCP: IPOPT takes the bounds and h as constraints whatever the engine's formulation.
            description = description.replace(constraint_formulation="barrier")
        self.description = desc = description
        s = self.settings
        self.nx, self.nu, self.n_ps, self.n_pg, self.nh = desc.nx, desc.nu, desc.n_ps, desc.n_pg, desc.nh
        self.N = N = desc.horizon
        self.u_min = np.array(desc.u_min)
        self.u_max = np.array(desc.u_max)
        hard = s.bounds == "hard"
        # Hard mode: the description's costs without any barrier term (ε = 0 and no ln at all, so an
        # iterate on or beyond a bound by IPOPT's internal relaxation never evaluates 0·ln 0).
        costs = desc.replace(barrier=False, h=None) if hard else desc
        fns = costs.functions()
        step_fn, stage_fn, term_fn = fns["qe_step"], fns["qe_stage_cost"], fns["qe_terminal_cost"]
        h_fn = desc.functions()["qe_h"] if self.nh else None
        nx, nu, nh = self.nx, self.nu, self.nh
        # Rows of h that depend on u (structurally): the only ones constraining stage 0, where x_0 is fixed.
        self._h_rows0 = ([int(r) for r in range(nh) if ca.jacobian(desc.h, desc.u)[r, :].nnz() > 0]
                         if nh else [])

        Uv = ca.SX.sym("U", nu, N)
        Xv = ca.SX.sym("X", nx, N)  # x_1 … x_N
        x0 = ca.SX.sym("x0", nx)
        P = ca.SX.sym("P", self.n_ps, N + 1)
        q = ca.SX.sym("q", self.n_pg)
        # The description's derived globals (e.g. 1/m) computed inside the NLP from the other entries,
        # as the engine does: nothing to complete in Python at every solve.
        nd = desc.n_derived
        qf = ca.vertcat(q[: self.n_pg - nd], fns["qe_derive"](q)) if nd else q
        u_prev = ca.SX.sym("u_prev", nu)
        delta = ca.SX.sym("delta")
        eps = 0.0 if hard else s.eps
        J = 0
        g, lbg, ubg = [], [], []
        self._g_index = []  # per stage: (indices of the continuity rows, indices of all nh rows of h)
        xi, up = x0, u_prev
        for i in range(N):
            ui = Uv[:, i]
            J = J + stage_fn(xi, ui, up, P[:, i], qf, eps, delta)
            g.append(Xv[:, i] - step_fn(xi, ui, P[:, i], qf, delta))
            cont = np.arange(len(lbg), len(lbg) + nx)
            lbg += [0.0] * nx
            ubg += [0.0] * nx
            hrows = np.zeros(0, dtype=int)
            if hard and nh:
                hv = h_fn(xi, ui, P[:, i], qf)
                if i == 0:  # x_0 is given: rows of h that do not depend on u_0 are constants, left out
                    hv = ca.vertcat(*[hv[r] for r in self._h_rows0]) if self._h_rows0 else ca.SX(0, 1)
                    hrows = np.full(nh, -1)
                    hrows[self._h_rows0] = np.arange(len(lbg), len(lbg) + len(self._h_rows0))
                else:
                    hrows = np.arange(len(lbg), len(lbg) + nh)
                g.append(hv)
                lbg += [-math.inf] * int(hv.numel())
                ubg += [0.0] * int(hv.numel())
            self._g_index.append((cont, hrows))
            xi, up = Xv[:, i], ui
        J = J + term_fn(xi, P[:, N], qf)
        w = ca.vertcat(ca.vec(Uv), ca.vec(Xv))
        pvec = ca.vertcat(x0, ca.vec(P), q, u_prev, delta)
        gvec = ca.densify(ca.vertcat(*g))
        self._n_w, self._n_g = int(w.numel()), int(gvec.numel())
        boxed = hard or desc.barrier
        lo = np.tile(self.u_min if boxed else np.full(nu, -np.inf), N)
        hi = np.tile(self.u_max if boxed else np.full(nu, np.inf), N)
        self._lbw = np.concatenate([lo, np.full(nx * N, -np.inf)])
        self._ubw = np.concatenate([hi, np.full(nx * N, np.inf)])
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        nlp = {"x": w, "p": pvec, "f": J, "g": gvec}
        self._cold = ca.nlpsol(f"ipopt_{desc.name}", "ipopt", nlp, s.ipopt_options(warm=False))
        self._warm = (ca.nlpsol(f"ipopt_{desc.name}_warm", "ipopt", nlp, s.ipopt_options(warm=True))
                      if s.warm_start else self._cold)
        lam_w = ca.SX.sym("lam_w", self._n_w)
        lam_g = ca.SX.sym("lam_g", self._n_g)
        lag = J + ca.dot(lam_g, gvec) + ca.dot(lam_w, w)
        self._kkt = ca.Function("kkt", [w, pvec, lam_w, lam_g], [ca.norm_inf(ca.gradient(lag, w))])
        self._step_fn = step_fn
        self._misc = fns["qe_misc"]

    # ------------------------------------------------------------ helpers
    def delta(self, t: float) -> float:
        """Shooting interval δ (s) at time ``t`` (s): :meth:`OcpDescription.delta`."""
        return float(self.description.delta(t))

    def stage_times(self, t: float) -> np.ndarray:
        """Times t + iδ(t) of the N + 1 stages, (N + 1,) s."""
        d = self.delta(t)
        return np.array([t + i * d for i in range(self.N + 1)])

    def rollout(self, x0, U, p_stage, p_global, delta: float) -> np.ndarray:
        """States x_0 … x_N (N + 1, nx) of the discretised model under U (N, nu)."""
        x = np.asarray(x0, dtype=float).reshape(self.nx)
        p_global = self.description.complete_globals(p_global)
        out = [x]
        for i in range(self.N):
            x = np.array(self._step_fn(x, U[i], p_stage[i], p_global, delta)).reshape(-1)
            out.append(x)
        return np.array(out)

    def interior(self, U) -> np.ndarray:
        """U (…, nu) pulled inside the box by 1e-6 of its width (a copy; unbounded sides untouched)."""
        U = np.array(U, dtype=float)
        width = np.where(np.isfinite(self.u_max - self.u_min), self.u_max - self.u_min, 1.0)
        return np.clip(U, self.u_min + 1e-6 * width, self.u_max - 1e-6 * width)

    def safe_input(self, p_stage0, p_global) -> np.ndarray:
        """The description's safe input (nu,), clipped into the box."""
        p_global = self.description.complete_globals(p_global)
        return np.array(self._misc(np.zeros(self.nx), p_stage0, p_global)[1]).reshape(-1)

    def check_parameters(self, p_stage, p_global):
        """Validate and return ``p_stage`` (N + 1, n_ps) and ``p_global`` (n_pg,) as float arrays."""
        P = np.asarray(p_stage, dtype=float)
        if self.n_ps == 0 and P.size == 0:
            P = np.zeros((self.N + 1, 0))
        if P.shape != (self.N + 1, self.n_ps):
            raise ValueError(f"p_stage must have shape (N + 1, n_ps) = ({self.N + 1}, {self.n_ps}), got {P.shape}")
        q = np.asarray(p_global, dtype=float).reshape(-1)
        if q.shape != (self.n_pg,):
            raise ValueError(f"p_global must have n_pg = {self.n_pg} entries, got shape {np.shape(p_global)}")
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(q))):
            raise ValueError("p_stage and p_global must be finite")
        return P, q

    def _vector(self, value, n: int, name: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float).reshape(-1)
        if arr.shape != (n,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be {n} finite numbers, got {np.asarray(value).tolist()}")
        return arr

    def initial_guess(self, x0, p_stage, p_global, U0, delta) -> np.ndarray:
        """A primal start w: U0 (N, nu) pulled inside the box and the model's rollout from x0."""
        U = self.interior(U0)
        X = self.rollout(x0, U, p_stage, p_global, delta)
        return np.concatenate([U.reshape(-1), X[1:].reshape(-1)])

    # ------------------------------------------------------------ solve
    def solve(self, x0, p_stage, p_global, u_prev, delta: float, U0=None, warm_start=None) -> tuple:
        """Solve the OCP once.

        Parameters
        ----------
        x0 : array_like, shape (nx,)
            Current state.
        p_stage : array_like, shape (N + 1, n_ps)
            Per-stage parameters, row i at stage i.
        p_global : array_like, shape (n_pg,)
            Global parameters.
        u_prev : array_like, shape (nu,)
            Input applied at the previous update (the smoothing term's u_{−1}).
        delta : float
            Shooting interval δ in s, > 0.
        U0 : array_like, shape (N, nu), optional
            Primal start (rolled out from x0); default ``u_prev`` held over the horizon.
        warm_start : tuple, optional
            ``(w, lam_w, lam_g)`` of a previous solve (see :meth:`shifted`): a warm solve.

        Returns
        -------
        IpoptSolution, and the raw ``(w, lam_w, lam_g)`` for a later warm start.
        """
        x0 = self._vector(x0, self.nx, "x0")
        up = self._vector(u_prev, self.nu, "u_prev")
        P, q = self.check_parameters(p_stage, p_global)
        delta = Real(lo=0.0, lo_open=True, unit="s").check("delta", delta)
        pvec = np.concatenate([x0, P.reshape(-1), q, up, [float(delta)]])  # = vec of the (n_ps, N+1) SX matrix
        args = {"p": pvec, "lbx": self._lbw, "ubx": self._ubw, "lbg": self._lbg, "ubg": self._ubg}
        if warm_start is not None and self.settings.warm_start:
            solver = self._warm
            args["x0"], args["lam_x0"], args["lam_g0"] = warm_start
        else:
            solver = self._cold
            guess = np.tile(up, (self.N, 1)) if U0 is None else np.asarray(U0, dtype=float).reshape(self.N, self.nu)
            args["x0"] = self.initial_guess(x0, P, q, guess, delta)
        try:
            with sigint_guard():  # CasADi swallows Ctrl-C inside IPOPT; re-raised after the call
                sol = solver(**args)
            stats = solver.stats()
        except RuntimeError as exc:  # internal CasADi errors only (error_on_fail is False)
            sol, stats = None, {"return_status": f"exception: {exc}"}
        status = str(stats.get("return_status", ""))
        iters = int(stats.get("iter_count", 0))
        solver_s = float(stats.get("t_wall_total", math.nan))
        if sol is None:
            w = np.full(self._n_w, math.nan)
            lam_w, lam_g = np.zeros(self._n_w), np.zeros(self._n_g)
            cost = math.nan
        else:
            w = np.array(sol["x"]).reshape(-1)
            lam_w = np.array(sol["lam_x"]).reshape(-1)
            lam_g = np.array(sol["lam_g"]).reshape(-1)
            cost = float(sol["f"])
        success = status in SUCCESS_STATUSES and bool(np.all(np.isfinite(w)))
        N, nu = self.N, self.nu
        U = w[: N * nu].reshape(N, nu)
        X = np.vstack([x0.reshape(1, -1), w[N * nu:].reshape(N, self.nx)])
        kkt = float(self._kkt(w, pvec, lam_w, lam_g)) if success else math.nan
        return (IpoptSolution(U=U, X=X, cost=cost, status=status, iterations=iters, kkt=kkt,
                              solver_s=solver_s, success=success),
                (w, lam_w, lam_g))

    def shifted(self, warm_start: tuple, k: int) -> tuple:
        """A warm start ``(w, lam_w, lam_g)`` shifted by k stages, the last stage repeated (copies)."""
        w, lam_w, lam_g = warm_start
        N, nu, nx = self.N, self.nu, self.nx
        k = min(int(k), N - 1)
        if k <= 0:
            return w.copy(), lam_w.copy(), lam_g.copy()

        def block(v, width):
            b = v.reshape(N, width)
            return np.vstack([b[k:], np.repeat(b[-1:], k, axis=0)]).reshape(-1)

        def primal(v):
            return np.concatenate([block(v[: N * nu], nu), block(v[N * nu:], nx)])

        parts = []
        for i in range(N):  # constraint multipliers: stage i takes those of stage min(i + k, N − 1)
            cont, hrows = self._g_index[min(i + k, N - 1)]
            parts += [lam_g[cont], lam_g[hrows[self._h_rows0]] if (i == 0 and hrows.size) else lam_g[hrows]]
        lg = np.concatenate(parts)
        return primal(w), primal(lam_w), lg


class IpoptOcpController:
    """The OCP solved to convergence by IPOPT at every control update (closed-loop use).

    The same calls as the C/GMRES engine: ``reset(t0, x0, p_stage, p_global,
    U0=None, u_prev=None)`` once, then ``update(t, x, p_stage, p_global)`` once
    per control period with ``p_stage`` sampled at :meth:`stage_times` ``(t)``.
    Warm start: every update after a successful one starts from the previous
    primal–dual solution, shifted by one stage when the control period equals
    δ (fixed horizon), unshifted otherwise.

    Parameters
    ----------
    description : OcpDescription
        The OCP.
    settings : IpoptOcpSettings, optional
        Default ``IpoptOcpSettings()``.
    """

    def __init__(self, description: OcpDescription, settings: IpoptOcpSettings | None = None):
        self.solver = IpoptOcpSolver(description, settings)
        self.settings = self.solver.settings
        self.description = description
        self.name = self.settings.name
        if self.settings.dt is not None:
            self.dt = self.settings.dt
        elif description.step is not None:
            self.dt = float(description.step)
        else:
            raise ValueError("IpoptOcpSettings.dt (the control period, s) is required with a growing horizon")
        fixed = description.step is not None
        self._k_shift = int(self.settings.shift and fixed
                            and abs(self.dt - float(description.step)) <= 1e-9 * max(1.0, self.dt))
        self._records = RecordBuffer()
        self._clock = UpdateClock(f"{type(self).__name__}.update")
        self._warm = None
        self._U0 = None
        self._u_prev = np.zeros(self.solver.nu)
        self._ready = False
        self.last_solution: IpoptSolution | None = None

    @property
    def horizon(self) -> int:
        """N."""
        return self.solver.N

    def stage_times(self, t: float) -> np.ndarray:
        """Times of the N + 1 stages at an update at ``t`` (s), (N + 1,) s."""
        return self.solver.stage_times(t)

    def describe(self) -> dict:
        """JSON-serialisable description of the solver."""
        s = self.settings
        return {"controller": self.name, "solver": "ipopt", "N": self.solver.N, "bounds": s.bounds,
                "eps": s.eps if s.bounds == "barrier" else 0.0, "tol": s.tol, "acceptable_tol": s.acceptable_tol,
                "acceptable_iter": s.acceptable_iter, "max_iter": s.max_iter, "warm_start": s.warm_start,
                "shift_stages": self._k_shift, "dt": self.dt, "formulation": "multiple shooting",
                "residual_norm": "KKT ||grad of the Lagrangian||_inf"}

    def reset(self, t0: float, x0, p_stage, p_global, U0=None, u_prev=None) -> None:
        """Prepare a run from ``x0`` (nx,) at ``t0`` (s).

        ``U0`` (N, nu) is the first (cold) solve's primal start, default
        ``u_prev`` held; ``u_prev`` (nu,) is u_{−1}, default the safe input.
        The parameters are checked here (shapes), the first solve happens at
        the first :meth:`update`.
        """
        s = self.solver
        t0 = check_start_time(t0)
        s._vector(x0, s.nx, "x0")
        P, q = s.check_parameters(p_stage, p_global)
        up = s.safe_input(P[0], q) if u_prev is None else s._vector(u_prev, s.nu, "u_prev")
        if U0 is not None:
            U0 = np.asarray(U0, dtype=float)
            if U0.shape != (s.N, s.nu) or not np.all(np.isfinite(U0)):
                raise ValueError(f"U0 must be a finite array of shape (N, nu) = ({s.N}, {s.nu}), got {U0.shape}")
        self._U0 = U0
        self._u_prev = np.clip(up, s.u_min, s.u_max)
        self._records.clear()
        self._warm = None
        self.last_solution = None
        self._clock.start(t0, self.dt)
        self._ready = True

    def update(self, t: float, x, p_stage, p_global) -> IpoptStep:
        """Solve at ``(t, x)``; the first input of the solution, clipped to the box.

        ``t`` on the grid ``t0 + k·dt``, not before the last update's
        (:class:`~quadmpc.engine.clock.UpdateClock`: a ValueError otherwise).
        """
        if not self._ready:
            raise RuntimeError("call reset(t0, x0, p_stage, p_global) before update()")
        self._clock.check(t)
        s = self.solver
        t_start = time.perf_counter_ns()
        P, q = s.check_parameters(p_stage, p_global)
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (s.nx,):
            raise ValueError(f"x must have nx = {s.nx} entries, got shape {x.shape}")
        if not np.all(np.isfinite(x)) or not math.isfinite(time_or_nan(t)):
            u = s.safe_input(P[0], q)
            self._warm = None
            return self._finish(t, u, FALLBACK_NONFINITE, math.nan, 0, "", 0, t_start)
        delta = s.delta(t)
        if self._warm is not None:
            sol, raw = s.solve(x, P, q, self._u_prev, delta, warm_start=s.shifted(self._warm, self._k_shift))
        else:
            sol, raw = s.solve(x, P, q, self._u_prev, delta, U0=self._U0)
            self._U0 = None
        self.last_solution = sol
        if sol.success:
            self._warm = raw
            u, fallback = np.clip(sol.U[0], s.u_min, s.u_max), FALLBACK_NONE
        else:
            self._warm = None
            u, fallback = np.clip(self._u_prev, s.u_min, s.u_max), FALLBACK_DIVERGED
        solver_ns = int(round(sol.solver_s * 1e9)) if math.isfinite(sol.solver_s) else 0
        return self._finish(t, u, fallback, sol.kkt, sol.iterations, sol.status, solver_ns, t_start)

    def _finish(self, t, u, fallback, residual, iters, status, solver_ns, t_start) -> IpoptStep:
        self._u_prev = u.copy()
        update_ns = time.perf_counter_ns() - t_start
        self._records.append(time_or_nan(t), residual, iters, fallback, self.solver.N,
                             update_ns, solver_ns)
        return IpoptStep(u=u.copy(), fallback=fallback, residual_norm=residual, iterations=iters, status=status,
                         update_ns=update_ns, solver_ns=solver_ns)

    def records(self) -> UpdateRecords:
        """Per-update records since the last ``reset``."""
        return self._records.freeze()
