"""Example: a double integrator with a bounded acceleration and a speed limit (a state constraint that holds).

State ``x = [p, v]`` (m, m/s), input ``u = [a]`` (m/s²), ``ṗ = v``,
``v̇ = a``, ``|a| ≤ a_max`` and the state constraint ``h = v − v_max ≤ 0``;
from rest at p = 0 to ``p_goal`` with ``L = ½ q_p (p − p_goal)² + ½ q_v v²
+ ½ r a²`` and ``φ = 5 L(x_N, 0)``. The weights make the fastest transfer
the cheapest, so the speed limit is active for most of the way: the barrier
formulation's relaxed log lets the speed pass it (soft by design), the fb
formulation holds it (:mod:`quadmpc.engine.fb`).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from quadmpc.engine.closed_loop import ClosedLoopProblem
from quadmpc.engine.description import OcpDescription
from quadmpc.engine.names import CONSTRAINT_FORMULATIONS
from quadmpc.engine.validation import OneOf, Real
from quadmpc.examples.settings import POSITIVE, ExampleSettings

__all__ = ["NAME", "DoubleIntegratorSettings", "description", "problem", "default_settings", "engine_settings",
           "metrics"]

NAME = "double_integrator"


@dataclasses.dataclass(frozen=True)
class DoubleIntegratorSettings(ExampleSettings):
    """The double integrator with a speed limit.

    Parameters
    ----------
    accel_max : float
        a_max in m/s² (|a| ≤ a_max), default 1, range (0, 1e3].
    speed_max : float
        v_max in m/s (h = v − v_max ≤ 0), default 0.6, range (0, 1e3].
    p_goal : float
        Target position in m, default 2, range [−1e3, 1e3].
    q_p, q_v, r : float
        Weights on (p − p_goal)², v² and a², defaults 1, 0.1 and 0.1, each in (0, 1e6].
    constraint_formulation : {"barrier", "fb"}
        How the bound and h enter the engine's OCP, default ``fb``.
    horizon : int
        N, default 20, range [1, 500].
    step : float
        δ in s, default 0.05, range (0, 1].
    dt : float
        Control period Δt in s, default 0.01, range (0, 1]; at most δ.
    duration : float
        Run length in s, default 6, range (0, 1e4].
    discretization : {"euler", "rk4"}
        One-step model, default ``euler`` (exact for p with a held, as the plant's RK4 is).
    x0 : tuple of 2 float
        Initial state, default at rest at 0.
    """

    accel_max: float = 1.0
    speed_max: float = 0.6
    p_goal: float = 2.0
    q_p: float = 1.0
    q_v: float = 0.1
    r: float = 0.1
    constraint_formulation: str = "fb"
    horizon: int = 20
    step: float = 0.05
    dt: float = 0.01
    duration: float = 6.0
    discretization: str = "euler"
    x0: tuple = (0.0, 0.0)

    def __post_init__(self):
        pos = dict(hi=1e3, **POSITIVE)
        weight = dict(hi=1e6, **POSITIVE)
        self.check(2, accel_max=Real(unit="m/s²", **pos), speed_max=Real(unit="m/s", **pos),
                   p_goal=Real(lo=-1e3, hi=1e3, unit="m"), q_p=Real(**weight), q_v=Real(**weight),
                   r=Real(**weight), constraint_formulation=OneOf(CONSTRAINT_FORMULATIONS))


def description(settings: DoubleIntegratorSettings | None = None) -> OcpDescription:
    """The transfer OCP (no runtime parameters)."""
    s = settings if settings is not None else DoubleIntegratorSettings()
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    L = 0.5 * (s.q_p * (x[0] - s.p_goal) ** 2 + s.q_v * x[1] ** 2 + s.r * u[0] ** 2)
    phi = 2.5 * (s.q_p * (x[0] - s.p_goal) ** 2 + s.q_v * x[1] ** 2)
    return OcpDescription(
        name=NAME, x=x, u=u, p_stage=ca.SX(0, 1), p_global=ca.SX(0, 1), f=ca.vertcat(x[1], u[0]), stage_cost=L,
        terminal_cost=phi, u_min=(-s.accel_max,), u_max=(s.accel_max,), h=ca.vertcat(x[1] - s.speed_max),
        discretization=s.discretization, horizon=s.horizon, step=s.step, tracking_error=ca.fabs(x[0] - s.p_goal),
        constraint_formulation=s.constraint_formulation,
    )


def problem(settings: DoubleIntegratorSettings | None = None) -> ClosedLoopProblem:
    """The closed-loop run from ``x0`` for ``duration`` s at Δt = ``dt``."""
    s = settings if settings is not None else DoubleIntegratorSettings()
    return ClosedLoopProblem(description=description(s), x0=s.x0, duration=s.duration, dt=s.dt,
                             stage_parameters=lambda times: np.zeros((np.size(times), 0)), substeps=4)


def default_settings() -> DoubleIntegratorSettings:
    """The example's defaults."""
    return DoubleIntegratorSettings()


def engine_settings(settings: DoubleIntegratorSettings | None = None):
    """The engine's defaults at the example's Δt (no tuning)."""
    from quadmpc.engine.settings import EngineSettings

    s = settings if settings is not None else DoubleIntegratorSettings()
    return EngineSettings(dt=s.dt)


def metrics(result, settings: DoubleIntegratorSettings | None = None) -> dict:
    """Largest speed excess ``max(v − v_max, 0)`` over the plant's substeps (m/s), final position error (m)."""
    s = settings if settings is not None else DoubleIntegratorSettings()
    hmax = float(np.max(result.h_max)) if result.h_max is not None and result.h_max.size else 0.0
    return {"speed_excess_m_s": max(hmax, 0.0), "final_position_error_m": float(abs(result.x[-1, 0] - s.p_goal))}
