"""rotorpy's multirotor as CasADi expressions: the ODE, the attitude laws and the motor mixer.

The pieces :class:`~quadmpc.quadrotor.rotorpy.plant.RotorpyPlant` compiles
(its module docstring says how they are put together):

* :func:`multirotor_rhs`: ``Multirotor._s_dot_fn`` with rotorpy's
  aerodynamics, plus quadmpc's gust force;
* :func:`ctatt_moment`: rotorpy's ``cmd_ctatt`` attitude law;
* :func:`pid_moment`: quadmpc's attitude PID mapped to a body moment;
* :func:`motor_speeds`: rotorpy's allocation ``TM_to_f`` to clipped rotor speeds.

The rotorpy state ``x`` (17,) is ``[p (m), v (m/s), q (x, y, z, w), ω (rad/s, body), rotor speeds (rad/s)]``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from quadmpc.quadrotor.inner import PidGains, pid_torque_casadi
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants.base import gust_force
from quadmpc.quadrotor.rotorpy.rotations import euler_view, quat_to_rot
from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle, allocation_matrix

__all__ = ["ctatt_moment", "inertia_matrices", "motor_speeds", "multirotor_rhs", "pid_moment"]


def inertia_matrices(vehicle: RotorpyVehicle, params: VehicleParams) -> tuple[ca.DM, ca.DM]:
    """The inertia matrix (3, 3) kg·m² (diagonal ``params.inertia``, products ``vehicle.inertia_products``) and its
    inverse.

    Without products of inertia both are the diagonal matrices of the moments and their reciprocals (so that
    the kernel of a vehicle without products is the same expression as before products were allowed).
    """
    if not any(vehicle.inertia_products):
        return ca.DM(np.diag(params.inertia)), ca.DM(np.diag(1.0 / np.asarray(params.inertia)))
    (ixx, iyy, izz), (ixy, iyz, ixz) = params.inertia, vehicle.inertia_products
    full = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return ca.DM(full), ca.DM(np.linalg.inv(full))


def multirotor_rhs(vehicle: RotorpyVehicle, params: VehicleParams, s: ca.SX, cmd: ca.SX, wind: ca.SX, fc: ca.SX,
                   kd: ca.SX, wq: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``Multirotor._s_dot_fn`` (17,) and the aerodynamic + external world force (3,) N.

    Parameters
    ----------
    vehicle, params : RotorpyVehicle, VehicleParams
        The vehicle flown.
    s : casadi.SX, shape (17,)
        rotorpy state.
    cmd : casadi.SX, shape (4,)
        Rotor speed commands, rad/s (first-order motors, ``τ_m``).
    wind : casadi.SX, shape (3,)
        rotorpy's wind, m/s, world frame (acts through the airspeed ``v − w``).
    fc, kd, wq : casadi.SX
        quadmpc's gust inputs ``f_const`` (3,) N, ``drag`` N·s/m, ``wind`` (3,) m/s.
    """
    veh, par = vehicle, params
    v, q, w, rotors = s[3:6], s[6:10], s[10:13], s[13:17]
    R = quat_to_rot(q)
    inertia, inv_inertia = inertia_matrices(veh, par)
    geometry = veh.rotor_positions()
    e3 = ca.DM([0.0, 0.0, 1.0])
    v_air = R.T @ (v - wind)
    force_b = ca.SX.zeros(3)
    aero_b = ca.SX.zeros(3)
    moment_b = ca.SX.zeros(3)
    for i in range(4):
        r_i = ca.DM(geometry[i])
        v_i = v_air + ca.cross(w, r_i)
        thrust_i = veh.k_eta * rotors[i] ** 2
        f_i = thrust_i * e3
        if veh.aero:
            h_i = -rotors[i] * ca.vertcat(veh.k_d * v_i[0], veh.k_d * v_i[1], veh.k_z * v_i[2])
            lift_i = veh.k_h * (v_i[0] ** 2 + v_i[1] ** 2) * e3
            f_i = f_i + h_i + lift_i
            aero_b = aero_b + h_i + lift_i
            if veh.k_flap != 0.0:
                moment_b = moment_b - veh.k_flap * rotors[i] * ca.cross(v_i, e3)
        force_b = force_b + f_i
        moment_b = moment_b + ca.cross(r_i, f_i) + veh.rotor_directions[i] * veh.k_m * rotors[i] ** 2 * e3
    if veh.aero:
        drag = -ca.norm_2(v_air) * ca.vertcat(veh.c_d[0] * v_air[0], veh.c_d[1] * v_air[1], veh.c_d[2] * v_air[2])
        force_b = force_b + drag
        aero_b = aero_b + drag
    f_ext = gust_force(fc, kd, wq, v)
    v_dot = ca.vertcat(0, 0, -par.gravity) + (R @ force_b + f_ext) / par.mass
    x0, x1, x2, x3 = q[0], q[1], q[2], q[3]
    G = ca.vertcat(ca.horzcat(x3, x2, -x1, -x0), ca.horzcat(-x2, x3, x0, -x1), ca.horzcat(x1, -x0, x3, -x2))
    q_dot = 0.5 * G.T @ w
    w_dot = inv_inertia @ (moment_b - ca.cross(w, inertia @ w))
    rotor_dot = (cmd - rotors) / veh.tau_m
    return ca.vertcat(v, v_dot, q_dot, w_dot, rotor_dot), R @ aero_b + f_ext


