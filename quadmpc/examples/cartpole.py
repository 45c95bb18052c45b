"""Example: cart-pole swing-up with a bounded force.

A pole (point mass ``m_p`` at distance ``l`` from a frictionless pivot) on a
cart of mass ``m_c`` pushed by a horizontal force ``F`` with
``|F| ≤ F_max``. State ``x = [s, θ, ṡ, θ̇]`` (m, rad, m/s, rad/s), θ = 0
hanging down, θ = π upright; input ``u = [F]`` (N)::

    s̈ = (F + m_p sin θ (l θ̇² + g cos θ)) / (m_c + m_p sin²θ)
    θ̈ = (−F cos θ − m_p l θ̇² cos θ sin θ − (m_c + m_p) g sin θ) / (l (m_c + m_p sin²θ))

The OCP brings the pole from rest hanging down to upright above the cart
target ``s_goal`` (the one global parameter, so moving the goal compiles
nothing): ``L = ½‖x − x_goal‖²_Q + ½ R F²``, ``φ = ½‖x_N − x_goal‖²_P``
with ``x_goal = [s_goal, π, 0, 0]``. The angle error is the plain difference
θ − π (not wrapped): the pole swings up through the side it starts to, and
the cost has no second, mirrored minimum to hop to. The force bound enters
through the engine's log barrier (IPOPT: a hard bound).
"""

from __future__ import annotations

import dataclasses
import sys
import math

import casadi as ca
import numpy as np

from quadmpc.engine.description import OcpDescription
from quadmpc.engine.closed_loop import ClosedLoopProblem
from quadmpc.examples.settings import POSITIVE, ExampleSettings
from quadmpc.engine.validation import Real, Vector

__all__ = [
    "NAME", "CartPoleSettings", "description", "problem", "figure", "default_settings", "engine_settings", "metrics",
    "simulate", "swung_up",
]

NAME = "cartpole"
STATE_NAMES = ("s [m]", "θ [rad]", "ṡ [m/s]", "θ̇ [rad/s]")


@dataclasses.dataclass(frozen=True)
class CartPoleSettings(ExampleSettings):
    """The cart-pole example (physics, OCP and run).

    Parameters
    ----------
    cart_mass : float
        m_c in kg, default 1.0, range (0, 100].
    pole_mass : float
        m_p in kg, default 0.2, range (0, 100].
    pole_length : float
        l, pivot to the pole's mass, in m, default 1.0, range (0, 10].
    gravity : float
        g in m/s², default 9.81, range (0, 100].
    force_max : float
        F_max in N (|F| ≤ F_max), default 10, range (0, 1e4].
    Q : tuple of 4 float
        Stage weights on [s, θ, ṡ, θ̇] errors, default (1, 10, 0.1, 0.1), each in [0, 1e6].
    R : float
        Weight on F² (1/N² per s), default 1, range (0, 1e6].
    P : tuple of 4 float
        Terminal weights, default (5, 50, 0.5, 0.5), each in [0, 1e6].
    s_goal : float
        Cart target position in m, default 0, range [−100, 100].
    horizon : int
        N, default 30, range [1, 500].
    step : float
        Shooting interval δ in s, default 0.05, range (0, 1].
    dt : float
        Control period Δt in s, default 0.005, range (0, 1]; at most δ.
    duration : float
        Run length in s, default 5, range (0, 1e4].
    discretization : {"euler", "rk4"}
        One-step model, default ``rk4``.
    x0 : tuple of 4 float
        Initial state, default hanging at rest (0, 0, 0, 0).
    """

    cart_mass: float = 1.0
    pole_mass: float = 0.2
    pole_length: float = 1.0
    gravity: float = 9.81
    force_max: float = 10.0
    Q: tuple = (1.0, 10.0, 0.1, 0.1)
    R: float = 1.0
    P: tuple = (5.0, 50.0, 0.5, 0.5)
    s_goal: float = 0.0
    horizon: int = 30
    step: float = 0.05
    dt: float = 0.005
    duration: float = 5.0
    discretization: str = "rk4"
    x0: tuple = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        pos = POSITIVE
        self.check(
            4,
            cart_mass=Real(hi=100.0, unit="kg", **pos),
            pole_mass=Real(hi=100.0, unit="kg", **pos),
            pole_length=Real(hi=10.0, unit="m", **pos),
            gravity=Real(hi=100.0, unit="m/s²", **pos),
            force_max=Real(hi=1e4, unit="N", **pos),
            Q=Vector(Real(lo=0.0, hi=1e6), 4),
            R=Real(hi=1e6, **pos),
            P=Vector(Real(lo=0.0, hi=1e6), 4),
            s_goal=Real(lo=-100.0, hi=100.0, unit="m"),
        )


def dynamics(x, u, s: CartPoleSettings):
    """ẋ (4, 1) of the cart-pole at state x (4,) and force u (1,) (CasADi expressions)."""
    mc, mp, l, g = s.cart_mass, s.pole_mass, s.pole_length, s.gravity
    th, v, om = x[1], x[2], x[3]
    F = u[0]
    sn, cs = ca.sin(th), ca.cos(th)
    den = mc + mp * sn * sn
    s_dd = (F + mp * sn * (l * om * om + g * cs)) / den
    th_dd = (-F * cs - mp * l * om * om * cs * sn - (mc + mp) * g * sn) / (l * den)
    return ca.vertcat(v, om, s_dd, th_dd)


