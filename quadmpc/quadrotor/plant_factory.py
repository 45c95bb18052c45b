"""The plants by name: :data:`PLANT_NAMES` and :func:`make_plant`.

Above both :mod:`quadmpc.quadrotor.plants` and :mod:`quadmpc.quadrotor.rotorpy`
(the rotorpy plant is built on the plants package), so neither imports the other back.
"""

from __future__ import annotations

from typing import Any

from quadmpc.engine.validation import OneOf
from quadmpc.quadrotor.names import PLANT_NAMES
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants import Plant, PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.rotorpy import require_rotorpy
from quadmpc.quadrotor.rotorpy.plant import INNER_LOOPS, RotorpyPlant
from quadmpc.quadrotor.rotorpy.vehicle import VEHICLE_NAMES, vehicle_preset
from quadmpc.quadrotor.rotorpy.wind import WindSpec

__all__ = ["make_plant", "require_plant"]


def require_plant(name: str) -> None:
    """Raise :class:`quadmpc.quadrotor.rotorpy.RotorpyMissing` (one line saying how to install it) if ``name`` is
    ``"rotorpy"`` and rotorpy is not installed; nothing otherwise."""
    if name == "rotorpy":
        require_rotorpy()


def make_plant(name: str, params: VehicleParams, outer_dt: float, *, rotorpy_wind: Any = None,
               rotorpy_vehicle: str = "paper-hummingbird", rotorpy_inner: str = "rotorpy") -> Plant:
    """The plant settings (not compiled) of a plant name.

    Parameters
    ----------
    name : {"rigid", "pointmass", "rotorpy"}
        Rigid body under the attitude PID (paper eqs. 1-2, Remark 2), the point mass, or
        rotorpy's multirotor (docs/rotorpy.md, :class:`quadmpc.quadrotor.rotorpy.plant.RotorpyPlant`).
    params : VehicleParams
        The true vehicle (may differ from the controller's model).
    outer_dt : float
        Controller period, s: the plant's outer period.
    rotorpy_wind : quadmpc.quadrotor.rotorpy.wind.WindSpec, optional
        Wind of the rotorpy plant, default none (ignored by the other plants).
    rotorpy_vehicle : str
        Vehicle preset of the rotorpy plant
        (:data:`quadmpc.quadrotor.rotorpy.vehicle.VEHICLE_NAMES`), default the issue-10 vehicle.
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
    if name == "rigid":
        return RigidBodyPlant(params=params, outer_dt=outer_dt)
    if name == "pointmass":
        return PointMassPlant(params=params, outer_dt=outer_dt)
    OneOf(VEHICLE_NAMES).check("rotorpy_vehicle", rotorpy_vehicle)
    OneOf(INNER_LOOPS).check("rotorpy_inner", rotorpy_inner)
    return RotorpyPlant(params=params, vehicle=vehicle_preset(rotorpy_vehicle),
                        wind=rotorpy_wind if rotorpy_wind is not None else WindSpec(), outer_dt=outer_dt,
                        inner=rotorpy_inner)
