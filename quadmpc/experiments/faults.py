"""Fault scenarios: sensor and actuator faults, model mismatch, gusts, far starts.

Faults are injected *without changing the simulator*:

* sensor and actuator faults are :class:`~quadmpc.quadrotor.controller.Controller`
  wrappers (:mod:`quadmpc.experiments.fault_wrappers`) that delegate to an
  inner controller and alter what it sees
  (:class:`~quadmpc.experiments.fault_wrappers.SensorFault`) or what it
  commands (:class:`~quadmpc.experiments.fault_wrappers.ActuatorSaturation`);
* model mismatch is a plant built with scaled parameters
  (:meth:`quadmpc.quadrotor.params.VehicleParams.scaled`) while the controller keeps
  its nominal model;
* gusts are a :class:`~quadmpc.quadrotor.disturbances.Disturbance`;
* a far start is an initial state away from the reference.

A :class:`FaultScenario` bundles these pieces; :func:`fault_scenario` builds
the named presets of :data:`FAULT_NAMES` and :func:`run_scenario` runs one
with a named controller on any plant.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, ClassVar, Mapping, Optional, Union

import numpy as np

from quadmpc.engine.validation import Flag, InstanceOf, Int, OneOf, OrNone, Real, Spec, Text, Vector, check_fields
from quadmpc.experiments.names import FAULT_NAMES, RANDOM_FAULT_NAMES
from quadmpc.experiments.fault_wrappers import (
    FAULT_DURATION, FAULT_START, FORCE_BOUND, SENSOR_FAULT_KIND, ActuatorSaturation, SensorFault,
)
from quadmpc.quadrotor.controller import Controller
from quadmpc.quadrotor.disturbances import Disturbance, GustEvent, gust_preset, random_gust_storm
from quadmpc.quadrotor.params import DEFAULT_X0
from quadmpc.quadrotor.results import SimResult
from quadmpc.quadrotor.vehicle import vehicle_of

__all__ = [
    "DEFAULT_DURATION",
    "FaultScenario",
    "SaturationSpec",
    "SensorFaultSpec",
    "fault_scenario",
    "run_scenario",
]

#: Default scenario length, s: covers the paper's gusts at 10, 15 and 20 s
#: with time to recover from the last one.
DEFAULT_DURATION = 30.0

# Offset of the far-start scenario from the reference position at t0, m
# (norm exactly 1.5 m; horizontal and vertical components so that every
# force channel has work to do).
_FAR_START_OFFSET = (1.0, -1.0, 0.5)


# ----------------------------------------------------------------------- helpers
# Field specs (see :mod:`quadmpc.engine.validation`).
_SCALE = Real(lo=0.0, lo_open=True)
_SEED = Int(lo=0)


def _json_fields(spec: Any) -> dict:
    """Fields of a fault spec as JSON values (tuples → lists, ±inf → None: strict JSON)."""

    def conv(v: Any) -> Any:
        if isinstance(v, tuple):
            return [conv(c) for c in v]
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v

    return {k: conv(v) for k, v in dataclasses.asdict(spec).items()}


# ---------------------------------------------------------------------- scenario
@dataclass(frozen=True)
class SensorFaultSpec:
    """Settings of a :class:`SensorFault` (picklable, hashable).

    Parameters
    ----------
    kind : {"nan", "frozen"}
    start : float
        s, ``>= 0``.
    duration : float
        s, ``> 0``.
    """

    kind: str = "nan"
    start: float = 10.0
    duration: float = 0.5

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType(
        {"kind": SENSOR_FAULT_KIND, "start": FAULT_START, "duration": FAULT_DURATION}
    )

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)

    def wrap(self, controller: Controller, hover_force: float) -> SensorFault:
        """Wrap ``controller`` in the sensor fault."""
        return SensorFault(controller, self.kind, self.start, self.duration, hover_force=hover_force)


@dataclass(frozen=True)
class SaturationSpec:
    """Settings of an :class:`ActuatorSaturation` (picklable, hashable).

    Parameters
    ----------
    u_min, u_max : tuple of 3 float
        Saturation box, N (``±inf``: no extra limit on that side).
    """

    u_min: tuple = (-math.inf, -math.inf, -math.inf)
    u_max: tuple = (math.inf, math.inf, math.inf)

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({"u_min": FORCE_BOUND, "u_max": FORCE_BOUND})

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        if any(lo > hi for lo, hi in zip(self.u_min, self.u_max)):
            raise ValueError(f"SaturationSpec.u_min must be <= u_max componentwise, got {self.u_min} and {self.u_max}")

    def wrap(self, controller: Controller, hover_force: float) -> ActuatorSaturation:
        """Wrap ``controller`` in the saturation."""
        return ActuatorSaturation(controller, self.u_min, self.u_max, hover_force=hover_force)


FaultSpec = Union[SensorFaultSpec, SaturationSpec]


@dataclass(frozen=True)
class FaultScenario:
    """A named fault scenario: what is wrong, and with which run.

    Parameters
    ----------
    name : str
        Scenario name (one of :data:`FAULT_NAMES` for the presets).
    description : str
        One line for reports.
    faults : tuple of SensorFaultSpec / SaturationSpec, default ()
        Controller wrappings, applied in order (the first is innermost).
    mass_scale, inertia_scale : float, default 1.0
        Plant parameters relative to the controller's model
        (:meth:`VehicleParams.scaled`), finite, ``> 0``.
    disturbance : Disturbance or None, default None
        External force on the plant.
    x0 : tuple of 6 float or None, default None
        Initial state [p; v], m and m/s; None = the paper's initial state (§4.1)
        :data:`DEFAULT_X0`.
    x0_relative : bool, default False
        If True, ``x0`` is an offset from the reference state ``[p_r; v_r]``
        at t = 0 (so "1.5 m off the reference" holds for any reference).
    duration : float, default 30.0
        Simulated time, s, finite, ``> 0``.
    seed : int or None, default None
        Seed the random parts were drawn from (recorded only).

    Raises
    ------
    ValueError
        Naming the invalid field.
    """

    name: str
    description: str = ""
    faults: tuple = ()
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    disturbance: Optional[Disturbance] = None
    x0: Optional[tuple] = None
    x0_relative: bool = False
    duration: float = DEFAULT_DURATION
    seed: Optional[int] = None

    #: Valid values of the scalar fields (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "name": Text(),
        "description": InstanceOf(str),
        "mass_scale": _SCALE,
        "inertia_scale": _SCALE,
        "disturbance": OrNone(InstanceOf(Disturbance)),
        "x0": OrNone(Vector(Real(unit="m or m/s"), 6)),
        "x0_relative": Flag(),
        "duration": FAULT_DURATION,
        "seed": OrNone(_SEED),
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        try:
            faults = tuple(self.faults)
        except TypeError:
            raise ValueError(f"FaultScenario.faults must be a sequence of fault specs, got {self.faults!r}") from None
        for i, f in enumerate(faults):
            if not isinstance(f, (SensorFaultSpec, SaturationSpec)):
                raise ValueError(
                    f"FaultScenario.faults[{i}] must be a SensorFaultSpec or SaturationSpec, got {type(f).__name__}"
                )
        object.__setattr__(self, "faults", faults)

    def initial_state(self, reference) -> np.ndarray:
        """Initial state [p; v] (6,), m and m/s, for the given reference."""
        if self.x0 is None:
            return np.array(DEFAULT_X0, dtype=float)
        x0 = np.array(self.x0, dtype=float)
        if self.x0_relative:
            ref = reference.evaluate(0.0)
            x0 = x0 + np.concatenate([np.asarray(ref.p, dtype=float), np.asarray(ref.v, dtype=float)])
        return x0

    def wrap(self, controller: Controller, hover_force: float) -> Controller:
        """``controller`` wrapped in every fault of :attr:`faults` (the first innermost)."""
        for spec in self.faults:
            controller = spec.wrap(controller, hover_force)
        return controller

    def to_dict(self) -> dict:
        """JSON-serialisable description (stored in ``SimResult.info["scenario"]``)."""
        return {
            "name": self.name,
            "description": self.description,
            "faults": [{"type": type(f).__name__, **_json_fields(f)} for f in self.faults],
            "mass_scale": self.mass_scale,
            "inertia_scale": self.inertia_scale,
            "disturbance": None if self.disturbance is None else self.disturbance.to_dict(),
            "x0": None if self.x0 is None else list(self.x0),
            "x0_relative": self.x0_relative,
            "duration": self.duration,
            "seed": None if self.seed is None else int(self.seed),
        }


def fault_scenario(name: str, seed: int = 0, duration: Optional[float] = None) -> FaultScenario:
    """A preset fault scenario.

    Parameters
    ----------
    name : str
        One of :data:`FAULT_NAMES`:

        ``nominal``            no fault;
        ``sensor-nan``         NaN measurement during [10, 10.5) s;
        ``sensor-frozen``      measurement frozen during [10, 11) s;
        ``actuator-saturation`` ``|F_x|, |F_y| <= 1.5 N``, ``F_z <= 14 N``;
        ``mass-plus30`` / ``mass-minus30``       plant mass × 1.3 / × 0.7;
        ``inertia-plus50`` / ``inertia-minus50`` plant inertia × 1.5 / × 0.5;
        ``gust-storm``         :func:`random_gust_storm` from ``seed``
                               (0.5 gusts/s from t = 2 s, up to 2 m/s²,
                               0.1–0.5 s each);
        ``strong-gust``        the paper's strong gusts at 10, 15, 20 s;
        ``strong-gust-random`` the strong gusts with each onset moved by
                               U(−1, 1) s and each vector scaled by U(0.5, 1.5),
                               drawn from ``seed``;
        ``far-start``          start 1.5 m from the reference position
                               (offset (1, −1, 0.5) m), at its velocity;
        ``mass-mismatch``      plant mass × U(0.7, 1.3) drawn from ``seed``.
    seed : int, default 0
        Seed of the random scenarios (``>= 0``); recorded in all.
    duration : float, optional
        Simulated time, s (> 0); default :data:`DEFAULT_DURATION`.

    Returns
    -------
    FaultScenario

    Raises
    ------
    ValueError
        Unknown ``name`` (the message lists the valid ones), bad ``seed`` or
        ``duration``.
    """
    if name not in FAULT_NAMES:
        raise ValueError(f"name must be one of {', '.join(FAULT_NAMES)}; got {name!r}")
    seed = _SEED.check("seed", seed)
    duration = FAULT_DURATION.check("duration", DEFAULT_DURATION if duration is None else duration)

    def make(description: str, **kwargs: Any) -> FaultScenario:
        return FaultScenario(name=name, description=description, duration=duration, seed=seed, **kwargs)

    builders: dict[str, Callable[[], FaultScenario]] = {
        "nominal": lambda: make("no fault"),
        "sensor-nan": lambda: make("state measurement NaN for 0.5 s at t = 10 s",
                                   faults=(SensorFaultSpec("nan", 10.0, 0.5),)),
        "sensor-frozen": lambda: make("state measurement frozen for 1 s at t = 10 s",
                                      faults=(SensorFaultSpec("frozen", 10.0, 1.0),)),
        "actuator-saturation": lambda: make(
            "actuators saturate at |F_x|, |F_y| <= 1.5 N and F_z <= 14 N",
            faults=(SaturationSpec((-1.5, -1.5, -math.inf), (1.5, 1.5, 14.0)),)),
        "mass-plus30": lambda: make("plant mass 1.3 x the controller's model", mass_scale=1.3),
        "mass-minus30": lambda: make("plant mass 0.7 x the controller's model", mass_scale=0.7),
        "inertia-plus50": lambda: make("plant inertia 1.5 x the controller's model", inertia_scale=1.5),
        "inertia-minus50": lambda: make("plant inertia 0.5 x the controller's model", inertia_scale=0.5),
        "gust-storm": lambda: make(
            f"random gust storm (seed {seed}): 0.5 gusts/s from t = 2 s, up to 2 m/s^2",
            disturbance=random_gust_storm(seed, max(duration - 2.0, 1e-3), rate=0.5, max_magnitude=2.0,
                                          start=min(2.0, duration))),
        "strong-gust": lambda: make("the paper's strong gusts [2, 0.1, 1] m/s^2 at t = 10, 15, 20 s for 0.2 s",
                                    disturbance=gust_preset("strong")),
        "strong-gust-random": lambda: _strong_gust_random(make, seed),
        "far-start": lambda: make("start 1.5 m off the reference position, at its velocity",
                                  x0=_FAR_START_OFFSET + (0.0, 0.0, 0.0), x0_relative=True),
        "mass-mismatch": lambda: _mass_mismatch(make, seed),
    }
    return builders[name]()


def _strong_gust_random(make: Callable[..., FaultScenario], seed: int) -> FaultScenario:
    """``strong-gust-random``: the paper's three strong gusts, onsets and magnitudes drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    paper = gust_preset("strong")
    gusts = tuple(
        GustEvent(start=g.start + float(rng.uniform(-1.0, 1.0)), duration=g.duration,
                  vector=tuple(float(rng.uniform(0.5, 1.5)) * np.asarray(g.vector)))
        for g in paper.gusts
    )
    return make(f"strong gusts with random onsets and scales (seed {seed})",
                disturbance=Disturbance(gusts=gusts, mode=paper.mode))