def description(settings: CartPoleSettings | None = None) -> OcpDescription:
    """The swing-up OCP (global parameter: ``[s_goal]``, m; no per-stage parameters)."""
    s = settings if settings is not None else CartPoleSettings()
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 1)
    pg = ca.SX.sym("s_goal", 1)
    goal = ca.vertcat(pg[0], math.pi, 0.0, 0.0)
    e = x - goal
    L = 0.5 * ca.dot(e, ca.DM(s.Q) * e) + 0.5 * s.R * u[0] * u[0]
    phi = 0.5 * ca.dot(e, ca.DM(s.P) * e)
    return OcpDescription(
        name=NAME, x=x, u=u, p_stage=ca.SX(0, 1), p_global=pg, f=dynamics(x, u, s), stage_cost=L,
        terminal_cost=phi, u_min=(-s.force_max,), u_max=(s.force_max,), discretization=s.discretization,
        horizon=s.horizon, step=s.step, tracking_error=ca.fabs(x[1] - math.pi), safe_input=ca.SX.zeros(1, 1),
    )


def problem(settings: CartPoleSettings | None = None, desc: OcpDescription | None = None) -> ClosedLoopProblem:
    """The closed-loop run: from ``x0`` for ``duration`` s at Δt = ``dt``, goal ``s_goal``."""
    s = settings if settings is not None else CartPoleSettings()
    return ClosedLoopProblem(
        description=desc if desc is not None else description(s), x0=s.x0, duration=s.duration, dt=s.dt,
        stage_parameters=lambda times: np.zeros((np.size(times), 0)), p_global=(s.s_goal,), substeps=4,
    )


def swung_up(result, settings: CartPoleSettings | None = None, tol: float = 0.1, hold: float = 0.5) -> bool:
    """Whether the pole stayed within ``tol`` rad of upright (θ = π) for the last ``hold`` s of the run."""
    tail = result.t >= result.t[-1] - hold
    return bool(np.all(np.abs(result.x[tail, 1] - math.pi) <= tol))


def figure(results, settings: CartPoleSettings | None = None):
    """Angle, cart position and force of one or more runs (an ExampleResult or a list); a Figure."""
    from matplotlib.figure import Figure

    s = settings if settings is not None else CartPoleSettings()
    results = results if isinstance(results, (list, tuple)) else [results]
    fig = Figure(figsize=(8, 7.4), constrained_layout=True)
    ax = fig.subplots(3, 1, sharex=True)
    for r in results:
        label = f"{r.solver} (cost {r.cost:.3f})"
        ax[0].plot(r.t, r.x[:, 1], label=label)
        ax[1].plot(r.t, r.x[:, 0], label=label)
        ax[2].step(r.t[:-1], r.u[:, 0], where="post", label=label)
    ax[0].axhline(math.pi, color="k", lw=0.8, ls="--", label="goal (upright, cart at s_goal)")
    ax[0].set_ylabel("θ [rad] (π upright)")
    ax[1].axhline(s.s_goal, color="k", lw=0.8, ls="--")
    ax[1].set_ylabel("cart s [m]")
    for i, b in enumerate((-s.force_max, s.force_max)):
        ax[2].axhline(b, color="r", lw=0.8, ls=":", label=f"force bounds ±{s.force_max:g} N" if i == 0 else None)
    ax[2].set_ylabel("force F [N]")
    ax[2].set_xlabel("t [s]")
    handles, labels = ax[0].get_legend_handles_labels()
    bound_handles, bound_labels = ax[2].get_legend_handles_labels()
    # Outside the axes (constrained layout makes room above them): never over the data.
    fig.legend(handles + bound_handles[len(results):], labels + bound_labels[len(results):],
               loc="outside upper center", ncol=2, fontsize="small", frameon=False)
    ax[0].set_title(f"cart-pole swing-up, |F| ≤ {s.force_max:g} N, N = {s.horizon}, δ = {s.step:g} s")
    return fig


def default_settings() -> CartPoleSettings:
    """The example's defaults."""
    return CartPoleSettings()


def metrics(result, settings: CartPoleSettings | None = None) -> dict:
    """Swung up (last 0.5 s within 0.1 rad of upright), final angle error (rad), largest |F| (N)."""
    return {"swung_up": swung_up(result, settings), "final_angle_error_rad": float(abs(result.x[-1, 1] - math.pi)),
            "max_abs_force_N": float(np.max(np.abs(result.u))) if result.u.size else 0.0}


def simulate(settings: CartPoleSettings | None = None, solver: str = "cgmres", ipopt=None, engine=None, library=None):
    """Fly the example (:func:`quadmpc.engine.closed_loop.simulate`); an ExampleResult."""
    from quadmpc.engine import closed_loop

    return closed_loop.simulate(sys.modules[__name__], settings, solver, ipopt=ipopt, engine=engine, library=library)


def engine_settings(settings: CartPoleSettings | None = None):
    """The C/GMRES settings of the example: predictor on (the state moves fast), k_max = 5, ζ = 1/Δt.

    Measured (``quadmpc example cartpole``): with these defaults (l = 1 m, F_max = 10 N, Δt = 5 ms) the engine
    swings up at 0.25 % above IPOPT's closed-loop cost with the bound active. The swing-up is the hardest of
    the examples for a continuation method: with the same Δt, F_max = 12 or 14 N (or l = 0.5 m) the
    continuation loses the solution at the swing reversal and the cost is 3–15× IPOPT's.
    """
    from quadmpc.engine.settings import EngineSettings

    s = settings if settings is not None else CartPoleSettings()
    return EngineSettings(dt=s.dt, kmax=5, predictor=True)
