"""Named controller configurations beyond the paper.

``offset-free``: the one configuration with which C/GMRES tracks the lissajous
on rotorpy in wind within a few mm (docs/rotorpy.md, "Offset-free NMPC on rotorpy").
Relative to the paper's controller it changes:

================  ===========================================================
update rate       100 Hz (Δt = 10 ms; the shooting interval δ stays 0.1 s, N = 10)
prediction        RK4, first interval = Δt (``first_interval="update"``)
weights           Q = diag(400, 400, 1280, 300, 340, 160): the paper's position
                  weights × 4, velocity weights, R, P and ρ = 1 as the paper
                  (R and ρ on the paper's 1.12 kg; × (1.12 kg/m)² on another
                  vehicle, :func:`~quadmpc.quadrotor.derive.derived_weights`)
estimator         the [p, v, d] Kalman filter of :mod:`quadmpc.quadrotor.estimation` at
                  ω_d = 4 rad/s with the plant's force lag, linear rotor drag
                  and thrust limit (:func:`~quadmpc.quadrotor.estimation.estimator_for_plant`)
model drag        the same linear rotor drag D in the prediction model
                  (``model_drag``; the ``paper-hummingbird`` vehicle: (0.2495, 0.2495,
                  0.4864) N·s/m; 0 on the own plants)
ζ_aux gains       k1 = 6, k2 = 7 on the paper vehicle, scaled to another one's
                  mass and attitude loop (:func:`~quadmpc.quadrotor.derive.smc_gains`)
                  (paper: 4, 4; the other SMC settings as the
                  paper): the auxiliary law of the Lyapunov check as stiff as
                  the retuned NMPC, so that ``improved`` is not worse than
                  ``cgmres`` (within 10 % of it); only the C/GMRES
                  controllers' ζ_aux, the standalone ``smc`` keeps the paper's
                  (scaled the same way)
ζ_aux washout     its integrator state forgets the integrated mismatch at the
                  filter's bandwidth ω_d (``aux_leak``): slower mismatch is d̂'s,
                  which the model, ζ_aux and V̇ already answer; without it s drifts
                  (|s| ≈ 1 m/s on a 3 m/s circle) and the check's sign test
                  ``sᵀ(u* − ζ_aux) > 0`` chose ζ_aux by a stale direction
force box         the vehicle's (:func:`~quadmpc.quadrotor.vehicle.force_box`)
================  ===========================================================
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, Optional

from quadmpc.engine.validation import InstanceOf, OneOf
from quadmpc.quadrotor.derive import derived_weights, force_lag, smc_gains
from quadmpc.quadrotor.names import PRESET_NAMES
from quadmpc.quadrotor.params import PAPER_Q, VehicleParams
from quadmpc.quadrotor.aux_law import SmcSettings
from quadmpc.quadrotor.vehicle import Vehicle, force_box

if TYPE_CHECKING:
    from quadmpc.quadrotor.controllers import ControllerConfig
    from quadmpc.quadrotor.estimation import EstimatorSettings

__all__ = ["OFFSET_FREE", "PRESET_SETS", "derived_config", "preset_config"]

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
        inertia in the prediction, the filter and ζ_aux; its force lag
        (:func:`~quadmpc.quadrotor.estimation.estimator_for_plant`: rotorpy's
        from the vehicle's attitude loop and motors,
        :func:`~quadmpc.quadrotor.derive.force_lag`), linear rotor drag and
        thrust limit in the filter, its drag in the prediction; the force box
        :func:`~quadmpc.quadrotor.vehicle.force_box`; R and ρ scaled to its
        mass (:func:`~quadmpc.quadrotor.derive.derived_weights`), ζ_aux's
        k1, k2 to its mass and attitude loop
        (:func:`~quadmpc.quadrotor.derive.smc_gains`). On the paper vehicle
        each is the preset's own value.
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
    fields = dict(OFFSET_FREE, name=name, estimator=estimator, model_drag=tuple(estimator.drag), vehicle=vehicle,
                  smc_gains=smc_gains(vehicle, OFFSET_FREE["smc_gains"]),
                  **derived_weights(vehicle, rho=OFFSET_FREE["rho"]))
    if name not in ("ipopt", "smc"):
        fields["aux_leak"] = estimator.bandwidth
    fields.update(changes)
    return ControllerConfig(**fields)


def preset_fields(preset: str) -> dict:
    """The preset's plant-independent fields (a copy), for describing it."""
    _PRESET.check("preset", preset)
    out = dict(OFFSET_FREE)
    out["smc_gains"] = dataclasses.asdict(out["smc_gains"])
    out["estimator_bandwidth"] = OFFSET_FREE_BANDWIDTH
    return out


