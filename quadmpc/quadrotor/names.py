"""The quadrotor application's names that a command line offers before any work: no CasADi, no numpy.

Controllers, plants, presets, references, gusts and the rotorpy plant's
options are named here once; the modules that define them import their names
from here, and ``quadmpc <command> --help`` (which declares its choices from
them) loads nothing numerical.
"""

from __future__ import annotations

__all__ = [
    "CONTROLLER_NAMES",
    "DISTURBANCE_MODES",
    "EXPORTABLE",
    "FIRST_INTERVALS",
    "GUST_PRESET_NAMES",
    "PLANT_NAMES",
    "PRESET_NAMES",
    "REFERENCE_NAMES",
    "ROTORPY_INNER_LOOPS",
    "ROTORPY_VEHICLES",
    "ROTORPY_WIND_KINDS",
    "VEHICLE_ALIASES",
    "VEHICLE_NAMES",
    "latency_problem",
]

#: Controllers of the registry (:func:`quadmpc.quadrotor.controllers.make_controller`).
CONTROLLER_NAMES: tuple[str, ...] = ("improved", "improved-python", "cgmres", "mcgmres", "ipopt", "smc")
#: Controllers that :func:`quadmpc.quadrotor.export.export_controller` writes as C.
EXPORTABLE: tuple[str, ...] = ("improved", "cgmres", "mcgmres")
#: Values of :attr:`quadmpc.quadrotor.controllers.ControllerConfig.first_interval`.
FIRST_INTERVALS: tuple[str, ...] = ("step", "update")
#: Plants by name (:func:`quadmpc.quadrotor.plant_factory.make_plant`).
PLANT_NAMES: tuple[str, ...] = ("rigid", "pointmass", "rotorpy")
#: Named configurations (:func:`quadmpc.quadrotor.presets.preset_config`).
PRESET_NAMES: tuple[str, ...] = ("offset-free",)
#: Named references (:func:`quadmpc.quadrotor.references.make_reference`).
REFERENCE_NAMES: tuple[str, ...] = ("lissajous", "hover", "step", "circle", "figure8", "helix")
#: Valid values of :attr:`quadmpc.quadrotor.disturbances.Disturbance.mode`.
DISTURBANCE_MODES: tuple[str, ...] = ("acceleration", "drag")
#: The paper's gust presets (§4.4), in the order of
#: :data:`quadmpc.quadrotor.disturbances.GUST_PRESET_VECTORS`.
GUST_PRESET_NAMES: tuple[str, ...] = ("none", "small", "strong")
#: Wind models of the rotorpy plant (:data:`quadmpc.quadrotor.rotorpy.wind.WIND_KINDS`).
ROTORPY_WIND_KINDS: tuple[str, ...] = ("none", "constant", "dryden")
#: Vehicles of the rotorpy plant under their old names (:func:`quadmpc.quadrotor.rotorpy.vehicle.vehicle_preset`).
ROTORPY_VEHICLES: tuple[str, ...] = ("paper-hummingbird", "paper-hummingbird-noaero")
#: Named vehicles (:func:`quadmpc.quadrotor.vehicle.vehicle_from_name`): the paper's, rotorpy's hummingbird and
#: crazyflie. ``--vehicle`` takes one of these or a TOML vehicle file.
VEHICLE_NAMES: tuple[str, ...] = ("paper", "hummingbird", "crazyflie")
#: Older names that ``--vehicle`` also takes: the paper vehicle, and the paper vehicle without rotorpy's aerodynamics.
VEHICLE_ALIASES: tuple[str, ...] = ROTORPY_VEHICLES
#: Attitude loops of the rotorpy plant (:data:`quadmpc.quadrotor.rotorpy.plant.INNER_LOOPS`).
ROTORPY_INNER_LOOPS: tuple[str, ...] = ("rotorpy", "quadmpc")


def latency_problem(latency: float, horizon: int, step: float) -> str | None:
    """Why ``latency`` (s) is not a valid measurement delay for a horizon of N intervals of δ (s), or None.

    The one statement of the rule (a delay in [0, N·δ): the controller's
    prediction must reach past it), for the settings and the command line.
    """
    span = horizon * step
    if isinstance(latency, bool) or not isinstance(latency, (int, float)) or not 0.0 <= latency < span:
        return f"must be a number of seconds in [0, N·δ) = [0, {span:g}) (shorter than the prediction horizon), " \
               f"got {latency!r}"
    return None
