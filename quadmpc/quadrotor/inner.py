"""Inner loop: force decoupling and attitude PID (paper Remark 2).

The outer controller (the NMPC) commands a total force ``u`` in the world
frame. The inner loop turns it into a collective thrust and a desired
attitude (:func:`decouple`), then an attitude PID running at the inner rate
(1 kHz by default) produces the generalised torque ``τ`` conjugate to the ZYX
Euler angles ``Θ = (φ, θ, ψ)`` of the rigid-body plant
(``J(Θ) Θ̈ + C Θ̇ = τ``, :func:`quadmpc.quadrotor.model.rigid_body_rhs`).

Two implementations of the decoupling are given: numpy (:func:`decouple`,
vectorised, used by tests and analysis) and CasADi
(:func:`decouple_casadi`, compiled into the plant kernels of
:mod:`quadmpc.quadrotor.plants`). :func:`recompose` is the exact inverse,
``R(Θ_d) [0, 0, f]``.

Units are SI: forces N, angles rad, torques N·m, times s.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Optional, Union

import casadi as ca
import numpy as np

from quadmpc.quadrotor.params import VehicleParams
from quadmpc.engine.validation import InstanceOf, OneOf, OrNone, Real, Spec, Vector, check_fields

__all__ = [
    "DERIVATIVE_MODES",
    "PidGains",
    "decouple",
    "decouple_casadi",
    "recompose",
    "wrap_angle",
    "wrap_angle_casadi",
    "pid_torque_casadi",
]

Symbolic = Union[ca.SX, ca.MX]

#: Valid values of :attr:`PidGains.derivative`.
DERIVATIVE_MODES: tuple[str, ...] = ("measurement", "error")

# Below this force norm (N) the thrust direction is undefined; the decoupling
# then returns a level attitude instead of dividing by zero.
_MIN_FORCE = 1e-12


# --------------------------------------------------------------------------- decoupling
def decouple(u: Any, yaw_d: Any, params: VehicleParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split a world force into thrust and desired roll/pitch (paper Remark 2).

    With ``U_a = u/m``: ``f = m ‖U_a‖ = ‖u‖``,
    ``φ_d = arcsin((U_a1 sψ_d − U_a2 cψ_d)/‖U_a‖)`` and
    ``θ_d = atan2(U_a1 cψ_d + U_a2 sψ_d, U_a3)``.

    The paper (Remark 2) writes ``θ_d = arctan((U_a1 cψ + U_a2 sψ)/U_a3)``;
    the two-argument form is identical whenever ``U_a3 > 0`` (always true
    inside the default input box, ``F_z ≥ 2 N``) and, unlike it, stays the
    exact inverse of :func:`recompose` when ``U_a3 ≤ 0``. The mass cancels in
    every ratio, so ``params`` only documents which vehicle is meant.

    Parameters
    ----------
    u : array_like, shape (..., 3)
        Commanded total force in the world frame, N.
    yaw_d : float or array_like, broadcastable to shape (...)
        Desired yaw ψ_d, rad.
    params : VehicleParams
        Vehicle (mass in kg).

    Returns
    -------
    thrust : numpy.ndarray, shape (...)
        Collective thrust f ≥ 0, N.
    phi_d : numpy.ndarray, shape (...)
        Desired roll, rad, in [−π/2, π/2].
    theta_d : numpy.ndarray, shape (...)
        Desired pitch, rad, in (−π, π]. For a force below 1e-12 N the
        direction is undefined and ``φ_d = θ_d = 0`` is returned.

    Raises
    ------
    ValueError
        If ``u`` does not end with a dimension of size 3 or ``params`` is not
        a VehicleParams.
    """
    InstanceOf(VehicleParams).check("params", params)
    u = np.asarray(u, dtype=float)
    if u.ndim == 0 or u.shape[-1] != 3:
        raise ValueError(f"u must have shape (..., 3) (world force, N), got {u.shape}")
    accel = u / params.mass  # U_a, m/s²
    psi = np.asarray(yaw_d, dtype=float)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    a1, a2, a3 = accel[..., 0], accel[..., 1], accel[..., 2]
    norm = np.sqrt(a1 * a1 + a2 * a2 + a3 * a3)
    thrust = params.mass * norm
    safe = np.maximum(norm, _MIN_FORCE / params.mass)
    # Clipping guards arcsin against |arg| = 1 + ulp from rounding.
    phi_d = np.arcsin(np.clip((a1 * spsi - a2 * cpsi) / safe, -1.0, 1.0))
    theta_d = np.arctan2(a1 * cpsi + a2 * spsi, a3)
    tiny = norm * params.mass <= _MIN_FORCE
    phi_d = np.where(tiny, 0.0, phi_d)
    theta_d = np.where(tiny, 0.0, theta_d)
    return thrust, phi_d, theta_d


