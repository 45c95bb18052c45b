"""Example: the full-dynamics quadrotor with the four rotor thrusts as bounded inputs (12 states).

The paper's vehicle (:class:`quadmpc.quadrotor.params.VehicleParams`: m = 1.12 kg,
I = diag(0.01, 0.0082, 0.0148) kg·m², g = 9.81 m/s²) as a rigid body in
Newton–Euler form with body rates (the same physics as the paper's eqs. 1–2,
whose ``J(Θ) Θ̈ + C Θ̇ = τ`` is this body in Euler-rate coordinates; the
body-rate form has a third of the operations). State ``x = [p, v, Θ, ω]``
(m, m/s, ZYX Euler angles rad, body rates rad/s); input
``u = [f_1, f_2, f_3, f_4]``, the rotor thrusts in N, ``0 ≤ f_i ≤ f_max``.

Rotor layout (the paper gives none; documented choice): "+" configuration,
rotor 1 on the body +x arm, 2 on +y, 3 on −x, 4 on −y, each at
``arm_length`` from the centre; rotors 1 and 3 spin so that their drag
torque is ``+κ f`` about body z, rotors 2 and 4 ``−κ f``. So the collective
thrust and the body torque are::

    f = f_1 + f_2 + f_3 + f_4
    τ_b = [l (f_2 − f_4),  l (f_3 − f_1),  κ (f_1 − f_2 + f_3 − f_4)]

    ṗ = v,   v̇ = R(Θ) e3 f/m − g e3,   Θ̇ = W(Θ)⁻¹ ω,   I ω̇ = τ_b − ω × I ω

The mass is a global runtime parameter (a heavier
vehicle compiles nothing); the reference sample ``[p_r, v_r, a_r]`` at the
stage time is the per-stage parameter. The reference attitude and thrusts
are those of the feed-forward acceleration (the paper's Remark 2 with ψ_d = 0):
``U_a = a_r + g e3``, ``φ_r = arcsin(−U_a,2/‖U_a‖)``,
``θ_r = arctan(U_a,1/U_a,3)``, ``f_r = m‖U_a‖/4`` per rotor. Stage cost
``½‖x − x_r‖²_Q + ½‖u − u_r‖²_R``, terminal ``½‖x_N − x_r,N‖²_P``.
"""

from __future__ import annotations

import dataclasses
import sys

import casadi as ca
import numpy as np

from quadmpc.engine.description import OcpDescription
from quadmpc.engine.closed_loop import ClosedLoopProblem
from quadmpc.quadrotor.model import rotation_matrix
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.references import Lissajous, Reference
from quadmpc.examples.settings import POSITIVE, ExampleSettings
from quadmpc.engine.validation import OrNone, Real, Vector

__all__ = [
    "NAME", "QuadrotorSettings", "description", "problem", "stage_parameters", "rotor_map", "figure",
    "default_settings", "engine_settings", "metrics", "simulate", "position_rmse",
]

NAME = "quadrotor"
#: Diagonal state weights on [p, v, Θ, ω] (the paper's Q on p, v).
DEFAULT_Q = (100.0, 100.0, 320.0, 300.0, 340.0, 160.0, 2.0, 2.0, 2.0, 0.1, 0.1, 0.1)
#: Diagonal terminal weights (the paper's P on p, v).
DEFAULT_P = (110.0, 130.0, 100.0, 300.0, 80.0, 40.0, 2.0, 2.0, 2.0, 0.1, 0.1, 0.1)