def ctatt_moment(vehicle: RotorpyVehicle, params: VehicleParams, x: ca.SX, R_d: ca.SX) -> ca.SX:
    """rotorpy's ``cmd_ctatt`` attitude law: body moment (3,1) N·m at rotorpy state ``x`` (17,1) toward ``R_d``."""
    inertia, _ = inertia_matrices(vehicle, params)
    R = quat_to_rot(x[6:10])
    w = x[10:13]
    S = 0.5 * (R_d.T @ R - R.T @ R_d)
    att_err = ca.vertcat(-S[1, 2], S[0, 2], -S[0, 1])
    return inertia @ (-vehicle.kp_att * att_err - vehicle.kd_att * w) + ca.cross(w, inertia @ w)


def pid_moment(gains: PidGains, inner_dt: float, x: ca.SX, integral: ca.SX, att_d: ca.SX,
               att_d_rate: ca.SX) -> tuple[ca.SX, ca.SX]:
    """quadmpc's attitude PID on rotorpy's state ``x`` (17,1): body moment (3,1) N·m and the next ``∫e``.

    The PID (step ``inner_dt``, s) gives the generalised torque ``τ``
    conjugate to the ZYX Euler angles; the body moment is ``M = W(Θ)^{-T} τ``
    with ``ω = W(Θ) Θ̇``, ``W = [[1, 0, −sθ], [0, cφ, sφcθ], [0, −sφ, cφcθ]]``
    (det ``cθ``, kept at least 1e-6 in magnitude so that a vehicle tipping
    through ``θ = ±π/2`` gets a large but finite command; the simulator stops
    the run at ``|θ|`` = 1.45 rad).
    """
    R = quat_to_rot(x[6:10])
    euler, rates = euler_view(R, x[10:13])
    torque, integral_next = pid_torque_casadi(gains, att_d, att_d_rate, euler, rates, integral, inner_dt)
    phi, theta = euler[0], euler[1]
    cf, sf, st = ca.cos(phi), ca.sin(phi), ca.sin(theta)
    ct = ca.cos(theta)
    ct = ca.if_else(ca.fabs(ct) < 1e-6, ca.if_else(ct < 0, -1e-6, 1e-6), ct)
    # M = W^{-T} τ solved by hand: M1 = τ1, cφ M2 − sφ M3 = τ2, sφ M2 + cφ M3 = (τ3 + sθ τ1)/cθ.
    b = (torque[2] + st * torque[0]) / ct
    moment = ca.vertcat(torque[0], cf * torque[1] + sf * b, -sf * torque[1] + cf * b)
    return moment, integral_next


def motor_speeds(vehicle: RotorpyVehicle, thrust: ca.SX, moment: ca.SX) -> tuple[ca.SX, ca.SX]:
    """rotorpy's allocation: ``[f (N), M (N·m)]`` -> rotor speed commands (rad/s) clipped to the limits, and 1 if any
    was clipped (else 0)."""
    forces = ca.DM(allocation_matrix(vehicle)) @ ca.vertcat(thrust, moment)
    speeds = forces / vehicle.k_eta
    speeds = ca.sign(speeds) * ca.sqrt(ca.fabs(speeds))
    lo, hi = vehicle.rotor_speed_min, vehicle.rotor_speed_max
    clipped = ca.fmin(ca.fmax(speeds, lo), hi)
    saturated = ca.SX(0)
    for i in range(4):
        saturated = ca.fmax(saturated, ca.if_else(ca.logic_or(speeds[i] < lo, speeds[i] > hi), 1.0, 0.0))
    return clipped, saturated
