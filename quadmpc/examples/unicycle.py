"""Example: a unicycle tracking a straight path that runs through a circular obstacle.

State ``x = [p_x, p_y, θ]`` (m, m, rad), input ``u = [v, ω]`` (forward speed
m/s, turn rate rad/s) with box bounds::

    ṗ_x = v cos θ,   ṗ_y = v sin θ,   θ̇ = ω

The reference moves along the x axis at constant speed ``speed``; a disc of
radius ``radius`` centred at ``(obstacle_x, obstacle_y)`` (slightly off the
path, so that going round it on one side is cheaper) lies across it. The
obstacle is a state constraint through the engine's barrier::

    h(x, p) = 1 − ((p_x − c_x)² + (p_y − c_y)²) / (r + margin)² ≤ 0

with the obstacle ``[c_x, c_y, r + margin]`` as global parameters (moving
it compiles nothing) and ``margin`` the clearance the OCP keeps beyond the
real radius. Per-stage parameters: the reference sample ``[x_r, y_r, θ_r,
v_r, ω_r]`` at the stage time. ``L = ½‖x − x_r‖²_Q + ½‖u − u_r‖²_R``,
``φ = ½‖x_N − x_r,N‖²_P``.
"""

from __future__ import annotations

import dataclasses
import sys

import casadi as ca
import numpy as np

from quadmpc.engine.description import OcpDescription
from quadmpc.engine.closed_loop import ClosedLoopProblem
from quadmpc.examples.settings import POSITIVE, ExampleSettings
from quadmpc.engine.validation import Real, Vector

__all__ = [
    "NAME", "UnicycleSettings", "description", "problem", "reference", "clearance", "figure",
    "default_settings", "engine_settings", "metrics", "simulate", "min_clearance_substeps", "closed_loop_settings",
    "PENETRATION_TOLERANCE",
]

NAME = "unicycle"
#: How far a run may enter the OCP's margin (distance below r + margin) and still be ``ok``, m.
PENETRATION_TOLERANCE = 1e-3


@dataclasses.dataclass(frozen=True)
class UnicycleSettings(ExampleSettings):
    """The unicycle example (path, obstacle, OCP and run).

    Parameters
    ----------
    speed : float
        Reference speed along +x in m/s, default 0.5, range (0, 10].
    start_x : float
        Reference x at t = 0 in m, default −2, range [−1e3, 1e3].
    obstacle_x, obstacle_y : float
        Obstacle centre in m, default (0, 0.2) (0.2 m off the path: one side is cheaper), each in [−1e3, 1e3].
    radius : float
        Obstacle radius r in m, default 0.5, range (0, 100].
    margin : float
        Clearance kept by the OCP beyond r, in m, default 0.05, range [0, 10].
    v_min, v_max : float
        Forward speed bounds in m/s, default −0.5 and 1.5 (v_min < v_max).
    omega_max : float
        |ω| ≤ omega_max in rad/s, default 2, range (0, 100].
    Q : tuple of 3 float
        Stage weights on [p_x, p_y, θ] errors, default (4, 4, 0.5), each in [0, 1e6].
    R : tuple of 2 float
        Weights on [v − v_r, ω − ω_r], default (1, 0.2), each in (0, 1e6].
    P : tuple of 3 float
        Terminal weights, default (8, 8, 1), each in [0, 1e6].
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
    x0 : tuple of 3 float
        Initial state, default on the path at its start, heading +x: (−2, 0, 0).
    """

    speed: float = 0.5
    start_x: float = -2.0
    obstacle_x: float = 0.0
    obstacle_y: float = 0.2
    radius: float = 0.5
    margin: float = 0.05
    v_min: float = -0.5
    v_max: float = 1.5
    omega_max: float = 2.0
    Q: tuple = (4.0, 4.0, 0.5)
    R: tuple = (1.0, 0.2)
    P: tuple = (8.0, 8.0, 1.0)
    horizon: int = 20
    step: float = 0.1
    dt: float = 0.01
    duration: float = 8.0
    discretization: str = "rk4"
    x0: tuple = (-2.0, 0.0, 0.0)

    def __post_init__(self):
        pos = POSITIVE
        coord = Real(lo=-1e3, hi=1e3, unit="m")
        self.check(
            3,
            speed=Real(hi=10.0, unit="m/s", **pos),
            start_x=coord, obstacle_x=coord, obstacle_y=coord,
            radius=Real(hi=100.0, unit="m", **pos),
            margin=Real(lo=0.0, hi=10.0, unit="m"),
            v_min=Real(lo=-100.0, hi=100.0, unit="m/s"),
            v_max=Real(lo=-100.0, hi=100.0, unit="m/s"),
            omega_max=Real(hi=100.0, unit="rad/s", **pos),
            Q=Vector(Real(lo=0.0, hi=1e6), 3),
            R=Vector(Real(hi=1e6, **pos), 2),
            P=Vector(Real(lo=0.0, hi=1e6), 3),
        )
        if not self.v_min < self.v_max:
            raise ValueError(f"UnicycleSettings.v_min must be < v_max, got v_min={self.v_min}, v_max={self.v_max}")
        if not self.v_min < self.speed < self.v_max:
            raise ValueError(f"UnicycleSettings.speed must lie in (v_min, v_max) = ({self.v_min}, {self.v_max}) m/s, "
                             f"got {self.speed}")
        d0 = np.hypot(self.x0[0] - self.obstacle_x, self.x0[1] - self.obstacle_y)
        if d0 <= self.radius + self.margin:
            raise ValueError(f"UnicycleSettings.x0 must lie outside the obstacle plus margin "
                             f"(distance {d0:.3g} m ≤ r + margin = {self.radius + self.margin:.3g} m)")


    @property
    def obstacle(self) -> tuple:
        """Global parameters ``(c_x, c_y, r + margin)`` in m."""
        return (self.obstacle_x, self.obstacle_y, self.radius + self.margin)


