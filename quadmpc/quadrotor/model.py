"""Symbolic quadrotor models (Ma et al., Drones 2024, eqs. 1-2 and 11).

Every function builds CasADi expressions and accepts ``casadi.SX``,
``casadi.MX`` or numeric (``casadi.DM``, numpy, sequences) arguments; the
result has the type CasADi gives for that combination (numeric input gives a
``casadi.DM``).

Conventions: world frame z-up, ``e3 = [0, 0, 1]``; ZYX Euler angles
``Θ = [φ, θ, ψ]`` (roll, pitch, yaw) in rad; SI units throughout.
"""

from __future__ import annotations

import math
from typing import Callable, Union

import casadi as ca
import numpy as np

from quadmpc.quadrotor.params import VehicleParams

__all__ = [
    "DISCRETIZATION_METHODS",
    "point_mass_rhs",
    "discretize",
    "rk4_step",
    "rotation_matrix",
    "euler_rate_matrix",
    "inertia_matrix",
    "coriolis_matrix",
    "rigid_body_rhs",
    "point_mass_function",
    "rigid_body_function",
]

Symbolic = Union[ca.SX, ca.MX, ca.DM]

DISCRETIZATION_METHODS = ("euler", "rk4")


def _column(value: object, n: int, name: str) -> Symbolic:
    """Return ``value`` as an ``n``-by-1 CasADi column, raising ValueError on a size mismatch."""
    if isinstance(value, (ca.SX, ca.MX, ca.DM)):
        expr = value
    elif isinstance(value, (list, tuple)) and any(
        isinstance(item, (ca.SX, ca.MX)) for item in value
    ):
        expr = ca.vertcat(*value)
    else:
        expr = ca.DM(np.asarray(value, dtype=float).reshape(-1, 1))
    if expr.numel() != n:
        raise ValueError(f"{name} must have {n} elements, got shape {expr.shape}")
    # Accept rows as well as columns: callers slice states either way.
    return ca.reshape(expr, n, 1)


def _scalar(value: object, name: str) -> Symbolic:
    """Return ``value`` as a 1-by-1 CasADi expression."""
    return _column(value, 1, name)


def point_mass_rhs(x: object, u: object, params: VehicleParams) -> Symbolic:
    """Continuous-time point-mass model, the paper's prediction model (the point-mass *plant*).

    ``ṗ = v``, ``v̇ = u/m − g e3``. The OCP's prediction model, with its bias
    and drag terms and 1/m as a factor, is :func:`quadmpc.quadrotor.ocp.prediction_rate`
    (the same dynamics; kept apart so that the plant does not change when the
    prediction model's expression does).

    Parameters
    ----------
    x : SX, MX or array_like, shape (6,) or (6, 1)
        State ``[p; v]``: position (m) and velocity (m/s), world frame.
    u : SX, MX or array_like, shape (3,) or (3, 1)
        Total force in the world frame (N), ``u = R(Θ) [0, 0, f]``.
    params : VehicleParams
        Mass (kg) and gravity (m/s²) are used.

    Returns
    -------
    SX, MX or DM, shape (6, 1)
        ``ẋ = [v; v̇]`` in m/s and m/s².
    """
    x = _column(x, 6, "x")
    u = _column(u, 3, "u")
    gravity = ca.DM([0.0, 0.0, params.gravity])
    return ca.vertcat(x[3:6], u / params.mass - gravity)


def rk4_step(f: Callable[..., Symbolic], x: Symbolic, h: object, *args: object) -> Symbolic:
    """One classical Runge-Kutta (RK4) step of ``ẋ = f(x, *args)``.

    The extra arguments are held constant over the step (zero-order hold).

    Parameters
    ----------
    f : callable
        ``f(x, *args) -> ẋ``; a Python function or a ``casadi.Function``.
    x : SX, MX or DM, shape (n, 1)
        State at the start of the step (units of the model).
    h : float or scalar SX/MX
        Step length in s.
    *args
        Inputs passed to ``f`` unchanged (e.g. ``u``).

    Returns
    -------
    SX, MX or DM, shape (n, 1)
        State after the step.
    """
    k1 = f(x, *args)
    k2 = f(x + (h / 2) * k1, *args)
    k3 = f(x + (h / 2) * k2, *args)
    k4 = f(x + h * k3, *args)
    return x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)


