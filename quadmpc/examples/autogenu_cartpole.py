"""Example: autogenu-jupyter's cart-pole (its OCP and its C/GMRES settings), with the bound active.

The OCP of the cart-pole notebook of autogenu-jupyter (the Ohtsuka lab's
C/GMRES code generator): m_c = 2 kg, m_p = 0.2 kg, l = 0.5 m,
g = 9.80665 m/s², |F| ≤ 15 N, ``L = ½‖x − x_ref‖²_Q + ½ r F²`` and
``φ = ½‖x_N − x_ref‖²_{Q_f}`` with Q = Q_f = diag(2.5, 10, 0.01, 0.01),
r = 1, x_ref = [0, π, 0, 0]; N = 100 Euler steps over the notebook's growing
horizon ``T(t) = 2 (1 − e^{−t})`` s (``horizon_alpha = 0``: the fixed T = 2 s),
Δt = 1 ms, ζ = 1000, k_max = 5, from rest hanging down for 10 s. State
``x = [s, θ, ṡ, θ̇]`` (m, rad, m/s, rad/s), input ``u = [F]`` (N).

Two models (:attr:`AutogenuCartPoleSettings.model`): ``"notebook"`` is what
the notebook's code computes, ``l θ²`` where its text writes ``l θ̇²`` (the
centrifugal term with the angle in place of the rate); ``"text"`` is the
model as the text states it, that of :mod:`quadmpc.examples.cartpole`. The
swing-up sits on the −15 N bound for tens of milliseconds, where the
barrier formulation's continuation loses the solution; the example's default
is the Fischer–Burmeister formulation (:mod:`quadmpc.engine.fb`).
"""

from __future__ import annotations

import dataclasses
import math
import sys

import casadi as ca
import numpy as np

from quadmpc.engine.closed_loop import ClosedLoopProblem
from quadmpc.engine.description import OcpDescription
from quadmpc.engine.names import CONSTRAINT_FORMULATIONS
from quadmpc.engine.validation import Int, OneOf, Real, check_fields
from quadmpc.examples import cartpole
from quadmpc.examples.settings import POSITIVE

__all__ = [
    "NAME", "MODELS", "AutogenuCartPoleSettings", "description", "problem", "figure", "default_settings",
    "engine_settings", "metrics", "simulate",
]

NAME = "autogenu_cartpole"
#: The two models of :attr:`AutogenuCartPoleSettings.model`.
MODELS = ("notebook", "text")


@dataclasses.dataclass(frozen=True)
class AutogenuCartPoleSettings(cartpole.CartPoleSettings):
    """autogenu's cart-pole: :class:`~quadmpc.examples.cartpole.CartPoleSettings` with its values, a model
    and a constraint formulation.

    Parameters
    ----------
    model : {"notebook", "text"}
        ``notebook`` (default): ``l θ²`` in the centrifugal terms, as the
        notebook's code computes; ``text``: ``l θ̇²``, as its text states.
    constraint_formulation : {"barrier", "fb"}
        How the force bound enters the engine's OCP, default ``fb``
        (:attr:`quadmpc.engine.description.OcpDescription.constraint_formulation`).
    zeta : float
        Continuation gain ζ in 1/s, default 1000, range (0, 1e6].
    kmax : int
        GMRES iterations per update, default 5 (from the engine's range).
    horizon_alpha : float
        α of autogenu's growing horizon ``T(t) = T_f (1 − e^{−α t})`` with
        T_f = N δ, in 1/s; default 1 (the notebook's), 0 = the fixed horizon
        T = N δ; range [0, 1e3].
    eps : float
        The engine's ε at the updates (``EngineSettings.eps_min``): the fb
        smoothing ``μ (−g) = ε`` or the barrier weight; default 1e-4, range (0, 1].
    The other fields as :class:`~quadmpc.examples.cartpole.CartPoleSettings`, with autogenu's values as defaults.
    """

    cart_mass: float = 2.0
    pole_mass: float = 0.2
    pole_length: float = 0.5
    gravity: float = 9.80665
    force_max: float = 15.0
    Q: tuple = (2.5, 10.0, 0.01, 0.01)
    R: float = 1.0
    P: tuple = (2.5, 10.0, 0.01, 0.01)
    horizon: int = 100
    step: float = 0.02
    dt: float = 0.001
    duration: float = 10.0
    discretization: str = "euler"
    model: str = "notebook"
    constraint_formulation: str = "fb"
    zeta: float = 1000.0
    kmax: int = 5
    horizon_alpha: float = 1.0
    eps: float = 1e-4

    def __post_init__(self):
        super().__post_init__()
        check_fields(self, model=OneOf(MODELS), constraint_formulation=OneOf(CONSTRAINT_FORMULATIONS),
                     zeta=Real(hi=1e6, unit="1/s", **POSITIVE), kmax=Int(lo=1, hi=100000),
                     horizon_alpha=Real(lo=0.0, hi=1e3, unit="1/s"), eps=Real(hi=1.0, **POSITIVE))