@dataclasses.dataclass(frozen=True)
class QuadrotorSettings(ExampleSettings):
    """The 12-state quadrotor example (vehicle, rotors, OCP and run).

    Parameters
    ----------
    params : VehicleParams
        Mass (kg; the prediction's mass is a runtime parameter), gravity, inertia; default the paper's.
    arm_length : float
        l, centre to rotor, in m, default 0.17, range (0, 10].
    yaw_coefficient : float
        κ, rotor drag torque per thrust, in m, default 0.016, range (0, 1].
    thrust_max : float
        f_max per rotor in N, default 6 (thrust-to-weight 2.2), range (m g / 4, 1e4].
    Q, P : tuple of 12 float
        Stage and terminal weights on [p, v, Θ, ω], defaults :data:`DEFAULT_Q`, :data:`DEFAULT_P`; each in [0, 1e6].
    R : tuple of 4 float
        Weights on the rotor-thrust deviations (1/N² per s), default (1, 1, 1, 1), each in (0, 1e6].
    reference : Reference
        Trajectory, default the paper's lissajous.
    horizon : int
        N, default 50, range [1, 500].
    step : float
        Shooting interval δ in s, default 0.01 (horizon T = N δ = 0.5 s), range (0, 1]; with
        ``horizon_growth`` the δ of the full horizon (T_f = N δ).
    horizon_growth : float or None
        α of the growing horizon ``T(t) = N δ (1 − e^{−αt})`` of the C/GMRES literature, in 1/s
        (δ(t) = T(t)/N; the OCP starts from a horizon of ~0 and the continuation follows its solution as
        it grows); default None = the fixed δ = ``step``; range (0, 1e3].
    dt : float
        Control period Δt in s, default 0.005, range (0, step].
    duration : float
        Run length in s, default 3 (climb from X0 and settle onto the lissajous), range (0, 1e4].
    discretization : {"euler", "rk4"}
        One-step model, default ``rk4``.
    x0 : tuple of 12 float
        Initial state, default the paper's X0 = [0.1, 0.01, 0.01] m at rest, level.
    """

    params: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    arm_length: float = 0.17
    yaw_coefficient: float = 0.016
    thrust_max: float = 6.0
    Q: tuple = DEFAULT_Q
    R: tuple = (1.0, 1.0, 1.0, 1.0)
    P: tuple = DEFAULT_P
    reference: Reference = dataclasses.field(default_factory=Lissajous)
    horizon: int = 50
    step: float = 0.01
    dt: float = 0.005
    duration: float = 3.0
    horizon_growth: float | None = None
    discretization: str = "rk4"
    x0: tuple = (0.1, 0.01, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        pos = POSITIVE
        if not isinstance(self.params, VehicleParams):
            raise ValueError("QuadrotorSettings.params must be a VehicleParams")
        if not isinstance(self.reference, Reference):
            raise ValueError("QuadrotorSettings.reference must be a quadmpc.quadrotor.references.Reference")
        hover = self.params.hover_force / 4.0
        self.check(
            12,
            arm_length=Real(hi=10.0, unit="m", **pos),
            yaw_coefficient=Real(hi=1.0, unit="m", **pos),
            thrust_max=Real(lo=hover, hi=1e4, lo_open=True, unit="N"),
            Q=Vector(Real(lo=0.0, hi=1e6), 12),
            R=Vector(Real(hi=1e6, **pos), 4),
            P=Vector(Real(lo=0.0, hi=1e6), 12),
            horizon_growth=OrNone(Real(hi=1e3, unit="1/s", **pos)),
        )


def rotor_map(settings: QuadrotorSettings) -> np.ndarray:
    """The (4, 4) matrix M with ``[f; τ_b] = M [f_1; f_2; f_3; f_4]`` (N, N·m)."""
    l, k = settings.arm_length, settings.yaw_coefficient
    return np.array([[1.0, 1.0, 1.0, 1.0],
                     [0.0, l, 0.0, -l],
                     [-l, 0.0, l, 0.0],
                     [k, -k, k, -k]])


def dynamics(x, u, mass, settings: QuadrotorSettings):
    """ẋ (12, 1) of the rigid body under rotor thrusts u (4,), with a (symbolic) mass in kg.

    Newton–Euler with body rates: ``ṗ = v``, ``v̇ = R(Θ) e3 f / m − g e3``,
    ``Θ̇ = W(Θ)⁻¹ ω``, ``I ω̇ = τ_b − ω × I ω`` (singular at θ = ±π/2, as any
    ZYX Euler-angle model).
    """
    p = settings.params
    theta, omega = x[6:9], x[9:12]
    phi, tht = theta[0], theta[1]
    wrench = ca.mtimes(ca.DM(rotor_map(settings)), u)
    thrust, tau_b = wrench[0], wrench[1:4]
    sf, cf, ct, tt = ca.sin(phi), ca.cos(phi), ca.cos(tht), ca.tan(tht)
    w_inv = ca.vertcat(ca.horzcat(1.0, sf * tt, cf * tt),
                       ca.horzcat(0.0, cf, -sf),
                       ca.horzcat(0.0, sf / ct, cf / ct))
    inertia = ca.DM(p.inertia)
    accel = rotation_matrix(theta)[:, 2] * thrust / mass - ca.DM([0.0, 0.0, p.gravity])
    omega_dot = (tau_b - ca.cross(omega, inertia * omega)) / inertia
    return ca.vertcat(x[3:6], accel, ca.mtimes(w_inv, omega), omega_dot)


def description(settings: QuadrotorSettings | None = None) -> OcpDescription:
    """The tracking OCP (per stage: ``[p_r, v_r, a_r]`` (9); global: ``[mass]`` (kg))."""
    s = settings if settings is not None else QuadrotorSettings()
    g = s.params.gravity
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 4)
    ref = ca.SX.sym("ref", 9)
    pg = ca.SX.sym("mass", 1)
    m = pg[0]
    ua = ref[6:9] + ca.DM([0.0, 0.0, g])
    na = ca.norm_2(ua)
    phi_r = ca.asin(-ua[1] / na)
    theta_r = ca.atan2(ua[0], ua[2])
    xr = ca.vertcat(ref[0:6], phi_r, theta_r, 0.0, 0.0, 0.0, 0.0)
    ur = ca.repmat(m * na / 4.0, 4, 1)
    ex = x - xr
    eu = u - ur
    L = 0.5 * ca.dot(ex, ca.DM(s.Q) * ex) + 0.5 * ca.dot(eu, ca.DM(s.R) * eu)
    phi = 0.5 * ca.dot(ex, ca.DM(s.P) * ex)
    if s.horizon_growth is None:
        grid = dict(step=s.step)
    else:
        grid = dict(step=None, horizon_length=s.horizon * s.step, alpha=s.horizon_growth)
    return OcpDescription(
        name=NAME, x=x, u=u, p_stage=ref, p_global=pg, f=dynamics(x, u, m, s), stage_cost=L, terminal_cost=phi,
        u_min=(0.0,) * 4, u_max=(s.thrust_max,) * 4, discretization=s.discretization, horizon=s.horizon,
        tracking_error=ca.norm_2(ex[0:3]), safe_input=ca.repmat(m * g / 4.0, 4, 1), **grid,
    )


