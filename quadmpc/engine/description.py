"""A general optimal control problem for the C/GMRES engine (describe, then generate, then solve).

An :class:`OcpDescription` holds CasADi SX symbols and expressions, acados
style: state ``x`` (nx), input ``u`` (nu), per-stage runtime parameters
``p_stage`` (n_ps, e.g. the reference sample at the stage's time) and global
runtime parameters ``p_global`` (n_pg, e.g. mass, weights, a disturbance
estimate). It compiles nothing: :meth:`OcpDescription.functions` derives the
per-stage CasADi Functions that :mod:`quadmpc.engine.generate` turns into C.

The discretised problem (stages i = 0..N−1, δ the shooting interval)::

    x_{i+1} = Φ(x_i, u_i, ps_i, pg; δ)          Euler x + δ f, or classic RK4
    J = Σ_i δ·[ L(x_i, u_i, ps_i, pg) + ½ρ‖u_i − u_{i−1}‖² + ε B(u_i) + ε B_h(x_i, u_i, ps_i, pg) ]
        + φ(x_N, ps_N, pg)
    B(u)   = −Σ_j [ln(u_j − u_min,j) + ln(u_max,j − u_j)]      (finite bounds only)
    B_h    = −Σ_k ln_r(−h_k)                                   (relaxed log, see below)

``u_{−1}`` is the input applied at the previous update. The discrete
Hamiltonian of stage i is ``H_i = δ (L + ½ρ‖u − u_prev‖² + ε B + ε B_h) +
λ_{i+1}ᵀ Φ``; costates ``λ_N = φ_x``, ``λ_i = ∂H_i/∂x``; the residual
``F_i = ∂H_i/∂u_i + ∂H_{i+1}/∂u_prev`` equals ∇_U J exactly.

``ln_r`` is the relaxed logarithm of Hauser and Saccon (2006): ``ln z`` for
``z ≥ r`` and its quadratic extension ``ln r + (z − r)/r − ½((z − r)/r)²``
below, with ``r`` = :attr:`OcpDescription.h_relaxation`; the state constraints
thereby stay defined (no NaN) when a predicted state leaves the feasible set.

That is the default ``constraint_formulation="barrier"``. With ``"fb"`` the
barrier terms are replaced by a multiplier per inequality and the smoothed
Fischer–Burmeister condition, the multipliers unknowns of the engine beside
u (:mod:`quadmpc.engine.fb`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math

import casadi as ca
import numpy as np

from quadmpc.engine import fb
from quadmpc.engine.description_checks import check_description, check_lyapunov
from quadmpc.engine.hoist import split_invariant
from quadmpc.engine.names import CONSTRAINT_FORMULATIONS

__all__ = ["CONSTRAINT_FORMULATIONS", "LyapunovCheck", "OcpDescription", "box_barrier", "relaxed_log"]


def relaxed_log(z, r: float):
    """``ln z`` for z ≥ r, its quadratic extension below (C², defined for every z)."""
    s = (z - r) / r
    return ca.if_else(z >= r, ca.log(z), math.log(r) + s - 0.5 * s * s)


def box_barrier(u, u_min, u_max, enabled: bool = True):
    """The log barrier of an input box, ``B(u) = −Σ_j [ln(u_j − u_min,j) + ln(u_max,j − u_j)]`` (CasADi).

    Parameters
    ----------
    u : (nu, 1) input.
    u_min, u_max : sequences of nu float
        The box; an infinite entry has no term.
    enabled : bool
        False gives 0 (the barrier off: bounds enforced by clipping only).
    """
    if not enabled:
        return 0 * u[0]
    lo, hi = tuple(u_min), tuple(u_max)
    if all(math.isfinite(a) for a in lo) and all(math.isfinite(b) for b in hi):
        return -ca.sum1(ca.log(u - ca.DM(lo)) + ca.log(ca.DM(hi) - u))
    terms = [ca.log(u[j] - lo[j]) for j in range(len(lo)) if math.isfinite(lo[j])]
    terms += [ca.log(hi[j] - u[j]) for j in range(len(hi)) if math.isfinite(hi[j])]
    if not terms:
        return 0 * u[0]
    return -ca.sum1(ca.vertcat(*terms))


@dataclasses.dataclass(frozen=True, eq=False)
class LyapunovCheck:
    """The Lyapunov contraction check with an auxiliary law (the quadrotor's ζ_aux is one).

    The law may carry its own state ``z`` (e.g. an integrator), advanced at
    every update by ``z ← z + Δt ż`` whichever input is applied. The applied
    input is the C/GMRES one u* when ``V̇(u*) ≤ V̇(u_aux)``, otherwise u_aux.

    Parameters
    ----------
    V : SX scalar
        Lyapunov function V(x, z, ps_0, pg).
    u_aux : SX (nu, 1)
        Auxiliary law u_aux(x, z, ps_0, pg) (clipped to the box by the engine).
    z : SX (nz, 1)
        Symbols of the law's own state, default empty.
    z_dot : SX (nz, 1) or None
        ż(x, z, ps_0, pg); required when nz > 0.
    z_init : SX (nz, 1) or None
        z at reset as a function of (x, ps_0, pg); default zeros.
    V_dot : SX scalar or None
        V̇(x, z, u, ps_0, pg) along the model; default ``V_x f(x, u) + V_z ż`` by AD.
    """

    V: ca.SX
    u_aux: ca.SX
    z: ca.SX = dataclasses.field(default_factory=lambda: ca.SX(0, 1))
    z_dot: ca.SX | None = None
    z_init: ca.SX | None = None
    V_dot: ca.SX | None = None


def _cse(fun: ca.Function) -> ca.Function:
    """``fun`` with CasADi's common-subexpression elimination: a repeated operation on the same operands
    is evaluated once (the same operations on the same values, so the same bits; the C compiler cannot
    merge repeated library calls such as ``pow`` itself, as they may set errno)."""
    ins = fun.sx_in()
    return ca.Function(fun.name(), ins, fun.call(ins), fun.name_in(), fun.name_out(), {"cse": True})


@dataclasses.dataclass(frozen=True, eq=False)
class OcpDescription:
    """A general OCP for the C/GMRES engine (see the module docstring for the problem).

    Parameters
    ----------
    name : str
        C identifier naming the generated kernel, e.g. ``"quadrotor"``.
    x, u : SX (nx, 1), (nu, 1)
        State and input symbols (nx, nu ≥ 1).
    p_stage : SX (n_ps, 1)
        Per-stage runtime parameters (may be empty ``ca.SX(0, 1)``); the
        caller passes one row per stage i = 0..N at every update.
    p_global : SX (n_pg, 1)
        Global runtime parameters (may be empty), passed at every update.
    f : SX (nx, 1)
        Continuous dynamics ẋ = f(x, u, p_stage, p_global).
    stage_cost : SX scalar
        L(x, u, p_stage, p_global) per unit time.
    terminal_cost : SX scalar
        φ(x, p_stage, p_global) at x_N (p_stage = the sample of stage N).
    u_min, u_max : tuple of nu float
        Input box; ±inf for an unbounded entry; u_min < u_max entry-wise.
    h : SX (nh, 1) or None
        Inequalities h(x, u, p_stage, p_global, t) ≤ 0 at stages 0..N−1,
        default None. **Soft by design**: they enter the cost through the
        same ε barrier as a relaxed logarithm (``h_relaxation``), which stays
        defined outside the feasible set, so the engine's solution may exceed
        them — by more as ``EngineSettings.eps_min`` shrinks (the double
        integrator example: v ≤ 0.6 m/s exceeded by 10 % at the default ε, by
        126 % at ε = 1e-5). A closed-loop run reports the largest violation of
        every h_k and says ``constraint_violated`` past its tolerance
        (:class:`quadmpc.engine.closed_loop.ClosedLoopSettings`); IPOPT on the
        same description holds them as hard constraints.
    discretization : {"euler", "rk4"}
        One-step model Φ, default ``"euler"``.
    horizon : int
        N at construction, default 10, in [1, 500].
    max_horizon : int or None
        N_max the buffers are sized for (the runtime N may be any value in
        [1, N_max]); default None = ``horizon``; in [horizon, 500].
    step : float or None
        Fixed shooting interval δ in s, default 0.1, in (0, 10]. None when the
        growing horizon is used.
    horizon_length : float or None
        T_f of the growing horizon ``T(t) = T_f (1 − e^{−α t})`` in s, (0, 1000];
        δ = T(t)/N at runtime. Default None (fixed step).
    alpha : float or None
        α of the growing horizon in 1/s, (0, 1e3]; required with ``horizon_length``.
    rho : float
        Control-increment smoothing weight ρ, default 0, in [0, 1e6].
    barrier : bool
        Enforce the finite input bounds through the log barrier (default
        True); when False they are enforced only by clipping the applied input.
    h_relaxation : float
        r of the relaxed log barrier of ``h``, default 1e-3, in (0, 1].
    lyapunov : LyapunovCheck or None
        Contraction check and auxiliary law, default None.
    tracking_error : SX scalar or None
        A tracking error e(x, p_stage, p_global) reported at every update (and
        used by the adaptive-horizon rule), default None (reported as NaN).
    safe_input : SX (nu, 1) or None
        Safe input u_safe(p_global) applied on a non-finite state, clipped into
        the box; default 0 clipped into the box.
    first_step : float or None
        Length δ_0 of the first interval in s (a non-uniform grid δ_0, δ, …, δ,
        e.g. δ_0 = the update period); default None = ``step``; in (0, step];
        fixed step only. A runtime value (not in the generated code).
    initial_input : SX (nu, 1) or None
        Initial guess u_init(p_stage, p_global) of every stage for the Newton
        initialisation (evaluated by the C reset at each stage's parameters,
        pulled inside the box); default None = the safe input.
    t : SX scalar symbol or None
        The time, s: f, stage_cost, terminal_cost, h, tracking_error and
        initial_input may depend on it (e.g. a reference written in the cost).
        The engine passes it as the last entry of every stage row (``n_ps``
        counts it, :attr:`time_index` is its column), written by the engine
        itself at each stage's time t + iδ before every reset and update, its
        rate ∂t_i/∂t for the predictor with it; a caller fills only the other
        columns (:class:`~quadmpc.engine.closed_loop.ClosedLoopProblem`'s
        ``stage_parameters`` returns them; a stage program writes all n_ps
        columns, the time among them). Default None (no time dependence but
        through p_stage).
    derived_globals : SX (n_d, 1) or None
        The last n_d entries of ``p_global`` as expressions of the first
        n_pg − n_d (1 ≤ n_d ≤ n_pg), e.g. ``1/m`` so that the per-stage
        functions multiply by it instead of dividing by m (CasADi turns
        ``u * (1/m)`` back into ``u/m``, a division in every stage evaluation).
        The engine recomputes them from the other entries once per call,
        overwriting what the caller wrote there; :meth:`complete_globals` does
        the same in numpy. Default None.
    constraint_formulation : {"barrier", "fb"}
        How the input bounds and ``h`` enter (:data:`CONSTRAINT_FORMULATIONS`).
        ``"barrier"`` (default): the ε log barrier above; an interior method
        whose bounds hold (the iterate is kept inside the box) but whose ``h``
        is soft by design (the relaxed log lets a predicted state leave the
        set, and the continuation may lag behind a state constraint).
        ``"fb"``: a multiplier per inequality and the smoothed Fischer–Burmeister
        condition (:mod:`quadmpc.engine.fb`), the multipliers unknowns of the
        engine beside u; with ``barrier`` True the finite input bounds get
        multipliers too. No ``lyapunov`` check with ``"fb"``.
    """

    name: str
    x: ca.SX
    u: ca.SX
    p_stage: ca.SX
    p_global: ca.SX
    f: ca.SX
    stage_cost: ca.SX
    terminal_cost: ca.SX
    u_min: tuple
    u_max: tuple
    h: ca.SX | None = None
    discretization: str = "euler"
    horizon: int = 10
    max_horizon: int | None = None
    step: float | None = 0.1
    horizon_length: float | None = None
    alpha: float | None = None
    rho: float = 0.0
    barrier: bool = True
    h_relaxation: float = 1e-3
    constraint_formulation: str = "barrier"
    lyapunov: LyapunovCheck | None = None
    tracking_error: ca.SX | None = None
    safe_input: ca.SX | None = None
    first_step: float | None = None
    initial_input: ca.SX | None = None
    derived_globals: ca.SX | None = None
    t: ca.SX | None = None

    def __post_init__(self):
        check_description(self)
        if self.lyapunov is not None:
            if not isinstance(self.lyapunov, LyapunovCheck):
                raise ValueError("OcpDescription.lyapunov must be a LyapunovCheck or None")
            object.__setattr__(self, "lyapunov", LyapunovCheck(**check_lyapunov(self)))
        self.functions()  # derive everything now: a non-differentiable model fails here, naming its field

    def complete_globals(self, p_global) -> np.ndarray:
        """``p_global`` (n_pg,) with its derived entries recomputed from the others (a new array)."""
        pg = np.array(p_global, dtype=float).reshape(-1)
        if pg.shape != (self.n_pg,):
            raise ValueError(f"p_global must have n_pg = {self.n_pg} entries, got {pg.size}")
        nd = self.n_derived
        if nd:
            pg[self.n_pg - nd:] = np.asarray(self._functions["qe_derive"](pg), dtype=float).reshape(-1)
        return pg

    # ------------------------------------------------------------------ sizes
    @property
    def nx(self) -> int:
        """State size."""
        return self.x.numel()

    @property
    def nu(self) -> int:
        """Input size."""
        return self.u.numel()

    @property
    def n_ps(self) -> int:
        """Per-stage parameter size."""
        return self.stage_symbols.numel()

    @property
    def stage_symbols(self) -> ca.SX:
        """The symbols of one stage row, (n_ps, 1): ``p_stage``, then the time ``t`` when the description has it."""
        return self.p_stage if self.t is None else ca.vertcat(self.p_stage, self.t)

    @property
    def time_index(self) -> int | None:
        """Column of the time in a stage row (the last), or None without a time symbol."""
        return None if self.t is None else self.p_stage.numel()

    @property
    def n_pg(self) -> int:
        """Global parameter size."""
        return self.p_global.numel()

    @property
    def n_derived(self) -> int:
        """Number of derived global parameters (the last entries of p_global)."""
        return 0 if self.derived_globals is None else self.derived_globals.numel()

    @property
    def n_grad_invariant(self) -> int:
        """Number of values of qe_grad that depend on (p_stage, p_global, ε, δ) alone, computed once per
        stage and update by the C engine (``qe_grad_pre``)."""
        return int(self._functions["qe_grad_pre"].nnz_out(0))

    @property
    def nh(self) -> int:
        """Number of inequalities h."""
        return 0 if self.h is None else self.h.numel()

    @property
    def n_mult(self) -> int:
        """Multipliers per stage: 0 with the barrier, the inequalities of :func:`fb.constraint_rows` with fb."""
        return len(fb.constraint_rows(self)) if self.constraint_formulation == "fb" else 0

    @property
    def n_unknown(self) -> int:
        """The engine's unknowns per stage, ``nu + n_mult`` (the input, then the multipliers)."""
        return self.nu + self.n_mult

    @property
    def unknown_bounds(self) -> tuple:
        """(lo, hi), tuples of :attr:`n_unknown` float: the input box, then ±inf for the multipliers."""
        if self.constraint_formulation == "fb":
            return fb.unknown_bounds(self)
        return self.u_min, self.u_max

    @property
    def nz(self) -> int:
        """Size of the auxiliary law's state."""
        return 0 if self.lyapunov is None else self.lyapunov.z.numel()

    @property
    def n_max(self) -> int:
        """N_max the buffers are sized for: :attr:`max_horizon`, or :attr:`horizon` when it is None."""
        return self.horizon if self.max_horizon is None else self.max_horizon

    @property
    def growing(self) -> bool:
        """Whether the growing horizon T(t) = T_f(1 − e^{−αt}) is used."""
        return self.horizon_length is not None

    def delta(self, t: float, N: int | None = None) -> float:
        """Shooting interval δ at time t (s) for horizon N (default :attr:`horizon`).

        Fixed step: :attr:`step`. Growing horizon: ``max(T(t), 1e-6 T_f)/N``
        (the floor keeps the scaled residual defined at t = 0).
        """
        n = self.horizon if N is None else int(N)
        if not self.growing:
            return self.step
        T = self.horizon_length * (1.0 - math.exp(-self.alpha * t))
        return max(T, 1e-6 * self.horizon_length) / n

    def stage_offsets(self, t: float, N: int | None = None) -> np.ndarray:
        """Start times of the stages 0..N relative to t, (N+1,) s: iδ, or 0, δ_0, δ_0 + δ, … with ``first_step``."""
        n = self.horizon if N is None else int(N)
        d = self.delta(t, n)
        if self.first_step is None or self.first_step == self.step:
            return np.array([i * d for i in range(n + 1)])
        return np.array([0.0] + [self.first_step + (i - 1) * d for i in range(1, n + 1)])

    def replace(self, **changes) -> "OcpDescription":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ pieces
    def barrier_expr(self, u) -> ca.SX:
        """B(u) = −Σ_j [ln(u_j − u_min,j) + ln(u_max,j − u_j)] over the finite bounds (0 if none or barrier off)."""
        return box_barrier(u, self.u_min, self.u_max, self.barrier)

    def model_step(self, x, u, ps, pg, delta) -> ca.SX:
        """Φ(x, u, ps, pg; δ): Euler ``x + δ f`` or classic RK4 with u, p held."""
        fun = ca.Function("f", [self.x, self.u, self.stage_symbols, self.p_global], [self.f])
        if self.discretization == "euler":
            return x + delta * fun(x, u, ps, pg)
        k1 = fun(x, u, ps, pg)
        k2 = fun(x + delta / 2 * k1, u, ps, pg)
        k3 = fun(x + delta / 2 * k2, u, ps, pg)
        k4 = fun(x + delta * k3, u, ps, pg)
        return x + delta / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def _stage_symbols(self):
        return dict(
            x=ca.SX.sym("x", self.nx), u=ca.SX.sym("u", self.nu), up=ca.SX.sym("u_prev", self.nu),
            lam=ca.SX.sym("lam", self.nx), ps=ca.SX.sym("p_stage", self.n_ps), pg=ca.SX.sym("p_global", self.n_pg),
            eps=ca.SX.sym("eps"), delta=ca.SX.sym("delta"),
        )

    def hamiltonian(self, s: dict) -> ca.SX:
        """Discrete Hamiltonian H = δ (L + ½ρ‖u − u_prev‖² + ε B(u) + ε B_h) + λᵀ Φ on the symbols ``s``
        (the barrier formulation's; fb's Lagrangian and residual are :func:`quadmpc.engine.fb.stage_functions`)."""
        L = ca.Function("L", [self.x, self.u, self.stage_symbols, self.p_global], [self.stage_cost])
        du = s["u"] - s["up"]
        cost = L(s["x"], s["u"], s["ps"], s["pg"]) + 0.5 * self.rho * ca.dot(du, du) + s["eps"] * self.barrier_expr(s["u"])
        if self.h is not None:
            hf = ca.Function("h", [self.x, self.u, self.stage_symbols, self.p_global], [self.h])
            hv = hf(s["x"], s["u"], s["ps"], s["pg"])
            cost = cost - s["eps"] * ca.sum1(relaxed_log(-hv, self.h_relaxation))
        return s["delta"] * cost + ca.dot(s["lam"], self.model_step(s["x"], s["u"], s["ps"], s["pg"], s["delta"]))

    @functools.cached_property
    def _functions(self) -> dict:
        if self.constraint_formulation == "fb":
            out = fb.stage_functions(self, OcpDescription._base_functions)
        else:
            out = self._base_functions()
        out = {k: _cse(f) for k, f in out.items()}
        # qe_grad cut where its values stop depending on the stage's parameters, ε and δ alone (the same
        # in all k_max + 2 sweeps of an update): the engine computes qe_grad_pre once per stage and update
        # and hands its values to qe_grad_c in every sweep (the same operations, hence the same bits).
        sp = split_invariant(out["qe_grad"], ("p_stage", "p_global", "eps", "delta"), "qe_grad_pre", "qe_grad_c")
        out["qe_grad_pre"], out["qe_grad_c"] = sp.pre, sp.main
        return out

    def _base_functions(self) -> dict:
        """The per-stage functions of the barrier formulation, before CSE and hoisting."""
        s = self._stage_symbols()
        x, u, up, lam, ps, pg, eps, delta = (s[k] for k in ("x", "u", "up", "lam", "ps", "pg", "eps", "delta"))
        out = {}

        def grad(expr, wrt, field):
            try:
                return ca.gradient(expr, wrt)
            except RuntimeError as exc:
                raise ValueError(f"OcpDescription.{field} is not differentiable by CasADi: {exc}") from exc

        def jtimes(expr, wrt, seed, field):
            try:
                return ca.jtimes(expr, wrt, seed)
            except RuntimeError as exc:
                raise ValueError(f"OcpDescription.{field} is not differentiable by CasADi: {exc}") from exc

        phi = ca.Function("phi", [self.x, self.stage_symbols, self.p_global], [self.terminal_cost])(x, ps, pg)
        d_in = delta
        xn = self.model_step(x, u, ps, pg, d_in)
        H = self.hamiltonian(dict(s, delta=d_in))
        Hx, Hu, Hup = grad(H, x, "f"), grad(H, u, "stage_cost"), grad(H, up, "rho")
        phix = grad(phi, x, "terminal_cost")
        dx, du, dup, dlam = (ca.SX.sym(n, m) for n, m in (("dx", self.nx), ("du", self.nu), ("du_prev", self.nu),
                                                          ("dlam", self.nx)))
        dps, ddelta = ca.SX.sym("dp_stage", self.n_ps), ca.SX.sym("ddelta")
        sin_step = [x, u, ps, pg, delta]
        n_step = ["x", "u", "p_stage", "p_global", "delta"]
        out["qe_step"] = ca.Function("qe_step", sin_step, [xn], n_step, ["x_next"])
        wrt_s = ca.vertcat(x, u, ps, delta)
        seed_s = ca.vertcat(dx, du, dps, ddelta)
        out["qe_step_jvp"] = ca.Function(
            "qe_step_jvp", sin_step + [dx, du, dps, ddelta], [jtimes(xn, wrt_s, seed_s, "f")],
            n_step + ["dx", "du", "dp_stage", "ddelta"], ["dx_next"])
        sin_h = [x, u, up, lam, ps, pg, eps, delta]
        n_h = ["x", "u", "u_prev", "lam", "p_stage", "p_global", "eps", "delta"]
        out["qe_grad"] = ca.Function("qe_grad", sin_h, [Hx, Hu, Hup], n_h, ["H_x", "H_u", "H_up"])
        wrt_h = ca.vertcat(x, u, up, lam, ps, delta)
        seed_h = ca.vertcat(dx, du, dup, dlam, dps, ddelta)
        out["qe_grad_jvp"] = ca.Function(
            "qe_grad_jvp", sin_h + [dx, du, dup, dlam, dps, ddelta],
            [jtimes(Hx, wrt_h, seed_h, "f"), jtimes(Hu, wrt_h, seed_h, "stage_cost"),
             jtimes(Hup, wrt_h, seed_h, "rho")],
            n_h + ["dx", "du", "du_prev", "dlam", "dp_stage", "ddelta"], ["dH_x", "dH_u", "dH_up"])
        out["qe_phix"] = ca.Function("qe_phix", [x, ps, pg], [phix], ["x", "p_stage", "p_global"], ["phi_x"])
        out["qe_phix_jvp"] = ca.Function(
            "qe_phix_jvp", [x, ps, pg, dx, dps], [jtimes(phix, ca.vertcat(x, ps), ca.vertcat(dx, dps), "terminal_cost")],
            ["x", "p_stage", "p_global", "dx", "dp_stage"], ["dphi_x"])
        fx = ca.Function("f", [self.x, self.u, self.stage_symbols, self.p_global], [self.f])
        out["qe_xdot"] = ca.Function("qe_xdot", [x, u, ps, pg], [fx(x, u, ps, pg)],
                                     ["x", "u", "p_stage", "p_global"], ["xdot"])
        # Inequalities (for the fraction-to-boundary rule along the predicted states).
        hval = (ca.Function("h", [self.x, self.u, self.stage_symbols, self.p_global], [self.h])(x, u, ps, pg)
                if self.h is not None else ca.SX(0, 1))
        out["qe_h"] = ca.Function("qe_h", [x, u, ps, pg], [hval], ["x", "u", "p_stage", "p_global"], ["h"])
        err = (ca.Function("e", [self.x, self.stage_symbols, self.p_global], [self.tracking_error])(x, ps, pg)
               if self.tracking_error is not None else ca.SX(math.nan))
        if self.safe_input is not None:
            usafe = ca.Function("s", [self.p_global], [self.safe_input])(pg)
        else:
            usafe = ca.SX.zeros(self.nu, 1)
        usafe = ca.fmin(ca.fmax(usafe, ca.DM(self.u_min)), ca.DM(self.u_max))
        uinit = (ca.Function("ui", [self.stage_symbols, self.p_global], [self.initial_input])(ps, pg)
                 if self.initial_input is not None else usafe)
        out["qe_uinit"] = ca.Function("qe_uinit", [ps, pg], [uinit], ["p_stage", "p_global"], ["u"])
        out["qe_misc"] = ca.Function("qe_misc", [x, ps, pg], [err, usafe], ["x", "p_stage", "p_global"],
                                     ["error", "u_safe"])
        z = ca.SX.sym("z", self.nz)
        if self.lyapunov is not None:
            ly = self.lyapunov
            args = [self.x, ly.z, self.stage_symbols, self.p_global]
            V = ca.Function("V", args, [ly.V])(x, z, ps, pg)
            ua = ca.Function("ua", args, [ly.u_aux])(x, z, ps, pg)
            zd = ca.Function("zd", args, [ly.z_dot])(x, z, ps, pg) if self.nz else ca.SX(0, 1)
            zi = ca.Function("zi", [self.x, self.stage_symbols, self.p_global], [ly.z_init])(x, ps, pg)
            if ly.V_dot is not None:
                vd = ca.Function("vd", args + [self.u], [ly.V_dot])(x, z, ps, pg, u)
            else:
                vd = jtimes(V, x, fx(x, u, ps, pg), "lyapunov.V")
                if self.nz:
                    vd = vd + jtimes(V, z, zd, "lyapunov.V")
        else:
            V = ca.SX(0.0)
            ua = ca.SX.zeros(self.nu, 1)
            zd = ca.SX(0, 1)
            zi = ca.SX(0, 1)
            vd = ca.SX(0.0)
        out["qe_aux"] = ca.Function("qe_aux", [x, z, ps, pg], [ua, zd, V], ["x", "z", "p_stage", "p_global"],
                                    ["u_aux", "z_dot", "V"])
        out["qe_vdot"] = ca.Function("qe_vdot", [x, z, u, ps, pg], [vd], ["x", "z", "u", "p_stage", "p_global"],
                                     ["V_dot"])
        out["qe_zinit"] = ca.Function("qe_zinit", [x, ps, pg], [zi], ["x", "p_stage", "p_global"], ["z"])
        derived = (ca.Function("dg", [self.p_global], [self.derived_globals])(pg) if self.derived_globals is not None
                   else ca.SX(0, 1))
        out["qe_derive"] = ca.Function("qe_derive", [pg], [derived], ["p_global"], ["derived"])
        # The auxiliary law and both V̇ of the contraction check in one function, so that the work they share
        # (e.g. the pow calls of ζ_aux's u_nom) is done once per update: V̇ at u and at the auxiliary law
        # clipped to the box (fmin/fmax equal the engine's clip for every non-NaN u_aux; the engine falls
        # back to qe_vdot when the clipped law is not finite).
        vfun = ca.Function("vd", [x, z, u, ps, pg], [vd])
        ua_clip = ca.fmin(ca.fmax(ua, ca.DM(self.u_min)), ca.DM(self.u_max))
        out["qe_lyap"] = ca.Function(
            "qe_lyap", [x, z, u, ps, pg], [ua, zd, V, vd, vfun(x, z, ua_clip, ps, pg)],
            ["x", "z", "u", "p_stage", "p_global"], ["u_aux", "z_dot", "V", "V_dot", "V_dot_aux"])
        # The cost of one stage and of the end (numeric evaluation and tests; not in the C engine).
        du_ = u - up
        Lval = ca.Function("L", [self.x, self.u, self.stage_symbols, self.p_global], [self.stage_cost])(x, u, ps, pg)
        out["qe_stage_cost"] = ca.Function(
            "qe_stage_cost", [x, u, up, ps, pg, eps, delta],
            [d_in * (Lval + 0.5 * self.rho * ca.dot(du_, du_) + eps * self.barrier_expr(u)
                      - (eps * ca.sum1(relaxed_log(-hval, self.h_relaxation)) if self.h is not None else 0))],
            ["x", "u", "u_prev", "p_stage", "p_global", "eps", "delta"], ["cost"])
        out["qe_terminal_cost"] = ca.Function("qe_terminal_cost", [x, ps, pg], [phi], ["x", "p_stage", "p_global"],
                                              ["cost"])
        return out

    def functions(self) -> dict:
        """The per-stage CasADi Functions of the engine, by C name.

        Returns
        -------
        dict of str -> casadi.Function
            ``qe_step(x, u, ps, pg, δ) -> x_next``; ``qe_step_jvp`` its
            directional derivative in (x, u, ps, δ); ``qe_grad(x, u, u_prev, λ,
            ps, pg, ε, δ) -> (H_x, H_u, H_up)`` and ``qe_grad_jvp`` in (x, u,
            u_prev, λ, ps, δ); ``qe_grad_pre(ps, pg, ε, δ) -> c`` and ``qe_grad_c(x, u, u_prev, λ,
            ps, pg, ε, δ, c)``, qe_grad cut at its values that depend on (ps, pg, ε, δ) alone
            (:func:`quadmpc.engine.hoist.split_invariant`; the C engine calls these two); ``qe_phix(x, ps, pg)``, ``qe_phix_jvp``;
            ``qe_xdot(x, u, ps, pg)``; ``qe_h``; ``qe_misc -> (error,
            u_safe)``; ``qe_aux(x, z, ps, pg) -> (u_aux, ż, V)``; ``qe_vdot``;
            ``qe_zinit``; ``qe_uinit(ps, pg)``; ``qe_lyap(x, z, u, ps, pg) -> (u_aux, ż, V, V̇(u),
            V̇(clip(u_aux)))`` (qe_aux and both V̇ of the check in one function); ``qe_derive(pg) -> derived``
            (the derived global parameters, empty without); ``qe_stage_cost`` and ``qe_terminal_cost`` (not used
            by the C engine).
        """
        return dict(self._functions)

    def engine_functions(self) -> tuple:
        """The Functions the C engine calls, in a fixed order."""
        names = ("qe_step", "qe_step_jvp", "qe_grad_pre", "qe_grad_c", "qe_grad_jvp", "qe_phix", "qe_phix_jvp", "qe_xdot", "qe_h",
                 "qe_misc", "qe_aux", "qe_vdot", "qe_zinit", "qe_uinit", "qe_lyap", "qe_derive")
        fs = self._functions
        return tuple(fs[n] for n in names)

    def key(self) -> str:
        """Stable text identifying the description (its functions' serialisations and fields)."""
        h = hashlib.sha256()
        for f in self.engine_functions():
            h.update(f.serialize().encode())
        h.update(repr((self.name, self.nx, self.nu, self.n_ps, self.n_pg, self.n_derived, self.nh, self.nz, self.u_min, self.u_max,
                       self.discretization, self.rho, self.barrier, self.h_relaxation, self.growing)).encode())
        if self.constraint_formulation != "barrier":  # the barrier's key as it always was
            h.update(repr(("constraint_formulation", self.constraint_formulation)).encode())
        return f"OcpDescription({self.name}, {h.hexdigest()[:32]})"
