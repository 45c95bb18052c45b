"""Example: a double integrator driven to a far target under a speed limit (a state constraint h ≤ 0).

State ``x = [p, v]`` (m, m/s), input ``u = [a]`` (m/s²) with ``|a| ≤ a_max``::

    ṗ = v,   v̇ = a,   h(x) = v − v_max ≤ 0

``L = ½ q_p (p − p_goal)² + ½ q_v v² + ½ r a²``, ``φ = ½ P_p (p_N − p_goal)²
+ ½ P_v v_N²``. The target lies far enough away that the fastest way there
rides the speed limit for seconds: the optimum holds ``v = v_max`` exactly
(IPOPT on the same OCP, with ``h`` a hard constraint, does), so the run
shows how far the engine's soft constraint (the relaxed-log barrier of
``h``, soft by design) lets the speed exceed it. The closed-loop result
reports the largest violation of ``h`` and says ``constraint_violated``
past the run's tolerance (:class:`quadmpc.engine.closed_loop.ClosedLoopSettings`).
With ``constraint_formulation="fb"`` the speed limit gets a multiplier and the
Fischer–Burmeister condition (:mod:`quadmpc.engine.fb`), which holds it given
GMRES iterations enough for the larger system (benchmarks/bench_constraints.py).
"""

from __future__ import annotations

import dataclasses
import sys

import casadi as ca
import numpy as np

from quadmpc.engine.closed_loop import ClosedLoopProblem
from quadmpc.engine.description import OcpDescription
from quadmpc.engine.names import CONSTRAINT_FORMULATIONS
from quadmpc.engine.validation import OneOf, Real, Vector
from quadmpc.examples.settings import POSITIVE, ExampleSettings

__all__ = [
    "NAME", "DoubleIntegratorSettings", "description", "problem", "figure", "default_settings", "engine_settings",
    "metrics", "simulate", "speed_excess",
]

NAME = "double_integrator"


@dataclasses.dataclass(frozen=True)
class DoubleIntegratorSettings(ExampleSettings):
    """The double-integrator example (limits, OCP and run).

    Parameters
    ----------
    p_goal : float
        Target position in m, default 3, range [−1e3, 1e3].
    v_max : float
        Speed limit (h = v − v_max ≤ 0) in m/s, default 0.6, range (0, 100].
    a_max : float
        |a| ≤ a_max in m/s², default 1, range (0, 100].
    Q : tuple of 2 float
        Stage weights on [p − p_goal, v], default (1, 0), each in [0, 1e6].
    R : float
        Weight on a², default 0.1, range (0, 1e6].
    P : tuple of 2 float
        Terminal weights on [p_N − p_goal, v_N], default (1, 0), each in [0, 1e6].
    horizon : int
        N, default 20, range [1, 500].
    step : float
        Shooting interval δ in s, default 0.1, range (0, 1].
    dt : float
        Control period Δt in s, default 0.01, range (0, step].
    duration : float
        Run length in s, default 8, range (0, 1e4].
    discretization : {"euler", "rk4"}
        One-step model, default ``rk4``.
    x0 : tuple of 2 float
        Initial state, default at rest at the origin (0, 0).
    constraint_formulation : {"barrier", "fb"}
        How the bound and h enter the engine's OCP
        (:attr:`OcpDescription.constraint_formulation`), default ``barrier``.
    """

    p_goal: float = 3.0
    v_max: float = 0.6
    a_max: float = 1.0
    Q: tuple = (1.0, 0.0)
    R: float = 0.1
    P: tuple = (1.0, 0.0)
    horizon: int = 20
    step: float = 0.1
    dt: float = 0.01
    duration: float = 8.0
    discretization: str = "rk4"
    x0: tuple = (0.0, 0.0)
    constraint_formulation: str = "barrier"

    def __post_init__(self):
        self.check(
            2,
            p_goal=Real(lo=-1e3, hi=1e3, unit="m"),
            v_max=Real(hi=100.0, unit="m/s", **POSITIVE),
            a_max=Real(hi=100.0, unit="m/s²", **POSITIVE),
            Q=Vector(Real(lo=0.0, hi=1e6), 2),
            R=Real(hi=1e6, **POSITIVE),
            P=Vector(Real(lo=0.0, hi=1e6), 2),
            constraint_formulation=OneOf(CONSTRAINT_FORMULATIONS),
        )
        if self.x0[1] > self.v_max:
            raise ValueError(f"DoubleIntegratorSettings.x0 must start within the speed limit: v0 = {self.x0[1]} "
                             f"m/s > v_max = {self.v_max} m/s")


