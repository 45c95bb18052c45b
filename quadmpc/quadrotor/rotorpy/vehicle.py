"""rotorpy's vehicle helpers: the allocation matrix, the hover rotor speed, the paper vehicle's rotors by old name.

The rotor values themselves are :class:`quadmpc.quadrotor.rotors.RotorpyVehicle`
(re-exported here, with :func:`~quadmpc.quadrotor.rotors.quad_params`), the
``rotors`` part of :class:`quadmpc.quadrotor.vehicle.Vehicle`. This module
never imports rotorpy.
"""

from __future__ import annotations

import math

import numpy as np

from quadmpc.engine.validation import OneOf
from quadmpc.quadrotor.names import ROTORPY_VEHICLES
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.rotors import ROTOR_DIRECTIONS, RotorpyVehicle, quad_params

__all__ = ["ROTOR_DIRECTIONS", "VEHICLE_NAMES", "RotorpyVehicle", "allocation_matrix", "hover_rotor_speed",
           "quad_params", "vehicle_preset"]

#: Names accepted by :func:`vehicle_preset`: the paper vehicle's rotors under their old names.
VEHICLE_NAMES: tuple[str, ...] = ROTORPY_VEHICLES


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
    directions ``RotorpyVehicle.rotor_directions``.
    """
    pos = vehicle.rotor_positions()
    f_to_tm = np.vstack([
        np.ones((1, 4)),
        np.hstack([np.cross(pos[i], np.array([0, 0, 1])).reshape(-1, 1)[0:2] for i in range(4)]),
        (vehicle.k_m / vehicle.k_eta * np.asarray(vehicle.rotor_directions, dtype=float)).reshape(1, -1),
    ])
    return np.linalg.inv(f_to_tm)


def hover_rotor_speed(params: VehicleParams, vehicle: RotorpyVehicle) -> float:
    """Rotor speed at which the four rotors carry the weight, ``sqrt(m g / (4 k_eta))``, rad/s."""
    return math.sqrt(params.mass * params.gravity / (4.0 * vehicle.k_eta))