def derived_config(vehicle: Any, params: VehicleParams, name: str = "cgmres",
                   estimator: Optional[EstimatorSettings] = None, **changes: Any) -> ControllerConfig:
    """The ``offset-free`` preset with every vehicle-dependent setting derived from ``vehicle``.

    Parameters
    ----------
    vehicle : Vehicle or quadmpc.quadrotor.derive.VehicleLike
        The vehicle flown (mass, gravity, thrust limit, drag, motor time constant, attitude gains).
    params : VehicleParams
        The prediction model's vehicle (normally the same mass and gravity as ``vehicle``; another
        one only for a model-mismatch study).
    name : str
        A C/GMRES controller (``cgmres``, ``improved``, ...) or ``smc`` (ζ_aux alone at the preset's
        100 Hz, the paper's k1 = k2 = 4 scaled by ``m/m_ref``, the derived box).
    estimator : EstimatorSettings or None
        The filter of the plant (e.g. :func:`quadmpc.quadrotor.estimation.estimator_for_plant`, which
        knows the plant's drag, thrust limit and, for quadmpc's own inner loops, the lag); its lag is
        replaced by :func:`~quadmpc.quadrotor.derive.force_lag` when ``vehicle`` has attitude gains. None: a filter at the
        preset's bandwidth with ``vehicle``'s drag and thrust limit (and that lag).
    **changes
        Further :class:`ControllerConfig` fields, applied last.

    Returns
    -------
    ControllerConfig
        The preset's rate, discretisation, first interval and Q; R and ρ of :func:`~quadmpc.quadrotor.derive.derived_weights`;
        ζ_aux of :func:`~quadmpc.quadrotor.derive.smc_gains`; the box of :func:`~quadmpc.quadrotor.vehicle.force_box`; the filter as above. On the paper's
        own rigid plant (``VehicleTerms()`` with the plant's filter) it is the preset exactly.
    """
    from quadmpc.quadrotor.controllers import ControllerConfig
    from quadmpc.quadrotor.estimation import EstimatorSettings

    lo, hi = force_box(vehicle)
    if name == "smc":
        fields = dict(name="smc", rate=OFFSET_FREE["rate"], params=params, u_min=lo, u_max=hi,
                      smc_gains=smc_gains(vehicle, SmcSettings()))
        fields.update(changes)
        return ControllerConfig(**fields)
    if estimator is None:
        estimator = EstimatorSettings(bandwidth=OFFSET_FREE_BANDWIDTH, drag=tuple(vehicle.drag),
                                      lag=force_lag(vehicle), max_thrust=vehicle.thrust_max)
    elif getattr(vehicle, "kp_att", None) is not None:
        estimator = dataclasses.replace(estimator, lag=force_lag(vehicle))
    fields = dict(OFFSET_FREE, name=name, params=params, estimator=estimator, model_drag=tuple(estimator.drag),
                  u_min=lo, u_max=hi, smc_gains=smc_gains(vehicle), aux_leak=estimator.bandwidth,
                  **derived_weights(vehicle, rho=OFFSET_FREE["rho"]))
    fields.update(changes)
    return ControllerConfig(**fields)