def description(settings: UnicycleSettings | None = None) -> OcpDescription:
    """The tracking OCP with the obstacle constraint (per stage: reference (5); global: obstacle (3))."""
    s = settings if settings is not None else UnicycleSettings()
    x = ca.SX.sym("x", 3)
    u = ca.SX.sym("u", 2)
    ref = ca.SX.sym("ref", 5)
    obs = ca.SX.sym("obstacle", 3)
    f = ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[1])
    ex = x - ref[0:3]
    eu = u - ref[3:5]
    L = 0.5 * ca.dot(ex, ca.DM(s.Q) * ex) + 0.5 * ca.dot(eu, ca.DM(s.R) * eu)
    phi = 0.5 * ca.dot(ex, ca.DM(s.P) * ex)
    dx, dy = x[0] - obs[0], x[1] - obs[1]
    h = 1.0 - (dx * dx + dy * dy) / (obs[2] * obs[2])
    return OcpDescription(
        name=NAME, x=x, u=u, p_stage=ref, p_global=obs, f=f, stage_cost=L, terminal_cost=phi,
        u_min=(s.v_min, -s.omega_max), u_max=(s.v_max, s.omega_max), h=h, discretization=s.discretization,
        horizon=s.horizon, step=s.step, tracking_error=ca.sqrt(ex[0] * ex[0] + ex[1] * ex[1]),
        safe_input=ca.SX.zeros(2, 1),
    )


def reference(settings: UnicycleSettings, times) -> np.ndarray:
    """Reference samples ``[x_r, y_r, θ_r, v_r, ω_r]`` at ``times`` (n,) s, shape (n, 5)."""
    t = np.asarray(times, dtype=float).reshape(-1)
    out = np.zeros((t.size, 5))
    out[:, 0] = settings.start_x + settings.speed * t
    out[:, 3] = settings.speed
    return out


def problem(settings: UnicycleSettings | None = None, desc: OcpDescription | None = None) -> ClosedLoopProblem:
    """The closed-loop run along the path past the obstacle."""
    s = settings if settings is not None else UnicycleSettings()
    return ClosedLoopProblem(
        description=desc if desc is not None else description(s), x0=s.x0, duration=s.duration, dt=s.dt,
        stage_parameters=lambda times: reference(s, times), p_global=s.obstacle, substeps=10,
        u_prev=(s.speed, 0.0),
    )


def clearance(result, settings: UnicycleSettings | None = None) -> float:
    """Smallest distance from the real obstacle's boundary (radius r, no margin) over the run's states, m.

    Between controller instants the plant's substeps are covered by the
    result's ``h_max`` (with the margin): see :func:`min_clearance_substeps`.
    """
    s = settings if settings is not None else UnicycleSettings()
    d = np.hypot(result.x[:, 0] - s.obstacle_x, result.x[:, 1] - s.obstacle_y)
    return float(np.min(d) - s.radius)


def min_clearance_substeps(result, settings: UnicycleSettings | None = None) -> float:
    """Smallest distance from the real obstacle's boundary over every plant RK4 substep, m.

    From ``h_max = max(1 − d²/(r + margin)²)`` over each period's substeps:
    ``d_min = (r + margin) sqrt(1 − h_max)``.
    """
    s = settings if settings is not None else UnicycleSettings()
    rm = s.radius + s.margin
    d = rm * np.sqrt(np.maximum(0.0, 1.0 - np.asarray(result.h_max)))
    return float(np.min(d) - s.radius)


