"""The quadrotor's optimal control problem (paper P1–P3): the one home of its model and cost expressions.

An :class:`Ocp` is a frozen description: weights, smoothing, bounds, barrier,
horizon, discretisation, vehicle and reference. It compiles nothing.

One home: the module functions :func:`net_force`,
:func:`prediction_rate` (the prediction model), :func:`reference_input` (the
reference feed-forward u_r), :func:`tracking_cost` (the stage cost) and
:func:`terminal_cost` are the only statement of the quadrotor OCP's
expressions; the log barrier of the box is the engine's
(:func:`quadmpc.engine.description.box_barrier`). Both users call them:

* :func:`quadmpc.quadrotor.description.quadrotor_description`, the engine
  description the C/GMRES controllers compile, with runtime parameters (mass,
  weights, bias, drag and the reference samples as symbols);
* the methods of :class:`Ocp`, with the description's numbers as constants and
  the reference's closed form in t0: the condensed cost ``J`` of the IPOPT
  baseline (:mod:`quadmpc.quadrotor.solvers.ipopt`), and the discrete
  Hamiltonian, sweeps and residual ``F`` that the tests use as an independent
  check of the engine's generic sweeps.

The expressions are written in the engine description's form (``½ Σ Q_j e_j²``,
``u · (1/m)``), so that the generated C is the same bits as before.

Conventions
-----------
Decision variable ``U = [u_0; …; u_{N−1}]`` (3N,), world force in N.
Parameters: ``x0`` (6,) state [p; v] in m, m/s; ``t0`` (s); ``u_prev`` (3,)
the input applied at the previous update (N); ``eps`` the barrier weight.

    J(U) = Σ_i [½‖x_i − x_r,i‖²_Q + ½‖u_i − u_r,i‖²_R + ½ρ‖u_i − u_{i−1}‖² + ε B(u_i)] δ
           + ½‖x_N − x_r,N‖²_P

The discrete Hamiltonian of stage i is ``H_i = δ L_i(x_i, u_i, u_{i−1}) +
λ_{i+1}ᵀ Φ(x_i, u_i)`` with Φ the one-step model (Euler: ``x + f δ``, so
``λ_i = λ_{i+1} + δ (L_x + f_xᵀ λ_{i+1})`` is the paper's eq. 13). The
smoothing term couples neighbouring inputs, so the stationarity condition of
``u_i`` is ``∂H_i/∂u_i + ∂H_{i+1}/∂u_{prev}``: the Hamiltonian of the system
augmented with the previous input as a state. With it, ``F = ∇_U J`` exactly.
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType
from typing import ClassVar, Mapping

import casadi as ca
import numpy as np

from quadmpc.engine.description import box_barrier
from quadmpc.engine.names import DISCRETIZATIONS
from quadmpc.quadrotor.model import discretize
from quadmpc.quadrotor.params import PAPER_Q, PAPER_R, VehicleParams
from quadmpc.quadrotor.references import Lissajous, Reference
from quadmpc.engine.validation import Flag, InstanceOf, Int, OneOf, OrNone, Real, Spec, Vector, check_fields

PAPER_P = (110.0, 130.0, 100.0, 300.0, 80.0, 40.0)
CONTROL_COST_MODES = ("deviation", "absolute")


def net_force(u, x, drag=None):
    """The force the prediction model accelerates with, ``u − D∘v`` (3, 1) N; ``u`` itself without drag.

    Parameters
    ----------
    u : (3, 1) world force in N.
    x : (6, 1) state [p; v] in m, m/s.
    drag : (3, 1) linear drag D in N·s/m (world axes), or None (no term).
    """
    return u if drag is None else u - drag * x[3:6]


def prediction_rate(x, force, inv_mass, gravity: float, bias=None):
    """The prediction model ``ẋ = [v; F/m − g e3 + d]`` (6, 1) in m/s, m/s² (CasADi).

    Parameters
    ----------
    x : (6, 1) state [p; v] in m, m/s.
    force : (3, 1) net force F in N (:func:`net_force`).
    inv_mass : float or SX scalar
        1/m in 1/kg (multiplied, not divided: see ``OcpDescription.derived_globals``).
    gravity : float
        g in m/s².
    bias : (3, 1) acceleration bias d in m/s², or None (no term).
    """
    acc = force * inv_mass - ca.DM([0.0, 0.0, gravity])
    return ca.vertcat(x[3:6], acc if bias is None else acc + bias)


def reference_input(mass, a_r, gravity: float, bias=None, drag=None, v_r=None):
    """The reference feed-forward ``u_r = m(a_r + g e3 − d) + D∘v_r`` (3, 1) N: the force that follows
    the reference under the prediction model (bias and drag terms only when given)."""
    u_r = mass * (a_r + ca.DM([0.0, 0.0, gravity]))
    if bias is not None:
        u_r = u_r - mass * bias
    if drag is not None:
        u_r = u_r + drag * v_r
    return u_r


def tracking_cost(x, u, x_r, u_r, Q, R):
    """The stage cost ``½‖x − x_r‖²_Q + ½‖u − u_r‖²_R`` per unit time, Q (6,) and R (3,) diagonal.

    Written ``½ Σ Q_j e_j²`` rather than ``½ eᵀ(Q∘e)``: the same cost, but its AD gradient is Q∘e directly
    instead of ½(Q∘e) + ½(Q∘e) (about 6 % of an engine update at N = 10).
    """
    ex = x - x_r
    eu = u - u_r
    return 0.5 * ca.dot(Q, ex * ex) + 0.5 * ca.dot(R, eu * eu)


def terminal_cost(x, x_r, P):
    """The terminal cost ``φ = ½‖x_N − x_r,N‖²_P``, P (6,) diagonal (written as :func:`tracking_cost`)."""
    ex = x - x_r
    return 0.5 * ca.dot(P, ex * ex)


@dataclasses.dataclass(frozen=True)
class Ocp:
    """Description of the tracking OCP (paper §3; choices in docs/interpretations.md).

    Parameters
    ----------
    horizon : int
        Number of shooting intervals N, default 10, range [1, 500] (the engine's range).
    step : float
        Shooting interval δ in s, default 0.1, range (0, 10].
    first_step : float or None
        Length δ_0 of the *first* interval in s (beyond the paper); None
        (default) = ``step``, the uniform grid. With updates faster than δ
        set it to the update period Δt: then u_0 is the input of exactly the
        time it is applied, instead of the mean input of [t, t + δ] applied
        for Δt only (a δ/2 lead). Stages 1..N−1 keep δ. Range (0, step].
    Q : tuple of 6 float
        Stage state weights on [p; v] error, default ``diag(100, 100, 320, 300, 340, 160)``, each ≥ 0.
    R : tuple of 3 float
        Stage input weights, default ``diag(1, 1, 1)``, each > 0.
    P : tuple of 6 float
        Terminal weights, default ``diag(110, 130, 100, 300, 80, 40)``, each ≥ 0.
    rho : float
        Control-increment smoothing weight ρ in 1/N² per s (paper ϑ), default 1, range [0, 1e6].
    control_cost : {"deviation", "absolute"}
        ``deviation`` penalises ``u − m(a_r + g e3)`` (no steady-state
        offset, default); ``absolute`` penalises ``u`` (the paper's literal ‖u‖²_R).
    u_min, u_max : tuple of 3 float
        Box bounds on the world force in N, default ``(−8, −8, 2)`` and
        ``(8, 8, 22)``; ``u_min < u_max`` and the hover force must lie strictly inside.
    barrier : bool
        Enforce the box through the log barrier ε B(u) (default True). When
        False, the bounds are enforced only by clipping the applied input.
    discretization : {"euler", "rk4"}
        One-step prediction model, default ``euler`` (paper eq. 11).
    params : VehicleParams
        Vehicle of the prediction model.
    reference : Reference
        Trajectory to track, default the paper's lissajous.
    """

    horizon: int = 10
    step: float = 0.1
    first_step: float | None = None
    Q: tuple = PAPER_Q
    R: tuple = PAPER_R
    P: tuple = PAPER_P
    rho: float = 1.0
    control_cost: str = "deviation"
    u_min: tuple = (-8.0, -8.0, 2.0)
    u_max: tuple = (8.0, 8.0, 22.0)
    barrier: bool = True
    discretization: str = "euler"
    params: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    reference: Reference = dataclasses.field(default_factory=Lissajous)

    # One declaration of each field's type and range (quadmpc.engine.validation): bools and
    # strings are never numbers, only True/False is a flag, NaN is never valid.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "horizon": Int(lo=1, hi=500),
        "step": Real(lo=0.0, hi=10.0, lo_open=True, unit="s"),
        "first_step": OrNone(Real(lo=0.0, hi=10.0, lo_open=True, unit="s")),
        "rho": Real(lo=0.0, hi=1e6, unit="1/(N² s)"),
        "Q": Vector(Real(lo=0.0), 6),
        "R": Vector(Real(lo=0.0, lo_open=True), 3),
        "P": Vector(Real(lo=0.0), 6),
        "control_cost": OneOf(CONTROL_COST_MODES),
        "u_min": Vector(Real(), 3),
        "u_max": Vector(Real(), 3),
        "barrier": Flag(),
        "discretization": OneOf(DISCRETIZATIONS),
        "params": InstanceOf(VehicleParams),
        "reference": InstanceOf(Reference),
    })

    def __post_init__(self):
        check_fields(self, **self.FIELD_SPECS)
        if self.first_step is not None and self.first_step > self.step:
            raise ValueError(f"Ocp.first_step (δ_0) must be None or in (0, step] = (0, {self.step:g}] s, "
                             f"got {self.first_step!r}")
        lo, hi = self.u_min, self.u_max
        if any(a >= b for a, b in zip(lo, hi)):
            raise ValueError(f"Ocp: u_min must be < u_max component-wise, got u_min={lo}, u_max={hi}")
        hover = self.params.hover_force
        if not (lo[0] < 0.0 < hi[0] and lo[1] < 0.0 < hi[1] and lo[2] < hover < hi[2]):
            raise ValueError(
                f"the hover force (0, 0, {hover:.4g}) N must lie strictly inside the box "
                f"u_min={lo}, u_max={hi}"
            )

    # ------------------------------------------------------------------ sizes
    @property
    def uniform(self) -> bool:
        """True when every interval lasts ``step`` (``first_step`` None or equal to it)."""
        return self.first_step is None or self.first_step == self.step

    @property
    def steps(self) -> tuple:
        """Interval lengths (δ_0, δ, …, δ) in s, N entries."""
        d0 = self.step if self.uniform else self.first_step
        return (d0,) + (self.step,) * (self.horizon - 1)

    def stage_times(self) -> np.ndarray:
        """Offsets of the stage starts from t0, (N+1,) s: iδ on the uniform grid, δ_0 + (i−1)δ otherwise."""
        i = np.arange(self.horizon + 1)
        if self.uniform:
            return i * self.step
        return np.where(i == 0, 0.0, self.first_step + (i - 1) * self.step)

    @property
    def nu(self) -> int:
        """Length of U: 3N."""
        return 3 * self.horizon

    def replace(self, **changes) -> "Ocp":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def vehicle_settings(self) -> dict:
        """The settings a vehicle sets (weights, box, model mass and inertia), JSON-serialisable, for results.

        ``Q``, ``R``, ``P`` (as given), ``u_min``, ``u_max`` (N), ``mass`` (kg), ``inertia`` (kg·m²).
        """
        return {"Q": [float(v) for v in self.Q], "R": [float(v) for v in self.R], "P": [float(v) for v in self.P],
                "u_min": [float(v) for v in self.u_min], "u_max": [float(v) for v in self.u_max],
                "mass": float(self.params.mass), "inertia": [float(v) for v in self.params.inertia]}

    def key(self) -> str:
        """Stable text of the description (used in kernel names and hashes)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "reference"}
        return f"Ocp({fields!r}, reference={self.reference.key()})"

    # ------------------------------------------------------------ pieces
    @property
    def n_ref(self) -> int:
        """Length of the reference-sample vector R: 6(N+1) + 3N."""
        return 6 * (self.horizon + 1) + 3 * self.horizon

    def _reference_stage(self, t):
        """x_r (6,) and u_r (3,) at time t (CasADi)."""
        p, v, a, _ = self.reference.casadi(t)
        xr = ca.vertcat(p, v)
        if self.control_cost == "deviation":
            ur = reference_input(self.params.mass, a, self.params.gravity)
        else:
            ur = ca.DM.zeros(3, 1)
        return xr, ur

    def reference_samples_expr(self, t0):
        """R(t0) = [x_r,0; …; x_r,N; u_r,0; …; u_r,N−1] (9N+6,) and dR/dt0.

        The residual takes the reference through these samples, so that one
        update evaluates the (trigonometric) reference once, not once per
        GMRES product.
        """
        N = self.horizon
        offsets = self.stage_times()
        xs, us = [], []
        for i in range(N + 1):
            xr, ur = self._reference_stage(t0 + (i * self.step if self.uniform else float(offsets[i])))
            xs.append(xr)
            if i < N:
                us.append(ur)
        R = ca.vertcat(*xs, *us)
        return R, ca.jacobian(R, t0)

    def _split_reference(self, R):
        N = self.horizon
        xr = [R[6 * i: 6 * i + 6] for i in range(N + 1)]
        off = 6 * (N + 1)
        ur = [R[off + 3 * i: off + 3 * i + 3] for i in range(N)]
        return xr, ur

    def barrier_expr(self, u):
        """B(u) = −Σ_j [ln(u_j − u_min,j) + ln(u_max,j − u_j)] (0 when the barrier is off): the engine's."""
        return box_barrier(u, self.u_min, self.u_max, self.barrier)

    def stage_cost(self, x, u, u_prev, xr, ur, eps):
        """L(x, u, u_prev; x_r, u_r) per unit time (before the δ weighting): :func:`tracking_cost`,
        the smoothing ½ρ‖u − u_prev‖² and the barrier ε B(u)."""
        du = u - u_prev
        return (
            tracking_cost(x, u, xr, ur, ca.DM(self.Q), ca.DM(self.R))
            + 0.5 * self.rho * ca.dot(du, du)
            + eps * self.barrier_expr(u)
        )

    def terminal_cost(self, x, xr):
        """φ(x_N) = ½‖x_N − x_r,N‖²_P (:func:`terminal_cost`)."""
        return terminal_cost(x, xr, ca.DM(self.P))

    def model_step(self, x, u, step=None):
        """One-step prediction Φ(x, u) over ``step`` (s; default δ) of :func:`prediction_rate`."""
        h = self.step if step is None else step
        inv_mass = 1.0 / self.params.mass

        def rate(xx, uu):
            return prediction_rate(xx, net_force(uu, xx), inv_mass, self.params.gravity)

        return discretize(rate, x, u, h, self.discretization)

    def symbols(self):
        """Fresh SX symbols (U, x0, t0, u_prev, eps)."""
        return (
            ca.SX.sym("U", self.nu),
            ca.SX.sym("x0", 6),
            ca.SX.sym("t0"),
            ca.SX.sym("u_prev", 3),
            ca.SX.sym("eps"),
        )

    def hamiltonian_functions(self, step=None):
        """``(H, H_x, H_u, H_up)`` of the discrete Hamiltonian as CasADi Functions.

        ``H(x, u, u_prev, lam, x_r, u_r, eps) = δ L + λᵀ Φ(x, u)`` for an
        interval of ``step`` s (default δ); the three gradient functions take
        the same inputs.
        """
        h = self.step if step is None else step
        x = ca.SX.sym("x", 6)
        u = ca.SX.sym("u", 3)
        up = ca.SX.sym("u_prev", 3)
        lam = ca.SX.sym("lam", 6)
        xr = ca.SX.sym("x_r", 6)
        ur = ca.SX.sym("u_r", 3)
        eps = ca.SX.sym("eps")
        H = h * self.stage_cost(x, u, up, xr, ur, eps) + ca.dot(lam, self.model_step(x, u, h))
        args = [x, u, up, lam, xr, ur, eps]
        names = ["x", "u", "u_prev", "lam", "x_r", "u_r", "eps"]
        return (
            ca.Function("H", args, [H], names, ["H"]),
            ca.Function("H_x", args, [ca.gradient(H, x)], names, ["H_x"]),
            ca.Function("H_u", args, [ca.gradient(H, u)], names, ["H_u"]),
            ca.Function("H_up", args, [ca.gradient(H, up)], names, ["H_up"]),
        )

    def residual_expr_samples(self, U, x0, R, u_prev, eps):
        """F (3N,) from reference samples R (see :meth:`reference_samples_expr`)."""
        N = self.horizon
        _, H_x, H_u, H_up = self.hamiltonian_functions()
        # Stage 0 of a non-uniform grid has its own interval δ_0.
        _, H0_x, H0_u, H0_up = (self.hamiltonian_functions(self.first_step) if not self.uniform
                                else (None, H_x, H_u, H_up))
        Hx = [H0_x] + [H_x] * (N - 1)
        Hu = [H0_u] + [H_u] * (N - 1)
        Hup = [H0_up] + [H_up] * (N - 1)
        steps = self.steps
        xr, ur = self._split_reference(R)
        us = [U[3 * i: 3 * i + 3] for i in range(N)]
        ups = [u_prev] + us[:-1]
        xs = [x0]
        for i in range(N):  # forward sweep, eq. (11)
            xs.append(self.model_step(xs[i], us[i], steps[i]))
        lam = [None] * (N + 1)
        xN = ca.SX.sym("xN", 6)
        xrN = ca.SX.sym("xrN", 6)
        dphi = ca.Function("phi_x", [xN, xrN], [ca.gradient(self.terminal_cost(xN, xrN), xN)])
        lam[N] = dphi(xs[N], xr[N])  # eq. (12)
        for i in range(N - 1, -1, -1):  # backward sweep, eq. (13)
            lam[i] = Hx[i](xs[i], us[i], ups[i], lam[i + 1], xr[i], ur[i], eps)
        F = []
        for i in range(N):  # stationarity, eq. (14), with the smoothing coupling
            g = Hu[i](xs[i], us[i], ups[i], lam[i + 1], xr[i], ur[i], eps)
            if i + 1 < N:
                g = g + Hup[i + 1](xs[i + 1], us[i + 1], ups[i + 1], lam[i + 2], xr[i + 1], ur[i + 1], eps)
            F.append(g)
        return ca.vertcat(*F)

    def residual_expr(self, U, x0, t0, u_prev, eps):
        """F(U, x0, t0, u_prev, eps) (3N,) by the forward and backward sweeps."""
        R, _ = self.reference_samples_expr(t0)
        return self.residual_expr_samples(U, x0, R, u_prev, eps)

    def cost_expr(self, U, x0, t0, u_prev, eps):
        """Condensed cost J(U; x0, t0, u_prev, eps), scalar."""
        N = self.horizon
        steps = self.steps
        R, _ = self.reference_samples_expr(t0)
        xr, ur = self._split_reference(R)
        x = x0
        up = u_prev
        J = 0
        for i in range(N):
            u = U[3 * i: 3 * i + 3]
            J = J + steps[i] * self.stage_cost(x, u, up, xr[i], ur[i], eps)
            x = self.model_step(x, u, steps[i])
            up = u
        return J + self.terminal_cost(x, xr[N])

    def residual_function(self) -> ca.Function:
        """``F(U, x0, t0, u_prev, eps) -> F`` (3N,)."""
        U, x0, t0, up, eps = self.symbols()
        return ca.Function("F", [U, x0, t0, up, eps], [self.residual_expr(U, x0, t0, up, eps)],
                           ["U", "x0", "t0", "u_prev", "eps"], ["F"])

    def residual_pieces(self):
        """``(F, F_jvp, F_U)`` CasADi Functions with the time t0 as parameter.

        ``F_jvp(U, x0, t0, u_prev, eps, dU, dx0, dt0, du_prev)`` is the exact
        directional derivative of F (forward-mode AD); ``F_U`` the dense
        Jacobian ∂F/∂U (3N, 3N) for Newton steps.
        """
        U, x0, t0, up, eps = self.symbols()
        F = self.residual_expr(U, x0, t0, up, eps)
        dU = ca.SX.sym("dU", self.nu)
        dx = ca.SX.sym("dx0", 6)
        dt = ca.SX.sym("dt0")
        dup = ca.SX.sym("du_prev", 3)
        jvp = ca.jtimes(F, ca.vertcat(U, x0, t0, up), ca.vertcat(dU, dx, dt, dup))
        names = ["U", "x0", "t0", "u_prev", "eps"]
        return (
            ca.Function("F", [U, x0, t0, up, eps], [F], names, ["F"]),
            ca.Function("F_jvp", [U, x0, t0, up, eps, dU, dx, dt, dup], [jvp],
                        names + ["dU", "dx0", "dt0", "du_prev"], ["jvp"]),
            ca.Function("F_U", [U, x0, t0, up, eps], [ca.densify(ca.jacobian(F, U))], names, ["F_U"]),
        )

    def sampled_pieces(self):
        """Kernel functions with the reference as samples R.

        Returns ``(ref, ref_dot, F_r, F_r_jvp)``: ``ref(t0) -> R``, ``ref_dot(t0) -> dR/dt0``;
        ``F_r(U, x0, R, u_prev, eps) -> F``; ``F_r_jvp(U, x0, R, u_prev, eps,
        dU, dx0, dR, du_prev) -> jvp`` (forward-mode AD).
        """
        U, x0, t0, up, eps = self.symbols()
        R_expr, Rdot_expr = self.reference_samples_expr(t0)
        R = ca.SX.sym("R", self.n_ref)
        F = self.residual_expr_samples(U, x0, R, up, eps)
        dU = ca.SX.sym("dU", self.nu)
        dx = ca.SX.sym("dx0", 6)
        dR = ca.SX.sym("dR", self.n_ref)
        dup = ca.SX.sym("du_prev", 3)
        jvp = ca.jtimes(F, ca.vertcat(U, x0, R, up), ca.vertcat(dU, dx, dR, dup))
        names = ["U", "x0", "R", "u_prev", "eps"]
        return (
            ca.Function("ref", [t0], [R_expr], ["t0"], ["R"]),
            ca.Function("ref_dot", [t0], [Rdot_expr], ["t0"], ["Rdot"]),
            ca.Function("F_r", [U, x0, R, up, eps], [F], names, ["F"]),
            ca.Function("F_r_jvp", [U, x0, R, up, eps, dU, dx, dR, dup], [jvp],
                        names + ["dU", "dx0", "dR", "du_prev"], ["jvp"]),
        )

    def feedforward(self, t0: float) -> np.ndarray:
        """The reference input sequence m(a_r + g e3) clipped strictly inside the box, (3N,) N."""
        ts = t0 + (self.step * np.arange(self.horizon) if self.uniform else self.stage_times()[:-1])
        u = self.reference.feedforward_force(ts, self.params).reshape(self.horizon, 3)
        return project_inside(u.reshape(-1), self)


def interior_margin(ocp: Ocp) -> np.ndarray:
    """Distance kept from the bounds by projected iterates: 1e-6 of the box width, (3,) N."""
    return 1e-6 * (np.asarray(ocp.u_max) - np.asarray(ocp.u_min))


def project_inside(U: np.ndarray, ocp: Ocp) -> np.ndarray:
    """Pull every input of U (3N,) strictly inside the box (returns a new array)."""
    m = interior_margin(ocp)
    lo = np.tile(np.asarray(ocp.u_min) + m, ocp.horizon)
    hi = np.tile(np.asarray(ocp.u_max) - m, ocp.horizon)
    return np.minimum(np.maximum(U, lo[: U.size]), hi[: U.size])