def _mass_mismatch(make: Callable[..., FaultScenario], seed: int) -> FaultScenario:
    """``mass-mismatch``: a plant mass scale uniform in [0.7, 1.3] drawn from ``seed``."""
    scale = float(np.random.default_rng(seed).uniform(0.7, 1.3))
    return make(f"plant mass {scale:.4f} x the controller's model (seed {seed})", mass_scale=scale)


# --------------------------------------------------------------------------- run
def run_scenario(scenario: FaultScenario, controller_config, plant: str = "rigid", build_dir=None,
                 progress: Any = None, rotorpy_wind: Any = None, plant_kwargs: Any = None,
                 measurement: Any = None) -> SimResult:
    """Run ``scenario`` with the controller of ``controller_config``.

    The controller is built by :func:`quadmpc.quadrotor.controllers.make_controller`
    with its nominal model; the plant gets ``controller_config.params``
    scaled by the scenario's mass and inertia scales; the controller is
    wrapped in the scenario's faults; then :func:`quadmpc.quadrotor.sim.simulate` runs.

    Parameters
    ----------
    scenario : FaultScenario
    controller_config : quadmpc.quadrotor.controllers.ControllerConfig
    plant : {"rigid", "pointmass", "rotorpy"}, default "rigid"
    build_dir : path, optional
        Native kernel cache, default :func:`quadmpc.engine.native.default_build_dir`.
    progress : optional
        Passed to :func:`quadmpc.quadrotor.sim.simulate`.
    rotorpy_wind : quadmpc.quadrotor.rotorpy.wind.WindSpec, optional
        Wind of the rotorpy plant (default none).
    plant_kwargs : mapping, optional
        Further keyword arguments of :func:`quadmpc.quadrotor.plant_factory.make_plant`
        (``rotorpy_wind``, ``rotorpy_inner``, ...;
        :func:`quadmpc.experiments.config.rotorpy_plant_kwargs`); not together with
        ``rotorpy_wind``.
    measurement : quadmpc.quadrotor.measurement.MeasurementSettings, optional
        Noise and delay of what the controller sees; default None (the true state).

    Returns
    -------
    SimResult
        Its ``info["scenario"]`` holds :meth:`FaultScenario.to_dict` and
        ``info["plant_choice"]`` the plant choice.

    Raises
    ------
    ValueError
        Wrong argument types or an unknown plant.
    """
    # Imported here: the controllers and plants pull in CasADi code
    # generation, which the pure-data parts of this module do not need.
    from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
    from quadmpc.quadrotor.names import PLANT_NAMES
    from quadmpc.quadrotor.plant_factory import make_plant
    from quadmpc.quadrotor.sim import simulate

    InstanceOf(FaultScenario).check("scenario", scenario)
    InstanceOf(ControllerConfig).check("controller_config", controller_config)
    OneOf(PLANT_NAMES).check("plant", plant)
    model = controller_config.params
    kwargs = dict(plant_kwargs or {})
    if rotorpy_wind is not None:
        if "rotorpy_wind" in kwargs:
            raise ValueError("give the rotorpy wind once: rotorpy_wind or plant_kwargs['rotorpy_wind']")
        kwargs["rotorpy_wind"] = rotorpy_wind
    nominal = controller_config.vehicle if controller_config.vehicle is not None else vehicle_of(model)
    plant_obj = make_plant(plant, nominal.scaled(scenario.mass_scale, scenario.inertia_scale),
                           controller_config.update_period, tuned_for=nominal, **kwargs)
    controller = scenario.wrap(make_controller(controller_config, build_dir=build_dir), model.hover_force)
    x0 = scenario.initial_state(controller_config.reference)
    result = simulate(
        controller,
        controller_config.reference,
        plant_obj,
        scenario.duration,
        x0=x0,
        disturbance=scenario.disturbance,
        progress=progress,
        info={"scenario": scenario.to_dict(), "plant_choice": plant},
        measurement=measurement,
    )
    return result