def decouple_casadi(u: Symbolic, yaw_d: Symbolic, params: VehicleParams) -> tuple[Symbolic, Symbolic, Symbolic]:
    """CasADi version of :func:`decouple` (same formulas, same zero-force guard).

    Parameters
    ----------
    u : SX or MX, shape (3, 1)
        World force, N.
    yaw_d : SX or MX, shape (1, 1)
        Desired yaw ψ_d, rad.
    params : VehicleParams
        Vehicle (mass in kg).

    Returns
    -------
    thrust, phi_d, theta_d : SX or MX, shape (1, 1)
        Thrust (N), desired roll and pitch (rad).
    """
    accel = u / params.mass
    cpsi, spsi = ca.cos(yaw_d), ca.sin(yaw_d)
    norm = ca.norm_2(accel)
    thrust = params.mass * norm
    safe = ca.fmax(norm, _MIN_FORCE / params.mass)
    arg = ca.fmin(ca.fmax((accel[0] * spsi - accel[1] * cpsi) / safe, -1.0), 1.0)
    tiny = thrust <= _MIN_FORCE
    phi_d = ca.if_else(tiny, 0.0, ca.asin(arg))
    theta_d = ca.if_else(tiny, 0.0, ca.atan2(accel[0] * cpsi + accel[1] * spsi, accel[2]))
    return thrust, phi_d, theta_d


def recompose(thrust: Any, phi_d: Any, theta_d: Any, yaw_d: Any) -> np.ndarray:
    """World force of a thrust along body z at a given attitude, ``R(Θ) [0, 0, f]``.

    The inverse of :func:`decouple`; ``R = Rz(ψ) Ry(θ) Rx(φ)`` as in
    :func:`quadmpc.quadrotor.model.rotation_matrix`.

    Parameters
    ----------
    thrust : float or array_like, shape (...)
        Collective thrust f, N.
    phi_d, theta_d, yaw_d : float or array_like, broadcastable to shape (...)
        ZYX Euler angles, rad.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Force in the world frame, N.
    """
    f = np.asarray(thrust, dtype=float)
    cf, sf = np.cos(phi_d), np.sin(phi_d)
    ct, st = np.cos(theta_d), np.sin(theta_d)
    cp, sp = np.cos(yaw_d), np.sin(yaw_d)
    # Third column of R(Θ), written out (see quadmpc.quadrotor.model.rotation_matrix).
    column = np.stack(np.broadcast_arrays(cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf), axis=-1)
    return f[..., None] * column


# --------------------------------------------------------------------------- attitude PID
def wrap_angle(angle: Any) -> np.ndarray:
    """Wrap angles to [−π, π], rad (numpy), via ``atan2(sin a, cos a)``."""
    a = np.asarray(angle, dtype=float)
    return np.arctan2(np.sin(a), np.cos(a))


def wrap_angle_casadi(angle: Symbolic) -> Symbolic:
    """CasADi version of :func:`wrap_angle`."""
    return ca.atan2(ca.sin(angle), ca.cos(angle))


# Field specs (see :mod:`quadmpc.engine.validation`).
_GAIN = Vector(Real(lo=0.0), 3)
_LIMIT = Vector(Real(lo=0.0, lo_open=True), 3)


# Default gains: PidGains.from_bandwidth(VehicleParams(), 120, 0.9, 1) written
# out, so the defaults are readable and independent of the design helper.
# Per axis i with inertia I_i: K_P = I_i (ω² + 2ζωa), K_I = I_i a ω²,
# K_D = I_i (2ζω + a), with ω = 120 rad/s, ζ = 0.9, a = 1 rad/s.
_DEFAULT_KP = (146.16, 119.8512, 216.3168)
_DEFAULT_KI = (144.0, 118.08, 213.12)
_DEFAULT_KD = (2.17, 1.7794, 3.2116)


