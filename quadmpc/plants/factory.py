"""The plants by name: :data:`PLANT_NAMES` and :func:`make_plant`."""

from __future__ import annotations

from typing import Union

from quadmpc.params import VehicleParams
from quadmpc.plants.point_mass import PointMassPlant
from quadmpc.plants.rigid_body import RigidBodyPlant
from quadmpc.validation import OneOf

__all__ = ["PLANT_NAMES", "make_plant"]

#: Plant names of the command line, the scenarios and the sweeps.
PLANT_NAMES: tuple[str, ...] = ("rigid", "pointmass")


def make_plant(name: str, params: VehicleParams, outer_dt: float) -> Union[RigidBodyPlant, PointMassPlant]:
    """The plant settings (not compiled) of a plant name.

    Parameters
    ----------
    name : {"rigid", "pointmass"}
        Rigid body under the attitude PID (SPEC §2, §6) or the point mass.
    params : VehicleParams
        The true vehicle (may differ from the controller's model).
    outer_dt : float
        Controller period, s: the plant's outer period.

    Returns
    -------
    RigidBodyPlant or PointMassPlant

    Raises
    ------
    quadmpc.validation.FieldError
        Unknown ``name`` (the message lists the valid names) or invalid
        ``params``/``outer_dt``.
    """
    OneOf(PLANT_NAMES).check("plant", name)
    if name == "rigid":
        return RigidBodyPlant(params=params, outer_dt=outer_dt)
    return PointMassPlant(params=params, outer_dt=outer_dt)
