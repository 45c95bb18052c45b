"""The rotorpy vehicle: quadmpc's :class:`~quadmpc.quadrotor.params.VehicleParams` plus rotor, arm and drag values.

:class:`RotorpyVehicle` holds what rotorpy's ``Multirotor`` needs beyond mass
and inertia. Its defaults (``paper-hummingbird``) are rotorpy's
*hummingbird* parameter dictionary (``rotorpy.vehicles.hummingbird_params``)
with the paper's mass and inertia (1.12 kg; 0.01, 0.0082, 0.0148 kg·m², from
``VehicleParams``), an X frame with 0.225 m arms, 0.127 m rotors,
``k_eta = 1.0e-5 N/(rad/s)²`` and ``k_m = 2.44e-7 N·m/(rad/s)²``, rotor
speeds 0–707 rad/s (4 × 1e-5 × 707² = 19.99 N of thrust at most; hover,
10.99 N, needs 55 % of it), hummingbird's drag and motor constants and
rotorpy's hummingbird attitude gains (``kp_att = 544``, ``kd_att = 46.64``).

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

from quadmpc.engine.validation import FieldError, Flag, InstanceOf, OneOf, Real, Spec, Vector, check_fields
from quadmpc.quadrotor.names import ROTORPY_VEHICLES
from quadmpc.quadrotor.params import VehicleParams

__all__ = ["VEHICLE_NAMES", "RotorpyVehicle", "allocation_matrix", "hover_rotor_speed", "quad_params", "vehicle_preset"]

#: Names accepted by :func:`vehicle_preset` (``--rotorpy-vehicle`` on the command line).
VEHICLE_NAMES: tuple[str, ...] = ROTORPY_VEHICLES


def _positive(hi: float) -> Real:
    return Real(lo=0.0, hi=hi, lo_open=True)


def _nonneg(hi: float) -> Real:
    return Real(lo=0.0, hi=hi)


@dataclass(frozen=True)
class RotorpyVehicle:
    """Rotor, arm, drag, motor and attitude-loop values of a rotorpy quadrotor (X frame, 4 rotors).

    Rotor i sits at ``arm_length × (±1/√2, ±1/√2, 0)`` in the body frame in
    rotorpy's order (front-left ``(+,+)``, front-right ``(+,−)``, back-right
    ``(−,−)``, back-left ``(−,+)``), spinning in directions ``(+1, −1, +1, −1)``.

    Parameters
    ----------
    arm_length : float
        Distance from the centre of mass to each rotor hub, m. Default 0.225.
        Valid: (0, 10].
    rotor_radius : float
        Rotor radius, m (descriptive; rotorpy's dynamics do not use it).
        Default 0.127. Valid: (0, 10].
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

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.
    """

    arm_length: float = 0.225
    rotor_radius: float = 0.127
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

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`); rotor_speed_min < rotor_speed_max besides.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "arm_length": _positive(10.0),
        "rotor_radius": _positive(10.0),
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
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        if not self.rotor_speed_min < self.rotor_speed_max:
            raise FieldError(
                "RotorpyVehicle.rotor_speed_min",
                f"RotorpyVehicle.rotor_speed_min ({self.rotor_speed_min:g}) must be < rotor_speed_max "
                f"({self.rotor_speed_max:g}) rad/s",
            )

    @property
    def max_thrust(self) -> float:
        """Largest collective thrust, ``4 k_eta ω_max²``, N."""
        return 4.0 * self.k_eta * self.rotor_speed_max**2

    def rotor_positions(self) -> np.ndarray:
        """Rotor hub positions in the body frame, m, shape (4, 3) (rotorpy's order)."""
        s = self.arm_length * 0.70710678118
        return np.array([[s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0], [-s, s, 0.0]])

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {
            "arm_length": self.arm_length, "rotor_radius": self.rotor_radius, "k_eta": self.k_eta, "k_m": self.k_m,
            "rotor_speed_min": self.rotor_speed_min, "rotor_speed_max": self.rotor_speed_max, "c_d": list(self.c_d),
            "k_d": self.k_d, "k_z": self.k_z, "k_h": self.k_h, "k_flap": self.k_flap, "tau_m": self.tau_m,
            "kp_att": self.kp_att, "kd_att": self.kd_att, "aero": self.aero,
        }


#: Rotor spin directions (rotorpy's hummingbird order).
ROTOR_DIRECTIONS: tuple[int, int, int, int] = (1, -1, 1, -1)


def vehicle_preset(name: str) -> RotorpyVehicle:
    """The vehicle named ``name`` (one of :data:`VEHICLE_NAMES`).

    ``paper-hummingbird`` is the issue-10 vehicle (the defaults);
    ``paper-hummingbird-noaero`` the same with rotorpy's aerodynamics off.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the valid ones).
    """
    name = OneOf(VEHICLE_NAMES, bare=True).check("rotorpy vehicle", name)
    return RotorpyVehicle(aero=name != "paper-hummingbird-noaero")


def allocation_matrix(vehicle: RotorpyVehicle) -> np.ndarray:
    """rotorpy's ``Multirotor.TM_to_f``: ``[thrust (N), body moment (3, N·m)]`` -> rotor thrusts (N), shape (4, 4).

    The inverse of ``f_to_TM = [1 1 1 1; (r_i × e3)_xy; (k_m/k_eta) dir_i]``
    with the rotor positions :meth:`RotorpyVehicle.rotor_positions` and spin
    directions :data:`ROTOR_DIRECTIONS`.
    """
    pos = vehicle.rotor_positions()
    f_to_tm = np.vstack([
        np.ones((1, 4)),
        np.hstack([np.cross(pos[i], np.array([0, 0, 1])).reshape(-1, 1)[0:2] for i in range(4)]),
        (vehicle.k_m / vehicle.k_eta * np.asarray(ROTOR_DIRECTIONS, dtype=float)).reshape(1, -1),
    ])
    return np.linalg.inv(f_to_tm)


def hover_rotor_speed(params: VehicleParams, vehicle: RotorpyVehicle) -> float:
    """Rotor speed at which the four rotors carry the weight, ``sqrt(m g / (4 k_eta))``, rad/s."""
    return math.sqrt(params.mass * params.gravity / (4.0 * vehicle.k_eta))


def quad_params(params: VehicleParams, vehicle: RotorpyVehicle) -> dict[str, Any]:
    """rotorpy's parameter dictionary for this vehicle.

    Parameters
    ----------
    params : VehicleParams
        Mass (kg) and principal inertia (kg·m²; no products of inertia).
    vehicle : RotorpyVehicle
        Rotor, arm, drag, motor and attitude-gain values.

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
    return {
        "mass": params.mass, "Ixx": ixx, "Iyy": iyy, "Izz": izz, "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
        "num_rotors": 4, "rotor_radius": vehicle.rotor_radius,
        "rotor_pos": {f"r{i + 1}": pos[i].copy() for i in range(4)},
        "rotor_directions": np.array(ROTOR_DIRECTIONS), "rI": np.zeros(3),
        "c_Dx": vehicle.c_d[0], "c_Dy": vehicle.c_d[1], "c_Dz": vehicle.c_d[2],
        "k_eta": vehicle.k_eta, "k_m": vehicle.k_m, "k_d": vehicle.k_d, "k_z": vehicle.k_z, "k_h": vehicle.k_h,
        "k_flap": vehicle.k_flap, "tau_m": vehicle.tau_m,
        "rotor_speed_min": vehicle.rotor_speed_min, "rotor_speed_max": vehicle.rotor_speed_max,
        "motor_noise_std": 0.0, "k_w": 1, "k_v": 10, "kp_att": vehicle.kp_att, "kd_att": vehicle.kd_att,
    }