def description(settings: DoubleIntegratorSettings | None = None) -> OcpDescription:
    """The OCP: the goal as the one global parameter, the speed limit as ``h`` (no stage parameters)."""
    s = settings if settings is not None else DoubleIntegratorSettings()
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    goal = ca.SX.sym("p_goal", 1)
    e = ca.vertcat(x[0] - goal, x[1])
    L = 0.5 * ca.dot(e, ca.DM(s.Q) * e) + 0.5 * s.R * u[0] * u[0]
    phi = 0.5 * ca.dot(e, ca.DM(s.P) * e)
    return OcpDescription(
        name=NAME, x=x, u=u, p_stage=ca.SX(0, 1), p_global=goal, f=ca.vertcat(x[1], u[0]), stage_cost=L,
        terminal_cost=phi, u_min=(-s.a_max,), u_max=(s.a_max,), h=x[1] - s.v_max, discretization=s.discretization,
        horizon=s.horizon, step=s.step, tracking_error=ca.fabs(x[0] - goal), safe_input=ca.SX.zeros(1, 1),
        constraint_formulation=s.constraint_formulation,
    )


def problem(settings: DoubleIntegratorSettings | None = None, desc: OcpDescription | None = None) -> ClosedLoopProblem:
    """The closed-loop run from x0 to the goal."""
    s = settings if settings is not None else DoubleIntegratorSettings()
    return ClosedLoopProblem(
        description=desc if desc is not None else description(s), x0=s.x0, duration=s.duration, dt=s.dt,
        stage_parameters=lambda times: np.zeros((len(times), 0)), p_global=(s.p_goal,), substeps=10,
    )


def speed_excess(result, settings: DoubleIntegratorSettings | None = None) -> float:
    """Largest speed above v_max over every plant substep, m/s (0: the limit held); the result's ``h[0]``."""
    return float(result.violations.get("h[0]", 0.0))


def figure(results, settings: DoubleIntegratorSettings | None = None):
    """Speed and acceleration of one or more runs, with the limits; a Figure."""
    from matplotlib.figure import Figure

    s = settings if settings is not None else DoubleIntegratorSettings()
    results = results if isinstance(results, (list, tuple)) else [results]
    fig = Figure(figsize=(8, 5.6), constrained_layout=True)
    av, aa = fig.subplots(2, 1, sharex=True)
    for r in results:
        label = f"{r.solver} (cost {r.cost:.3f})"
        av.plot(r.t, r.x[:, 1], label=label)
        aa.step(r.t[:-1], r.u[:, 0], where="post", label=label)
    av.axhline(s.v_max, color="r", lw=0.8, ls=":", label=f"speed limit {s.v_max:g} m/s")
    for i, b in enumerate((-s.a_max, s.a_max)):
        aa.axhline(b, color="r", lw=0.8, ls=":", label=f"bounds ±{s.a_max:g} m/s²" if i == 0 else None)
    av.set_ylabel("v [m/s]")
    aa.set_ylabel("a [m/s²]")
    aa.set_xlabel("t [s]")
    handles, labels = av.get_legend_handles_labels()
    bound_handles, bound_labels = aa.get_legend_handles_labels()
    fig.legend(handles + bound_handles[len(results):], labels + bound_labels[len(results):],
               loc="outside upper center", ncol=2, fontsize="small", frameon=False)
    av.set_title(f"double integrator under a speed limit (h = v − v_max ≤ 0), N = {s.horizon}, δ = {s.step:g} s")
    return fig


def default_settings() -> DoubleIntegratorSettings:
    """The example's defaults."""
    return DoubleIntegratorSettings()


def engine_settings(settings: DoubleIntegratorSettings | None = None):
    """The engine's defaults at the example's Δt (no tuning)."""
    from quadmpc.engine.settings import EngineSettings

    s = settings if settings is not None else DoubleIntegratorSettings()
    return EngineSettings(dt=s.dt)


def metrics(result, settings: DoubleIntegratorSettings | None = None) -> dict:
    """Largest speed (m/s), its excess over v_max (m/s, over every plant substep) and the final distance to the
    goal (m)."""
    s = settings if settings is not None else DoubleIntegratorSettings()
    return {"max_speed_m_s": float(np.max(result.x[:, 1])), "speed_excess_m_s": speed_excess(result, s),
            "final_distance_m": float(abs(result.x[-1, 0] - s.p_goal))}


def simulate(settings: DoubleIntegratorSettings | None = None, solver: str = "cgmres", ipopt=None, engine=None,
             library=None, closed_loop=None):
    """Fly the example (:func:`quadmpc.engine.closed_loop.simulate`; ``closed_loop`` a
    :class:`~quadmpc.engine.closed_loop.ClosedLoopSettings`, default tolerance 1e-3 m/s on the speed limit
    and on the acceleration bounds, m/s²); an ExampleResult."""
    from quadmpc.engine import closed_loop as runner

    return runner.simulate(sys.modules[__name__], settings, solver, ipopt=ipopt, engine=engine, library=library,
                           closed_loop=closed_loop)