def stage_parameters(settings: QuadrotorSettings, times) -> np.ndarray:
    """Reference samples ``[p_r, v_r, a_r]`` at ``times`` (n,) s, shape (n, 9) (m, m/s, m/s²)."""
    smp = settings.reference.evaluate(np.asarray(times, dtype=float).reshape(-1))
    return np.hstack([np.atleast_2d(smp.p), np.atleast_2d(smp.v), np.atleast_2d(smp.a)])


def problem(settings: QuadrotorSettings | None = None, desc: OcpDescription | None = None) -> ClosedLoopProblem:
    """The closed-loop run: the plant is the same rigid body with the settings' mass."""
    s = settings if settings is not None else QuadrotorSettings()
    hover = s.params.hover_force / 4.0
    return ClosedLoopProblem(
        description=desc if desc is not None else description(s), x0=s.x0, duration=s.duration, dt=s.dt,
        stage_parameters=lambda times: stage_parameters(s, times), p_global=(s.params.mass,), substeps=5,
        u_prev=(hover,) * 4,
    )


def position_rmse(result, settings: QuadrotorSettings | None = None, after: float = 0.0) -> float:
    """Position RMSE against the reference at the controller instants with t ≥ ``after`` s, m."""
    s = settings if settings is not None else QuadrotorSettings()
    t = result.t[:-1]
    keep = t >= after
    ref = stage_parameters(s, t[keep])[:, 0:3]
    err = result.x[:-1][keep, 0:3] - ref
    return float(np.sqrt(np.mean(np.sum(err * err, axis=1)))) if err.size else float("nan")


