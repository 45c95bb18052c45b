"""Named controller configurations beyond the paper.

``offset-free``: the one configuration with which C/GMRES tracks the lissajous
on rotorpy in wind within a few mm (docs/rotorpy.md, "Offset-free NMPC on rotorpy").
Relative to the paper's controller it changes:

================  ===========================================================
update rate       100 Hz (Δt = 10 ms; the shooting interval δ stays 0.1 s, N = 10)
prediction        RK4, first interval = Δt (``first_interval="update"``)
weights           Q = diag(400, 400, 1280, 300, 340, 160): the paper's position
                  weights × 4, velocity weights, R, P and ρ = 1 as the paper
estimator         the [p, v, d] Kalman filter of :mod:`quadmpc.quadrotor.estimation` at
                  ω_d = 4 rad/s with the plant's force lag, linear rotor drag
                  and thrust limit (:func:`~quadmpc.quadrotor.estimation.estimator_for_plant`)
model drag        the same linear rotor drag D in the prediction model
                  (``model_drag``; the ``paper-hummingbird`` vehicle: (0.2495, 0.2495,
                  0.4864) N·s/m; 0 on the own plants)
ζ_aux gains       k1 = 6, k2 = 7 (paper: 4, 4; the other SMC settings as the
                  paper): the auxiliary law of the Lyapunov check as stiff as
                  the retuned NMPC, so that ``improved`` is not worse than
                  ``cgmres`` (within 10 % of it); only the C/GMRES
                  controllers' ζ_aux, the standalone ``smc`` keeps the paper's
================  ===========================================================
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

from quadmpc.engine.validation import InstanceOf, OneOf
from quadmpc.quadrotor.names import PRESET_NAMES
from quadmpc.quadrotor.params import PAPER_Q
from quadmpc.quadrotor.aux_law import SmcSettings
from quadmpc.quadrotor.vehicle import Vehicle

if TYPE_CHECKING:
    from quadmpc.quadrotor.controllers import ControllerConfig

__all__ = ["OFFSET_FREE", "PRESET_SETS", "preset_config"]

#: The ``offset-free`` preset's fields (``estimator`` and ``model_drag`` come from the plant).
OFFSET_FREE = {
    "rate": 100.0,
    "discretization": "rk4",
    "first_interval": "update",
    "Q": tuple(4.0 * q if i < 3 else q for i, q in enumerate(PAPER_Q)),
    "rho": 1.0,
    "smc_gains": SmcSettings(k1=6.0, k2=7.0),
}
#: Filter bandwidth ω_d of the ``offset-free`` preset, rad/s.
OFFSET_FREE_BANDWIDTH = 4.0
_PRESET = OneOf(PRESET_NAMES)
#: Scenario settings (of ``quadmpc track`` and ``sweep``) a preset sets itself, with the defaults they
#: must keep beside it: a user's value there would be silently overridden otherwise.
PRESET_SETS = {"rate": None, "discretization": "euler", "first_interval": "step", "estimator": False,
               "estimator_bandwidth": 1.5, "offset_free": False}


def preset_config(preset: str, plant: Any, name: str = "cgmres", *, model_vehicle: Vehicle | None = None,
                  **changes: Any) -> ControllerConfig:
    """The :class:`ControllerConfig` of a named preset for a plant, built for the plant's vehicle.

    Parameters
    ----------
    preset : str
        One of :data:`PRESET_NAMES`.
    plant : RigidBodyPlant, PointMassPlant or quadmpc.quadrotor.rotorpy.plant.RotorpyPlant
        The plant the controller flies. The model is its vehicle
        (:attr:`~quadmpc.quadrotor.plants.Plant.flown_vehicle`): mass and
        inertia in the prediction, the filter and ζ_aux; its force lag,
        linear rotor drag and thrust limit in the filter, its drag in the
        prediction; the force box :func:`~quadmpc.quadrotor.vehicle.force_box`.
    name : str
        Controller name, a C/GMRES controller (``cgmres``, ``improved``, ...).
    model_vehicle : quadmpc.quadrotor.vehicle.Vehicle, optional
        A model vehicle other than the plant's: an explicit model mismatch
        (the filter then knows the plant's loop flying this vehicle).
    **changes
        Further :class:`ControllerConfig` fields (e.g. ``reference``,
        ``horizon``), applied last.

    Raises
    ------
    ValueError
        Unknown ``preset`` (naming the valid names), or invalid fields.
    """
    # The registry loads the solvers (CasADi, scipy): only here, so that a preset's settings check light.
    from quadmpc.quadrotor.controllers import ControllerConfig
    from quadmpc.quadrotor.estimation import estimator_for_plant

    _PRESET.check("preset", preset)
    if model_vehicle is None:
        vehicle, nominal = plant.flown_vehicle, plant
    else:
        vehicle = InstanceOf(Vehicle).check("model_vehicle", model_vehicle)
        nominal = plant.with_vehicle(vehicle)
    estimator = estimator_for_plant(nominal, OFFSET_FREE_BANDWIDTH)
    fields = dict(OFFSET_FREE, name=name, estimator=estimator, model_drag=tuple(estimator.drag), vehicle=vehicle)
    fields.update(changes)
    return ControllerConfig(**fields)


def preset_fields(preset: str) -> dict:
    """The preset's plant-independent fields (a copy), for describing it."""
    _PRESET.check("preset", preset)
    out = dict(OFFSET_FREE)
    out["smc_gains"] = dataclasses.asdict(out["smc_gains"])
    out["estimator_bandwidth"] = OFFSET_FREE_BANDWIDTH
    return out