def discretize(
    rhs: Callable[[Symbolic, Symbolic], Symbolic],
    x: Symbolic,
    u: Symbolic,
    dt: object,
    method: str = "euler",
) -> Symbolic:
    """Discretise ``ẋ = rhs(x, u)`` over one step with ``u`` held constant.

    ``"euler"`` is the paper's eq. 11, ``x⁺ = x + δ f(x, u)``; ``"rk4"`` is
    classical RK4 (what acados uses).

    Parameters
    ----------
    rhs : callable
        ``rhs(x, u) -> ẋ``, e.g. ``lambda x, u: point_mass_rhs(x, u, params)``.
    x : SX, MX or DM, shape (n, 1)
        State at the start of the step.
    u : SX, MX or DM
        Input over the step.
    dt : float or scalar SX/MX
        Step length ``δ`` in s. A number must be finite and > 0; a symbolic
        step is not checked.
    method : {"euler", "rk4"}
        Integration scheme.

    Returns
    -------
    SX, MX or DM, shape (n, 1)
        State at the end of the step.

    Raises
    ------
    ValueError
        If ``method`` is unknown or a numeric ``dt`` is not finite and > 0.
    """
    if method not in DISCRETIZATION_METHODS:
        raise ValueError(
            f"method must be one of {DISCRETIZATION_METHODS}, got {method!r}"
        )
    if not isinstance(dt, (ca.SX, ca.MX)):
        try:
            step = float(dt)  # type: ignore[arg-type]
        except (TypeError, ValueError, RuntimeError):
            step = math.nan
        if isinstance(dt, bool) or not math.isfinite(step) or step <= 0.0:
            raise ValueError(f"dt must be a finite number > 0 (s), got {dt!r}")
    if method == "euler":
        return x + dt * rhs(x, u)
    return rk4_step(rhs, x, dt, u)


def _angles(euler: object) -> tuple[Symbolic, Symbolic, Symbolic]:
    theta = _column(euler, 3, "euler")
    return theta[0], theta[1], theta[2]