def figure(results, settings: QuadrotorSettings | None = None):
    """Position against the reference, attitude and rotor thrusts of one or more runs; a Figure."""
    from matplotlib.figure import Figure

    s = settings if settings is not None else QuadrotorSettings()
    results = results if isinstance(results, (list, tuple)) else [results]
    from matplotlib.lines import Line2D

    fig = Figure(figsize=(10, 8.6), constrained_layout=True)
    ax = fig.subplots(3, 1, sharex=True)
    t_end = max(r.t[-1] for r in results)
    tr = np.linspace(0.0, t_end, 400)
    ref = stage_parameters(s, tr)
    # One colour per component (axis, angle, rotor), one line style per solver: 2 × 4 thrusts told apart.
    styles = ("-", "--", "-.", ":")
    for j in range(3):
        ax[0].plot(tr, ref[:, j], color=f"C{j}", ls=":", lw=1.0)
    for i, r in enumerate(results):
        ls = styles[i % len(styles)]
        for j in range(3):
            ax[0].plot(r.t, r.x[:, j], color=f"C{j}", ls=ls, label=f"{r.solver} {'xyz'[j]}")
            ax[1].plot(r.t, r.x[:, 6 + j], color=f"C{j}", ls=ls, label=f"{r.solver} {'φθψ'[j]}")
        for j in range(4):
            ax[2].step(r.t[:-1], r.u[:, j], where="post", color=f"C{j}", ls=ls, label=f"{r.solver} f{j + 1}")
    ax[0].set_ylabel("position [m]")
    ax[1].set_ylabel("attitude [rad]")
    ax[2].axhline(0.0, color="r", lw=0.8, ls=":")
    ax[2].axhline(s.thrust_max, color="r", lw=0.8, ls=":")
    ax[2].set_ylabel("rotor thrust [N]")
    ax[2].set_xlabel("t [s]")
    # Colours per panel, right of its axes; solvers' line styles, the reference and the bounds above them.
    for a, names in zip(ax, ("xyz", "φθψ", ("f1", "f2", "f3", "f4"))):
        a.legend([Line2D([], [], color=f"C{j}") for j in range(len(names))], list(names),
                 loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small", frameon=False)
    keys = [Line2D([], [], color="0.2", ls=styles[i % len(styles)]) for i in range(len(results))]
    keys += [Line2D([], [], color="0.2", ls=":", lw=1.0), Line2D([], [], color="r", ls=":", lw=0.8)]
    names = [r.solver for r in results] + ["reference (dotted, per axis)", f"thrust bounds 0, {s.thrust_max:g} N"]
    fig.legend(keys, names, loc="outside upper center", ncol=len(names), fontsize="small", frameon=False)
    grid = f"δ = {s.step:g} s" if s.horizon_growth is None else f"T(t) = {s.horizon * s.step:g} s (1 − e^(−{s.horizon_growth:g} t))"
    ax[0].set_title(f"12-state quadrotor, rotor thrusts in [0, {s.thrust_max:g}] N, N = {s.horizon}, {grid}")
    return fig


def default_settings() -> QuadrotorSettings:
    """The example's defaults."""
    return QuadrotorSettings()


def metrics(result, settings: QuadrotorSettings | None = None) -> dict:
    """Position RMSE (whole run and after 2 s, m) and the smallest/largest rotor thrust (N)."""
    return {"rmse_m": position_rmse(result, settings), "rmse_after_2s_m": position_rmse(result, settings, 2.0),
            "min_thrust_N": float(np.min(result.u)) if result.u.size else None,
            "max_thrust_N": float(np.max(result.u)) if result.u.size else None}


def simulate(settings: QuadrotorSettings | None = None, solver: str = "cgmres", ipopt=None, engine=None, library=None):
    """Fly the example (:func:`quadmpc.engine.closed_loop.simulate`); an ExampleResult."""
    from quadmpc.engine import closed_loop

    return closed_loop.simulate(sys.modules[__name__], settings, solver, ipopt=ipopt, engine=engine, library=library)


def engine_settings(settings: QuadrotorSettings | None = None):
    """The C/GMRES settings of the example: predictor on, k_max = 15, ζ = 1/Δt.

    Measured (``benchmarks/bench_scaling.py``, docs/engine.md "Scaling"): N = 50, δ = 0.01 s fixed,
    Δt = 5 ms, 1.5 s from X0: k_max = 15 is within 0.3 % of IPOPT's closed-loop cost; k_max = 6 loses the solution in the saturated
    climb (fallbacks; with exact GMRES too: the step of ζ = 1/Δt is too long there). With the growing horizon
    (``horizon_growth = 20`` 1/s) and Δt = 1 ms, k_max = 6 holds (tests/test_examples.py: within 0.11 %).
    """
    from quadmpc.engine.settings import EngineSettings

    s = settings if settings is not None else QuadrotorSettings()
    return EngineSettings(dt=s.dt, kmax=15, predictor=True)