def figure(results, settings: UnicycleSettings | None = None):
    """Path in the plane with the obstacle, and the inputs, of one or more runs; a Figure."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    s = settings if settings is not None else UnicycleSettings()
    results = results if isinstance(results, (list, tuple)) else [results]
    fig = Figure(figsize=(9, 7), constrained_layout=True)
    gs = fig.add_gridspec(3, 1, height_ratios=(2.2, 1, 1))
    ax = fig.add_subplot(gs[0])
    ax.add_patch(Circle((s.obstacle_x, s.obstacle_y), s.radius, color="0.6", label="obstacle"))
    ax.add_patch(Circle((s.obstacle_x, s.obstacle_y), s.radius + s.margin, fill=False, ls="--", color="0.4",
                        label="obstacle + margin"))
    t_end = max(r.t[-1] for r in results)
    ref = reference(s, np.linspace(0.0, t_end, 50))
    ax.plot(ref[:, 0], ref[:, 1], "k:", label="reference path")
    for r in results:
        ax.plot(r.x[:, 0], r.x[:, 1], label=f"{r.solver} (cost {r.cost:.3f}, clearance {clearance(r, s) * 100:.1f} cm)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"unicycle around a circular obstacle (h ≤ 0 through the barrier), N = {s.horizon}, δ = {s.step:g} s")
    av = fig.add_subplot(gs[1])
    aw = fig.add_subplot(gs[2], sharex=av)
    for r in results:
        av.step(r.t[:-1], r.u[:, 0], where="post", label=r.solver)
        aw.step(r.t[:-1], r.u[:, 1], where="post", label=r.solver)
    for i, b in enumerate((s.v_min, s.v_max)):
        av.axhline(b, color="r", lw=0.8, ls=":", label="input bounds" if i == 0 else None)
    for b in (-s.omega_max, s.omega_max):
        aw.axhline(b, color="r", lw=0.8, ls=":")
    av.set_ylabel("v [m/s]")
    aw.set_ylabel("ω [rad/s]")
    aw.set_xlabel("t [s]")
    handles, labels = ax.get_legend_handles_labels()
    bound_handles, bound_labels = av.get_legend_handles_labels()
    # Outside the axes (constrained layout makes room above them): never over the path or the obstacle.
    fig.legend(handles + bound_handles[len(results):], labels + bound_labels[len(results):],
               loc="outside upper center", ncol=3, fontsize="small", frameon=False)
    return fig


def default_settings() -> UnicycleSettings:
    """The example's defaults."""
    return UnicycleSettings()


def metrics(result, settings: UnicycleSettings | None = None) -> dict:
    """Clearance from the real obstacle (at the controller instants and over every plant substep, m; > 0: never
    touched) and the final position error (m)."""
    s = settings if settings is not None else UnicycleSettings()
    ref = reference(s, result.t[-1:])[0]
    return {"clearance_m": clearance(result, s), "clearance_substeps_m": min_clearance_substeps(result, s),
            "final_position_error_m": float(np.hypot(*(result.x[-1, 0:2] - ref[0:2])))}


def simulate(settings: UnicycleSettings | None = None, solver: str = "cgmres", ipopt=None, engine=None, library=None):
    """Fly the example (:func:`quadmpc.engine.closed_loop.simulate`); an ExampleResult."""
    from quadmpc.engine import closed_loop

    return closed_loop.simulate(sys.modules[__name__], settings, solver, ipopt=ipopt, engine=engine, library=library)


def engine_settings(settings: UnicycleSettings | None = None):
    """The C/GMRES settings of the example: predictor on (the reference moves), k_max = 5, and a continuation
    gain ζ = 0.2/Δt — below the usual 1/Δt, which overshoots when the obstacle enters the horizon (measured:
    ζ = 1/Δt loses the solution there, ζ = 0.2/Δt tracks IPOPT's closed-loop cost to 0.01 %, by entering the
    OCP's margin 1.2 mm deep where IPOPT enters it 0.4 mm between its stages: ``quadmpc example unicycle``, whose
    C/GMRES run is therefore ``constraint_violated`` at the 1 mm of :func:`closed_loop_settings`)."""
    from quadmpc.engine.settings import EngineSettings

    s = settings if settings is not None else UnicycleSettings()
    return EngineSettings(dt=s.dt, zeta=0.2 / s.dt, kmax=5, predictor=True)


def closed_loop_settings(settings: UnicycleSettings | None = None):
    """The run's violation tolerance in h's unit (h = 1 − d²/(r + margin)² is dimensionless): the h of a vehicle
    :data:`PENETRATION_TOLERANCE` = 1 mm inside the margin's circle, ``1 − ((r + margin − 1 mm)/(r + margin))²``
    (3.6e-3 at the defaults)."""
    from quadmpc.engine.closed_loop import ClosedLoopSettings

    s = settings if settings is not None else UnicycleSettings()
    rm = s.radius + s.margin
    return ClosedLoopSettings(violation_tolerance=1.0 - (max(rm - PENETRATION_TOLERANCE, 0.0) / rm) ** 2)
