"""The plants by name: :data:`PLANT_NAMES` and :func:`make_plant`.

Above both :mod:`quadmpc.quadrotor.plants` and :mod:`quadmpc.quadrotor.rotorpy`
(the rotorpy plant is built on the plants package), so neither imports the other back.
"""

from __future__ import annotations

from typing import Any

from quadmpc.engine.validation import OneOf
from quadmpc.quadrotor.names import PLANT_NAMES
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.inner import PidGains
from quadmpc.quadrotor.plants import Plant, PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.rotorpy import require_rotorpy
from quadmpc.quadrotor.rotorpy.plant import INNER_LOOPS, RotorpyPlant
from quadmpc.quadrotor.rotorpy.wind import WindSpec
from quadmpc.quadrotor.vehicle import Vehicle, vehicle_of

#: Bandwidth of the rigid plant's attitude PID on a vehicle other than the paper's, rad/s: the design of the
#: default gains (:class:`~quadmpc.quadrotor.inner.PidGains`, 120 rad/s, ζ = 0.9) placed on its inertia.
RIGID_PID_BANDWIDTH = 120.0

__all__ = ["make_plant", "require_plant"]


def require_plant(name: str) -> None:
    """Raise :class:`quadmpc.quadrotor.rotorpy.RotorpyMissing` (one line saying how to install it) if ``name`` is
    ``"rotorpy"`` and rotorpy is not installed; nothing otherwise."""
    if name == "rotorpy":
        require_rotorpy()


def make_plant(name: str, vehicle: Vehicle | VehicleParams, outer_dt: float, *, rotorpy_wind: Any = None,
               rotorpy_inner: str = "rotorpy", tuned_for: Vehicle | None = None) -> Plant:
    """The plant settings (not compiled) of a plant name, flying a vehicle.

    Parameters
    ----------
    name : {"rigid", "pointmass", "rotorpy"}
        Rigid body under the attitude PID (paper eqs. 1-2, Remark 2), the point mass, or
        rotorpy's multirotor (docs/rotorpy.md, :class:`quadmpc.quadrotor.rotorpy.plant.RotorpyPlant`).
    vehicle : Vehicle or VehicleParams
        The true vehicle (may differ from the controller's model); the plant records it
        (``airframe``). Bare ``VehicleParams`` fly on the paper vehicle's rotors
        (:func:`~quadmpc.quadrotor.vehicle.vehicle_of`) and its attitude gains. The rotorpy plant needs the
        vehicle's rotors; the rigid plant takes the diagonal of the inertia and refuses
        products of inertia.
    outer_dt : float
        Controller period, s: the plant's outer period.
    rotorpy_wind : quadmpc.quadrotor.rotorpy.wind.WindSpec, optional
        Wind of the rotorpy plant, default none (ignored by the other plants).
    tuned_for : Vehicle, optional
        The vehicle the rigid plant's attitude PID is tuned for, default ``vehicle`` (a
        mass-mismatch run tunes it for the nominal vehicle): the paper's gains
        (:class:`~quadmpc.quadrotor.inner.PidGains`) on the paper vehicle, else
        :meth:`PidGains.from_bandwidth` at :data:`RIGID_PID_BANDWIDTH`.
    rotorpy_inner : {"rotorpy", "quadmpc"}
        Attitude loop of the rotorpy plant (:data:`quadmpc.quadrotor.rotorpy.plant.INNER_LOOPS`):
        rotorpy's ``cmd_ctatt`` controller (default) or quadmpc's inner loop
        feeding rotorpy's motor-speed commands.

    Returns
    -------
    RigidBodyPlant, PointMassPlant or RotorpyPlant

    Raises
    ------
    quadmpc.engine.validation.FieldError
        Unknown ``name`` (the message lists the valid names) or invalid
        ``params``/``outer_dt``.
    """
    OneOf(PLANT_NAMES).check("plant", name)
    if isinstance(vehicle, VehicleParams):
        # Bare parameters: the paper vehicle's rotors and attitude gains, as a plant built from them has.
        tuned_for = vehicle_of(VehicleParams()) if tuned_for is None else tuned_for
        vehicle = vehicle_of(vehicle)
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle must be a Vehicle or VehicleParams, got {type(vehicle).__name__}")
    params = vehicle.params
    if name == "pointmass":
        return PointMassPlant(params=params, outer_dt=outer_dt, airframe=vehicle)
    if name == "rigid":
        if vehicle.has_inertia_products:
            raise ValueError(f"Vehicle.inertia: the rigid plant takes principal axes (a diagonal inertia); vehicle "
                             f"{vehicle.name!r} has products of inertia: fly it on the rotorpy plant")
        tuned = vehicle if tuned_for is None else tuned_for
        gains = (PidGains() if tuned.params == VehicleParams()
                 else PidGains.from_bandwidth(tuned.params, RIGID_PID_BANDWIDTH))
        return RigidBodyPlant(params=params, outer_dt=outer_dt, gains=gains, airframe=vehicle)
    OneOf(INNER_LOOPS).check("rotorpy_inner", rotorpy_inner)
    rotors = vehicle.require_rotors()
    return RotorpyPlant(params=params, vehicle=rotors,
                        wind=rotorpy_wind if rotorpy_wind is not None else WindSpec(), outer_dt=outer_dt,
                        inner=rotorpy_inner, airframe=vehicle)