def rotation_matrix(euler: object) -> Symbolic:
    """Body-to-world rotation ``R = Rz(ψ) Ry(θ) Rx(φ)`` (paper eq. 1).

    Parameters
    ----------
    euler : SX, MX or array_like, shape (3,)
        ZYX Euler angles ``(φ, θ, ψ)`` in rad.

    Returns
    -------
    SX, MX or DM, shape (3, 3)
        Rotation matrix (dimensionless); column 3 is the thrust direction.
    """
    phi, theta, psi = _angles(euler)
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, st = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    # Written out rather than as Rz @ Ry @ Rx so SX graphs carry no 0*x terms.
    return ca.vertcat(
        ca.horzcat(cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
        ca.horzcat(sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
        ca.horzcat(-st, ct * sf, ct * cf),
    )


def euler_rate_matrix(euler: object) -> Symbolic:
    """Matrix ``W(Θ)`` mapping ZYX Euler-angle rates to body rates, ``ω = W Θ̇``.

    ``W = [[1, 0, −sθ], [0, cφ, sφ cθ], [0, −sφ, cφ cθ]]``; singular at
    ``θ = ±π/2``.

    Parameters
    ----------
    euler : SX, MX or array_like, shape (3,)
        ZYX Euler angles ``(φ, θ, ψ)`` in rad (ψ does not enter).

    Returns
    -------
    SX, MX or DM, shape (3, 3)
        Dimensionless.
    """
    phi, theta, _ = _angles(euler)
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, st = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(
        ca.horzcat(1, 0, -st),
        ca.horzcat(0, cf, sf * ct),
        ca.horzcat(0, -sf, cf * ct),
    )


def inertia_matrix(euler: object, params: VehicleParams) -> Symbolic:
    """Inertia matrix in Euler-angle coordinates, ``J(Θ) = Wᵀ diag(I) W``.

    Reproduces the paper's printed entries, e.g. ``J11 = I11``,
    ``J13 = −I11 sθ``, ``J33 = I11 s²θ + I22 s²φ c²θ + I33 c²φ c²θ``.

    Parameters
    ----------
    euler : SX, MX or array_like, shape (3,)
        ZYX Euler angles ``(φ, θ, ψ)`` in rad.
    params : VehicleParams
        Principal inertia ``(I11, I22, I33)`` in kg·m².

    Returns
    -------
    SX, MX or DM, shape (3, 3)
        Symmetric, positive definite away from ``θ = ±π/2``; kg·m².
    """
    w = euler_rate_matrix(euler)
    return ca.mtimes([w.T, ca.diag(ca.DM(params.inertia)), w])


def _coriolis_function(params: VehicleParams) -> ca.Function:
    """SX Function ``(Θ, Θ̇) -> C`` from the Christoffel symbols of ``J(Θ)``.

    Built on a pure SX symbol because ``ca.jacobian`` needs a symbolic
    argument; calling the Function then works for SX, MX and numeric inputs.
    """
    theta = ca.SX.sym("euler", 3)
    theta_dot = ca.SX.sym("euler_rate", 3)
    j = inertia_matrix(theta, params)
    # dj[i] = ∂J/∂Θ_i, a 3x3 matrix.
    dj = [ca.reshape(ca.jacobian(j, theta[i]), 3, 3) for i in range(3)]
    rows = []
    for k in range(3):
        row = []
        for col in range(3):
            entry = 0
            for i in range(3):
                christoffel = 0.5 * (dj[i][k, col] + dj[col][k, i] - dj[k][i, col])
                entry = entry + christoffel * theta_dot[i]
            row.append(entry)
        rows.append(ca.horzcat(*row))
    c = ca.simplify(ca.vertcat(*rows))
    return ca.Function(
        "coriolis", [theta, theta_dot], [c], ["euler", "euler_rate"], ["C"]
    )


def coriolis_matrix(euler: object, euler_rate: object, params: VehicleParams) -> Symbolic:
    """Coriolis/centrifugal matrix ``C(Θ, Θ̇)`` of the Euler-angle rigid body.

    Derived by CasADi AD from the Lagrangian ``½ Θ̇ᵀ J(Θ) Θ̇`` through the
    Christoffel symbols of the first kind,
    ``C_kj = Σ_i ½ (∂J_kj/∂Θ_i + ∂J_ki/∂Θ_j − ∂J_ij/∂Θ_k) Θ̇_i``,
    so that ``J̇ − 2C`` is skew-symmetric and ``½ Θ̇ᵀ J Θ̇`` is conserved when
    ``τ = 0`` (the paper's printed entries are garbled).

    Parameters
    ----------
    euler : SX, MX or array_like, shape (3,)
        ZYX Euler angles ``(φ, θ, ψ)`` in rad.
    euler_rate : SX, MX or array_like, shape (3,)
        Euler-angle rates ``Θ̇`` in rad/s.
    params : VehicleParams
        Principal inertia in kg·m².

    Returns
    -------
    SX, MX or DM, shape (3, 3)
        ``C`` in kg·m²/s; ``C Θ̇`` is a torque in N·m.
    """
    theta = _column(euler, 3, "euler")
    theta_dot = _column(euler_rate, 3, "euler_rate")
    return _coriolis_function(params)(theta, theta_dot)


def rigid_body_rhs(
    x12: object,
    thrust: object,
    torque: object,
    params: VehicleParams,
    f_ext: object = None,
) -> Symbolic:
    """Continuous-time rigid-body plant (paper eqs. 1-2).

    ``m p̈ = −m g e3 + R(Θ) [0, 0, f] + F_ext`` and
    ``J(Θ) Θ̈ = τ − C(Θ, Θ̇) Θ̇``. Singular at ``θ = ±π/2``; the caller
    (the simulator) must detect that.

    Parameters
    ----------
    x12 : SX, MX or array_like, shape (12,)
        State ``[p, v, Θ, Θ̇]``: position (m), velocity (m/s), ZYX Euler
        angles (rad), Euler-angle rates (rad/s).
    thrust : SX, MX or float
        Collective thrust ``f`` along body z, N.
    torque : SX, MX or array_like, shape (3,)
        Generalised torque ``τ`` conjugate to ``Θ``, N·m.
    params : VehicleParams
        Mass (kg), gravity (m/s²), inertia (kg·m²).
    f_ext : SX, MX, array_like, shape (3,), or None
        External force in the world frame, N (None: zero).

    Returns
    -------
    SX, MX or DM, shape (12, 1)
        ``ẋ = [v, p̈, Θ̇, Θ̈]`` in m/s, m/s², rad/s, rad/s².
    """
    x12 = _column(x12, 12, "x12")
    thrust = _scalar(thrust, "thrust")
    torque = _column(torque, 3, "torque")
    f_ext = ca.DM.zeros(3, 1) if f_ext is None else _column(f_ext, 3, "f_ext")
    v = x12[3:6]
    theta = x12[6:9]
    theta_dot = x12[9:12]
    rotation = rotation_matrix(theta)
    gravity = ca.DM([0.0, 0.0, params.gravity])
    accel = (rotation[:, 2] * thrust + f_ext) / params.mass - gravity
    j = inertia_matrix(theta, params)
    c = coriolis_matrix(theta, theta_dot, params)
    theta_ddot = ca.solve(j, torque - ca.mtimes(c, theta_dot))
    return ca.vertcat(v, accel, theta_dot, theta_ddot)


def point_mass_function(params: VehicleParams) -> ca.Function:
    """Point-mass model as a ``casadi.Function`` ``point_mass(x, u) -> xdot``.

    Parameters
    ----------
    params : VehicleParams
        Vehicle parameters.

    Returns
    -------
    casadi.Function
        Inputs ``x`` (6,1) ``[p; v]`` (m, m/s) and ``u`` (3,1) world force (N);
        output ``xdot`` (6,1) (m/s, m/s²). SX-based.
    """
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 3)
    return ca.Function(
        "point_mass", [x, u], [point_mass_rhs(x, u, params)], ["x", "u"], ["xdot"]
    )


def rigid_body_function(params: VehicleParams) -> ca.Function:
    """Rigid-body plant as ``rigid_body(x12, thrust, torque, f_ext) -> xdot``.

    Parameters
    ----------
    params : VehicleParams
        Vehicle parameters.

    Returns
    -------
    casadi.Function
        Inputs ``x`` (12,1) ``[p, v, Θ, Θ̇]`` (m, m/s, rad, rad/s),
        ``thrust`` (1,1) in N, ``torque`` (3,1) in N·m, ``f_ext`` (3,1) world
        force in N; output ``xdot`` (12,1). SX-based.
    """
    x = ca.SX.sym("x", 12)
    thrust = ca.SX.sym("thrust")
    torque = ca.SX.sym("torque", 3)
    f_ext = ca.SX.sym("f_ext", 3)
    xdot = rigid_body_rhs(x, thrust, torque, params, f_ext)
    return ca.Function(
        "rigid_body",
        [x, thrust, torque, f_ext],
        [xdot],
        ["x", "thrust", "torque", "f_ext"],
        ["xdot"],
    )
