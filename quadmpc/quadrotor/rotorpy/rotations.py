"""Attitude conversions of the rotorpy plant: quaternions ``[x, y, z, w]`` (rotorpy's), ZYX Euler angles, body rates.

numpy functions (:func:`euler_to_quat`, :func:`quat_to_euler`,
:func:`euler_rates`, :func:`body_rates`) for states handed to and from
rotorpy, and their CasADi counterparts (:func:`quat_to_rot`,
:func:`desired_rotation`, :func:`euler_view`) inside the compiled kernel.
Angles in rad, rates in rad/s; ``R = Rz(ψ) Ry(θ) Rx(φ)`` maps body to world.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["body_rates", "desired_rotation", "euler_rates", "euler_to_quat", "euler_view", "quat_pitch",
           "quat_to_euler", "quat_to_rot"]

# Below this force norm (N) the commanded direction is undefined: level attitude.
_MIN_FORCE = 1e-9


# ----------------------------------------------------------------- numpy helpers
def euler_to_quat(euler: Any) -> np.ndarray:
    """Quaternion ``[x, y, z, w]`` of ZYX Euler angles ``(φ, θ, ψ)`` (rad), ``R = Rz Ry Rx``."""
    phi, theta, psi = (0.5 * float(a) for a in np.asarray(euler, dtype=float).reshape(3))
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
        cf * ct * cp + sf * st * sp,
    ])


def quat_to_euler(q: Any) -> np.ndarray:
    """ZYX Euler angles ``(φ, θ, ψ)`` (rad) of a quaternion ``[x, y, z, w]``."""
    x, y, z, w = (float(a) for a in np.asarray(q, dtype=float).reshape(4))
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([phi, theta, psi])


def euler_rates(euler: Any, w: Any) -> np.ndarray:
    """ZYX Euler-angle rates (rad/s) of body rates ``w`` (3,) rad/s at angles ``euler`` (φ, θ, ψ) rad: ``W(Θ)^{-1} ω``."""
    phi, theta = float(euler[0]), float(euler[1])
    sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    w = np.asarray(w, dtype=float).reshape(3)
    yz = w[1] * sf + w[2] * cf
    return np.array([w[0] + yz * tt, w[1] * cf - w[2] * sf, yz / ct])


def body_rates(euler: Any, rates: Any) -> np.ndarray:
    """Body rates ``ω = W(Θ) Θ̇`` (rad/s) of ZYX Euler-angle rates ``rates`` (3,) at angles ``euler`` (φ, θ, ψ) rad."""
    phi, theta = float(euler[0]), float(euler[1])
    return np.array([
        rates[0] - math.sin(theta) * rates[2],
        math.cos(phi) * rates[1] + math.sin(phi) * math.cos(theta) * rates[2],
        -math.sin(phi) * rates[1] + math.cos(phi) * math.cos(theta) * rates[2],
    ])


# ---------------------------------------------------------------- casadi helpers
def quat_to_rot(q: ca.SX) -> ca.SX:
    """Rotation matrix (body to world) of a quaternion ``[x, y, z, w]``, normalised first (as scipy does)."""
    q = q / ca.norm_2(q)
    x, y, z, w = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def desired_rotation(u: ca.SX, yaw: ca.SX) -> ca.SX:
    """rotorpy's SE3 construction of ``R_d`` from a force direction and a yaw."""
    norm = ca.norm_2(u)
    b3 = ca.if_else(norm > _MIN_FORCE, u / ca.fmax(norm, _MIN_FORCE), ca.DM([0.0, 0.0, 1.0]))
    c1 = ca.vertcat(ca.cos(yaw), ca.sin(yaw), 0)
    b2 = ca.cross(b3, c1)
    b2 = b2 / ca.norm_2(b2)
    b1 = ca.cross(b2, b3)
    return ca.horzcat(b1, b2, b3)


def euler_view(R: ca.SX, omega: ca.SX) -> tuple[ca.SX, ca.SX]:
    """ZYX Euler angles of ``R`` and their rates from the body rates ``ω``."""
    phi = ca.atan2(R[2, 1], R[2, 2])
    theta = -ca.asin(ca.fmin(ca.fmax(R[2, 0], -1.0), 1.0))
    psi = ca.atan2(R[1, 0], R[0, 0])
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct = ca.cos(theta)
    tt = ca.tan(theta)
    yz = omega[1] * sf + omega[2] * cf
    rates = ca.vertcat(omega[0] + yz * tt, omega[1] * cf - omega[2] * sf, yz / ct)
    return ca.vertcat(phi, theta, psi), rates


def quat_pitch(q: Any) -> Any:
    """``|θ|`` (rad) of a unit quaternion ``[x, y, z, w]`` (SX or MX), the argument of ``asin`` clipped to [−1, 1]."""
    return ca.fabs(ca.asin(ca.fmin(ca.fmax(2 * (q[3] * q[1] - q[2] * q[0]), -1.0), 1.0)))