def dynamics(x, u, s: AutogenuCartPoleSettings):
    """ẋ (4, 1) at state x (4,) and force u (1,) (CasADi), in the model :attr:`~AutogenuCartPoleSettings.model`."""
    if s.model == "text":
        return cartpole.dynamics(x, u, s)
    mc, mp, l, g = s.cart_mass, s.pole_mass, s.pole_length, s.gravity
    th = x[1]
    sn, cs = ca.sin(th), ca.cos(th)
    den = mc + mp * sn * sn
    cent = l * th * th  # the notebook's l*x[1]*x[1]: the angle, not its rate
    s_dd = (u[0] + mp * sn * (cent + g * cs)) / den
    th_dd = (-u[0] * cs - mp * cent * cs * sn - (mc + mp) * g * sn) / (l * den)
    return ca.vertcat(x[2], x[3], s_dd, th_dd)


def description(settings: AutogenuCartPoleSettings | None = None) -> OcpDescription:
    """The swing-up OCP (global parameter ``[s_goal]``, m; no per-stage parameters)."""
    s = settings if settings is not None else AutogenuCartPoleSettings()
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 1)
    pg = ca.SX.sym("s_goal", 1)
    e = x - ca.vertcat(pg[0], math.pi, 0.0, 0.0)
    L = 0.5 * ca.dot(e, ca.DM(s.Q) * e) + 0.5 * s.R * u[0] * u[0]
    phi = 0.5 * ca.dot(e, ca.DM(s.P) * e)
    return OcpDescription(
        name=NAME, x=x, u=u, p_stage=ca.SX(0, 1), p_global=pg, f=dynamics(x, u, s), stage_cost=L,
        terminal_cost=phi, u_min=(-s.force_max,), u_max=(s.force_max,), discretization=s.discretization,
        horizon=s.horizon, tracking_error=ca.fabs(x[1] - math.pi), safe_input=ca.SX.zeros(1, 1),
        constraint_formulation=s.constraint_formulation,
        **(dict(step=None, horizon_length=s.horizon * s.step, alpha=s.horizon_alpha) if s.horizon_alpha > 0
           else dict(step=s.step)),
    )


def problem(settings: AutogenuCartPoleSettings | None = None, desc: OcpDescription | None = None) -> ClosedLoopProblem:
    """The closed-loop run: from ``x0`` for ``duration`` s at Δt = ``dt``; the plant is one RK4 step per Δt."""
    s = settings if settings is not None else AutogenuCartPoleSettings()
    return ClosedLoopProblem(
        description=desc if desc is not None else description(s), x0=s.x0, duration=s.duration, dt=s.dt,
        stage_parameters=lambda times: np.zeros((np.size(times), 0)), p_global=(s.s_goal,), substeps=1,
    )


def default_settings() -> AutogenuCartPoleSettings:
    """The example's defaults (autogenu's values, the notebook's model, the fb formulation)."""
    return AutogenuCartPoleSettings()


def engine_settings(settings: AutogenuCartPoleSettings | None = None):
    """autogenu's C/GMRES settings: ζ, k_max, Δt of the settings, the predictor on, ε = ``settings.eps``."""
    from quadmpc.engine.settings import EngineSettings

    s = settings if settings is not None else AutogenuCartPoleSettings()
    return EngineSettings(dt=s.dt, zeta=s.zeta, kmax=s.kmax, predictor=True, eps_min=s.eps,
                          eps0=max(s.eps, 1e-2))


def metrics(result, settings: AutogenuCartPoleSettings | None = None) -> dict:
    """As :func:`quadmpc.examples.cartpole.metrics`, and the largest bound excess ``max(|F| − F_max, 0)`` (N)."""
    s = settings if settings is not None else AutogenuCartPoleSettings()
    out = cartpole.metrics(result, s)
    excess = float(np.max(np.abs(result.u)) - s.force_max) if result.u.size else 0.0
    out["bound_excess_N"] = max(excess, 0.0)
    return out


def figure(results, settings: AutogenuCartPoleSettings | None = None):
    """Angle, cart position and force of one or more runs (a Figure), as the cart-pole example's."""
    return cartpole.figure(results, settings if settings is not None else AutogenuCartPoleSettings())


def simulate(settings: AutogenuCartPoleSettings | None = None, solver: str = "cgmres", ipopt=None, engine=None,
             library=None):
    """Fly the example (:func:`quadmpc.engine.closed_loop.simulate`); an ExampleResult."""
    from quadmpc.engine import closed_loop

    return closed_loop.simulate(sys.modules[__name__], settings, solver, ipopt=ipopt, engine=engine, library=library)
