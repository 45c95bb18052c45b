"""The rotor part of a vehicle: rotor layout, rotor and frame aerodynamics, motors, attitude gains.

:class:`RotorpyVehicle` holds what rotorpy's ``Multirotor`` needs beyond mass
and the diagonal of the inertia; it is the ``rotors`` part of the one vehicle
description, :class:`quadmpc.quadrotor.vehicle.Vehicle` (which builds it from
rotorpy's ``quad_params`` and from TOML files). Its defaults (the ``paper``
vehicle's rotors) are rotorpy's *hummingbird* parameter dictionary
(``rotorpy.vehicles.hummingbird_params``) with the paper's mass and inertia
(1.12 kg; 0.01, 0.0082, 0.0148 kg·m², from ``VehicleParams``), an X frame
with 0.225 m arms, 0.127 m rotors, ``k_eta = 1.0e-5 N/(rad/s)²`` and
``k_m = 2.44e-7 N·m/(rad/s)²``, rotor speeds 0–707 rad/s
(4 × 1e-5 × 707² = 19.99 N of thrust at most; hover, 10.99 N, needs 55 % of
it), hummingbird's drag and motor constants and rotorpy's hummingbird
attitude gains (``kp_att = 544``, ``kd_att = 46.64``).

:func:`quad_params` turns a ``VehicleParams`` and a ``RotorpyVehicle`` into
rotorpy's parameter dictionary (the format of
``rotorpy.vehicles.hummingbird_params.quad_params``), so the same numbers
drive rotorpy's own ``Multirotor`` and quadmpc's compiled copy of it
(:mod:`quadmpc.quadrotor.rotorpy.plant`). This module never imports rotorpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, Mapping

import numpy as np

from quadmpc.engine.validation import FieldError, Flag, InstanceOf, OneOf, OrNone, Real, Spec, Vector, check_fields
from quadmpc.quadrotor.params import VehicleParams

__all__ = ["ROTOR_DIRECTIONS", "RotorpyVehicle", "quad_params"]

#: Rotor spin directions of rotorpy's X frames (front-left, front-right, back-right, back-left).
ROTOR_DIRECTIONS: tuple[int, int, int, int] = (1, -1, 1, -1)
# Physical ceilings of a hub position (m) and of a product of inertia (kg·m²).
_MAX_ARM = 10.0
_MAX_INERTIA = 1e4
# Relative agreement asked of an arm length given beside explicit hub positions.
_ARM_RTOL = 1e-6


def _positive(hi: float) -> Real:
    return Real(lo=0.0, hi=hi, lo_open=True)


def _nonneg(hi: float) -> Real:
    return Real(lo=0.0, hi=hi)


@dataclass(frozen=True)
class RotorpyVehicle:
    """Rotor, arm, drag, motor and attitude-loop values of a rotorpy quadrotor (X frame, 4 rotors).

    Without ``rotor_pos``, rotor i sits at ``arm_length × (±1/√2, ±1/√2, 0)``
    in the body frame in rotorpy's order (front-left ``(+,+)``, front-right
    ``(+,−)``, back-right ``(−,−)``, back-left ``(−,+)``), spinning in
    directions ``(+1, −1, +1, −1)``.

    Parameters
    ----------
    arm_length : float or None
        Distance from the centre of mass to each rotor hub, m. Default 0.225.
        Valid: (0, 10]; None only with ``rotor_pos``. Beside ``rotor_pos`` it
        must agree with the largest hub distance (relative 1e-6).
    rotor_radius : float or None
        Rotor radius, m (descriptive; rotorpy's dynamics do not use it, and
        rotorpy's crazyflie does not state it). Default 0.127. Valid: (0, 10]
        or None.
    rotor_pos : tuple of 4 (x, y, z) or None
        Rotor hub positions in the body frame, m (rotorpy's ``rotor_pos``
        ``r1`` … ``r4``), each coordinate in [−10, 10]. Default None: the X
        frame of ``arm_length``.
    rotor_directions : tuple of 4 int
        Spin direction of each rotor, +1 or −1 (rotorpy's
        ``rotor_directions``). Default ``(1, −1, 1, −1)``.
    inertia_products : tuple of 3 float
        Products of inertia ``(Ixy, Iyz, Ixz)``, kg·m², of the full inertia
        matrix rotorpy's rigid body uses (the diagonal is
        ``VehicleParams.inertia``). Default (0, 0, 0). Valid: each in
        [−1e4, 1e4] (the matrix is checked positive definite by
        :class:`~quadmpc.quadrotor.vehicle.Vehicle`).
    k_eta : float
        Thrust coefficient, rotor thrust ``k_eta ω²``, N/(rad/s)². Default
        1.0e-5. Valid: (0, 1].
    k_m : float
        Yaw-moment coefficient, ``k_m ω²``, N·m/(rad/s)². Default 2.44e-7.
        Valid: (0, 1].
    rotor_speed_min, rotor_speed_max : float
        Rotor speed limits, rad/s. Defaults 0 and 707. Valid:
        ``0 <= min < max <= 1e5``.
    c_d : tuple of 3 float
        Parasitic (frame) drag ``D = −‖v_a‖ diag(c_d) v_a`` in body axes,
        N/(m/s)². Default (0.005, 0.005, 0.01) (hummingbird). Valid: each in
        [0, 10].
    k_d : float
        Rotor drag (H-force) coefficient, in-plane, N/(rad/s · m/s). Default
        1.19e-4. Valid: [0, 1].
    k_z : float
        Induced-inflow coefficient, along body z, N/(rad/s · m/s). Default
        2.32e-4. Valid: [0, 1].
    k_h : float
        Translational-lift coefficient, N/(m/s)². Default 3.39e-3. Valid:
        [0, 1].
    k_flap : float
        Flapping-moment coefficient, N·m/(rad/s · m/s). Default 0
        (hummingbird). Valid: [0, 1].
    tau_m : float
        First-order motor time constant, s. Default 0.005. Valid: (0, 1].
    kp_att, kd_att : float
        Gains of rotorpy's attitude controller for ``cmd_ctatt``
        (``M = I (−kp_att e_R − kd_att ω) + ω × I ω``), 1/s² and 1/s.
        Defaults 544 and 46.64 (hummingbird; a bandwidth of about 23 rad/s).
        Valid: kp in (0, 1e6], kd in [0, 1e4].
    aero : bool
        Whether rotorpy's aerodynamic forces (frame drag, rotor drag,
        translational lift, flapping) act. Default True.
    k_w, k_v : float
        rotorpy's body-rate gain (``cmd_ctbr``, 1/s) and world-velocity gain
        (``cmd_vel``, 1/s), carried for rotorpy's other control abstractions
        (quadmpc's plant flies ``cmd_ctatt``). Defaults 1 and 10
        (hummingbird). Valid: each in [0, 1e6].

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.
    """

    arm_length: float | None = 0.225
    rotor_radius: float | None = 0.127
    k_eta: float = 1.0e-5
    k_m: float = 2.44e-7
    rotor_speed_min: float = 0.0
    rotor_speed_max: float = 707.0
    c_d: tuple[float, float, float] = (0.005, 0.005, 0.01)
    k_d: float = 1.19e-4
    k_z: float = 2.32e-4
    k_h: float = 3.39e-3
    k_flap: float = 0.0
    tau_m: float = 0.005
    kp_att: float = 544.0
    kd_att: float = 46.64
    aero: bool = True
    k_w: float = 1.0
    k_v: float = 10.0
    rotor_pos: tuple | None = None
    rotor_directions: tuple = ROTOR_DIRECTIONS
    inertia_products: tuple = (0.0, 0.0, 0.0)

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`); rotor_speed_min < rotor_speed_max besides.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "arm_length": OrNone(_positive(_MAX_ARM)),
        "rotor_radius": OrNone(_positive(10.0)),
        "k_eta": _positive(1.0),
        "k_m": _positive(1.0),
        "tau_m": _positive(1.0),
        "kp_att": _positive(1e6),
        "k_d": _nonneg(1.0),
        "k_z": _nonneg(1.0),
        "k_h": _nonneg(1.0),
        "k_flap": _nonneg(1.0),
        "kd_att": _nonneg(1e4),
        "rotor_speed_min": _nonneg(1e5),
        "rotor_speed_max": _nonneg(1e5),
        "c_d": Vector(_nonneg(10.0), 3),
        "aero": Flag(),
        "k_w": _nonneg(1e6),
        "k_v": _nonneg(1e6),
        "rotor_pos": OrNone(Vector(Vector(Real(lo=-_MAX_ARM, hi=_MAX_ARM, unit="m"), 3), 4)),
        "rotor_directions": Vector(OneOf((1, -1)), 4),
        "inertia_products": Vector(Real(lo=-_MAX_INERTIA, hi=_MAX_INERTIA, unit="kg·m²"), 3),
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        if not self.rotor_speed_min < self.rotor_speed_max:
            raise FieldError(
                "RotorpyVehicle.rotor_speed_min",
                f"RotorpyVehicle.rotor_speed_min ({self.rotor_speed_min:g}) must be < rotor_speed_max "
                f"({self.rotor_speed_max:g}) rad/s",
            )
        if self.rotor_pos is None:
            if self.arm_length is None:
                raise FieldError("RotorpyVehicle.arm_length", "RotorpyVehicle.arm_length must be a finite number "
                                 "in (0, 10] m when rotor_pos is not given, got None")
        elif self.arm_length is not None:
            hub = max(math.hypot(*p) for p in self.rotor_pos)
            if abs(hub - self.arm_length) > _ARM_RTOL * self.arm_length:
                raise FieldError("RotorpyVehicle.arm_length",
                                 f"RotorpyVehicle.arm_length ({self.arm_length:g} m) must agree with rotor_pos "
                                 f"(largest hub distance {hub:g} m), or be None")

    @property
    def hub_distance(self) -> float:
        """Largest distance of a rotor hub from the centre of mass, m (``arm_length`` of an X frame)."""
        return float(max(np.linalg.norm(self.rotor_positions(), axis=1)))

    @property
    def max_thrust(self) -> float:
        """Largest collective thrust, ``4 k_eta ω_max²``, N."""
        return 4.0 * self.k_eta * self.rotor_speed_max**2

    def rotor_positions(self) -> np.ndarray:
        """Rotor hub positions in the body frame, m, shape (4, 3) (rotorpy's order)."""
        if self.rotor_pos is not None:
            return np.array(self.rotor_pos, dtype=float)
        s = self.arm_length * 0.70710678118
        return np.array([[s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0], [-s, s, 0.0]])

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {
            "arm_length": self.arm_length, "rotor_radius": self.rotor_radius, "k_eta": self.k_eta, "k_m": self.k_m,
            "rotor_speed_min": self.rotor_speed_min, "rotor_speed_max": self.rotor_speed_max, "c_d": list(self.c_d),
            "k_d": self.k_d, "k_z": self.k_z, "k_h": self.k_h, "k_flap": self.k_flap, "tau_m": self.tau_m,
            "kp_att": self.kp_att, "kd_att": self.kd_att, "aero": self.aero, "k_w": self.k_w, "k_v": self.k_v,
            "rotor_pos": None if self.rotor_pos is None else [list(p) for p in self.rotor_pos],
            "rotor_directions": list(self.rotor_directions), "inertia_products": list(self.inertia_products),
        }


def quad_params(params: VehicleParams, vehicle: RotorpyVehicle) -> dict[str, Any]:
    """rotorpy's parameter dictionary for this vehicle.

    Parameters
    ----------
    params : VehicleParams
        Mass (kg) and the diagonal of the inertia (kg·m²).
    vehicle : RotorpyVehicle
        Rotor, arm, drag, motor and attitude-gain values, and the products of inertia.

    Returns
    -------
    dict
        The keys of ``rotorpy.vehicles.hummingbird_params.quad_params``
        (``mass``, ``Ixx`` … ``Ixz``, ``num_rotors``, ``rotor_radius``,
        ``rotor_pos``, ``rotor_directions``, ``rI``, ``c_Dx/y/z``, ``k_eta``,
        ``k_m``, ``k_d``, ``k_z``, ``k_h``, ``k_flap``, ``tau_m``,
        ``rotor_speed_min/max``, ``motor_noise_std`` (0), ``k_w``, ``k_v``,
        ``kp_att``, ``kd_att``), ready for ``rotorpy.vehicles.multirotor.
        Multirotor`` and ``rotorpy.controllers.quadrotor_control.SE3Control``.
    """
    InstanceOf(VehicleParams).check("params", params)
    InstanceOf(RotorpyVehicle).check("vehicle", vehicle)
    pos = vehicle.rotor_positions()
    ixx, iyy, izz = params.inertia
    ixy, iyz, ixz = vehicle.inertia_products
    radius = {} if vehicle.rotor_radius is None else {"rotor_radius": vehicle.rotor_radius}
    return {
        "mass": params.mass, "Ixx": ixx, "Iyy": iyy, "Izz": izz, "Ixy": ixy, "Iyz": iyz, "Ixz": ixz,
        "num_rotors": 4, **radius,
        "rotor_pos": {f"r{i + 1}": pos[i].copy() for i in range(4)},
        "rotor_directions": np.array(vehicle.rotor_directions), "rI": np.zeros(3),
        "c_Dx": vehicle.c_d[0], "c_Dy": vehicle.c_d[1], "c_Dz": vehicle.c_d[2],
        "k_eta": vehicle.k_eta, "k_m": vehicle.k_m, "k_d": vehicle.k_d, "k_z": vehicle.k_z, "k_h": vehicle.k_h,
        "k_flap": vehicle.k_flap, "tau_m": vehicle.tau_m,
        "rotor_speed_min": vehicle.rotor_speed_min, "rotor_speed_max": vehicle.rotor_speed_max,
        "motor_noise_std": 0.0, "k_w": vehicle.k_w, "k_v": vehicle.k_v, "kp_att": vehicle.kp_att, "kd_att": vehicle.kd_att,
    }