@dataclass(frozen=True)
class PidGains:
    """Gains of the attitude PID ``τ_i = K_P,i e_i + K_I,i ∫e_i + K_D,i ė_i`` (paper Remark 2).

    ``e = wrap(Θ_d − Θ)`` is the attitude error wrapped to [−π, π] (so a yaw
    reference near ±π never makes the vehicle spin the long way), evaluated
    at the start of every inner step and held over it (zero-order hold at
    the inner rate, 1 kHz by default). The torque is the generalised torque
    conjugate to the Euler angles (the input ``τ`` of the plant model).

    Design of the defaults (the paper gives no gains). Near hover
    ``J(Θ) ≈ diag(I)``, so each axis is ``I_i θ̈_i = τ_i``. The closed-loop
    characteristic polynomial ``I s³ + K_D s² + K_P s + K_I`` is placed at
    ``(s + a)(s² + 2ζωs + ω²)`` with ``ω = 120 rad/s``, ``ζ = 0.9`` and a slow
    integral pole ``a = 1 rad/s`` (:meth:`from_bandwidth`). The fast pair
    gives a 10–90 % rise time of about ``3/ω = 25 ms`` and 5 % settling in
    about 35 ms, well under the 0.1 s outer period; the slow pole leaves a
    small tail of amplitude ``≈ 2ζa/ω ≈ 1.5 %`` (the closed-loop zero of the
    integral term), far inside a 5 % band. A 0.1 rad step asks for a peak
    torque of about ``K_P × 0.1 ≈ 15 N·m`` on roll: the model has no rotor
    limits unless ``torque_limit`` is set.

    Parameters
    ----------
    kp : tuple of 3 float
        Proportional gains for (φ, θ, ψ), N·m/rad. Default
        ``(146.16, 119.8512, 216.3168)``. Valid: finite, ``>= 0``.
    ki : tuple of 3 float
        Integral gains, N·m/(rad·s). Default ``(144.0, 118.08, 213.12)``.
        Valid: finite, ``>= 0``.
    kd : tuple of 3 float
        Derivative gains, N·m·s/rad. Default ``(2.17, 1.7794, 3.2116)``.
        Valid: finite, ``>= 0``.
    integral_limit : tuple of 3 float
        Anti-windup by clamping: the integral state ``∫e`` is kept in
        ``[−limit, limit]``, rad·s. Default ``(0.05, 0.05, 0.05)`` (an
        integral torque of at most ``K_I × 0.05 ≈ 7 N·m`` on roll). Valid:
        finite, ``> 0``.
    derivative : {"measurement", "error"}
        ``"measurement"`` (default): ``ė = −Θ̇``, the measured Euler rate,
        so the step of ``Θ_d`` at every outer update (every 0.1 s) causes no
        derivative kick. ``"error"``: ``ė = Θ̇_d − Θ̇`` where ``Θ̇_d`` is the
        backward difference of the desired attitude over one inner step, an
        impulse of torque ``K_D ΔΘ_d / h`` on the first inner step after each
        outer update (the textbook derivative kick).
    torque_limit : tuple of 3 float or None
        Saturation ``|τ_i| <= limit_i``, N·m, applied after the PID sum.
        Default None (no saturation, as in the paper's model). Valid:
        finite, ``> 0``.

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.
    """

    kp: tuple[float, float, float] = _DEFAULT_KP
    ki: tuple[float, float, float] = _DEFAULT_KI
    kd: tuple[float, float, float] = _DEFAULT_KD
    integral_limit: tuple[float, float, float] = (0.05, 0.05, 0.05)
    derivative: str = "measurement"
    torque_limit: Optional[tuple[float, float, float]] = None

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "kp": _GAIN,
        "ki": _GAIN,
        "kd": _GAIN,
        "integral_limit": _LIMIT,
        "derivative": OneOf(DERIVATIVE_MODES),
        "torque_limit": OrNone(_LIMIT),
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)

    @classmethod
    def from_bandwidth(
        cls,
        params: VehicleParams,
        bandwidth: float = 120.0,
        damping: float = 0.9,
        integral_pole: float = 1.0,
        **kwargs: Any,
    ) -> "PidGains":
        """Gains placing the linearised closed-loop poles of each axis.

        The characteristic polynomial ``I_i s³ + K_D s² + K_P s + K_I`` of
        ``I_i θ̈ = τ`` under the PID is made equal to
        ``I_i (s + a)(s² + 2ζωs + ω²)``.

        Parameters
        ----------
        params : VehicleParams
            Principal inertia ``(I11, I22, I33)`` in kg·m².
        bandwidth : float
            Natural frequency ω of the dominant pair, rad/s, finite, > 0.
            Default 120.
        damping : float
            Damping ratio ζ of the dominant pair, finite, > 0. Default 0.9.
        integral_pole : float
            Real pole ``−a`` of the integral action, rad/s, finite, >= 0 (0
            gives a PD). Default 1.
        **kwargs
            Other :class:`PidGains` fields (``integral_limit``,
            ``derivative``, ``torque_limit``).

        Returns
        -------
        PidGains
        """
        InstanceOf(VehicleParams).check("params", params)
        w = Real(lo=0.0, lo_open=True, unit="rad/s").check("bandwidth", bandwidth)
        z = Real(lo=0.0, lo_open=True).check("damping", damping)
        a = Real(lo=0.0, unit="rad/s").check("integral_pole", integral_pole)
        inertia = np.asarray(params.inertia)
        return cls(
            kp=tuple(inertia * (w * w + 2.0 * z * w * a)),
            ki=tuple(inertia * (a * w * w)),
            kd=tuple(inertia * (2.0 * z * w + a)),
            **kwargs,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (stored in ``SimResult.info``)."""
        return {
            "kp": list(self.kp),
            "ki": list(self.ki),
            "kd": list(self.kd),
            "integral_limit": list(self.integral_limit),
            "derivative": self.derivative,
            "torque_limit": None if self.torque_limit is None else list(self.torque_limit),
        }


def pid_torque_casadi(
    gains: PidGains,
    euler_d: Symbolic,
    euler_d_rate: Symbolic,
    euler: Symbolic,
    euler_rate: Symbolic,
    integral: Symbolic,
    dt: float,
) -> tuple[Symbolic, Symbolic]:
    """One inner step of the attitude PID, as CasADi expressions.

    ``e = wrap(Θ_d − Θ)``; ``τ = K_P e + K_I z + K_D ė`` with the integral
    state ``z`` at the start of the step and ``ė`` per
    :attr:`PidGains.derivative`; then ``z⁺ = clip(z + e dt, −L, L)``
    (forward-Euler integration, anti-windup by clamping) and, if set, the
    torque saturation.

    Parameters
    ----------
    gains : PidGains
    euler_d : SX or MX, shape (3, 1)
        Desired attitude (φ_d, θ_d, ψ_d), rad.
    euler_d_rate : SX or MX, shape (3, 1)
        Rate of the desired attitude, rad/s (used by ``derivative="error"``
        only).
    euler, euler_rate : SX or MX, shape (3, 1)
        Measured Euler angles (rad) and rates (rad/s).
    integral : SX or MX, shape (3, 1)
        Integral state ``∫e``, rad·s.
    dt : float
        Inner step, s.

    Returns
    -------
    torque : SX or MX, shape (3, 1)
        Generalised torque τ, N·m, held over the step.
    integral_next : SX or MX, shape (3, 1)
        Integral state after the step, rad·s.
    """
    kp, ki, kd = ca.DM(gains.kp), ca.DM(gains.ki), ca.DM(gains.kd)
    limit = ca.DM(gains.integral_limit)
    error = wrap_angle_casadi(euler_d - euler)
    if gains.derivative == "measurement":
        error_rate = -euler_rate
    else:
        error_rate = euler_d_rate - euler_rate
    torque = kp * error + ki * integral + kd * error_rate
    if gains.torque_limit is not None:
        tmax = ca.DM(gains.torque_limit)
        torque = ca.fmin(ca.fmax(torque, -tmax), tmax)
    integral_next = ca.fmin(ca.fmax(integral + error * dt, -limit), limit)
    return torque, integral_next
