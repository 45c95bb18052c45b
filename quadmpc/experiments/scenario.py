"""One closed-loop scenario, and the one way from a scenario to a controller.

:class:`Scenario` holds what ``track``, ``compare``, ``bench`` and ``sweep``
share about a flight: the plant (and its rotorpy options), the NMPC's
horizon and iterations, the flight time, the shooting interval, the update
rate, the prediction model and the offset-free options (or a preset).
:class:`~quadmpc.experiments.config.TrackSettings`, the sweep's
:class:`~quadmpc.experiments.sweep_spec.SweepSpec` / ``RunSpec``,
:class:`~quadmpc.experiments.bench.BenchSettings` and
:class:`~quadmpc.experiments.compare.CompareSettings` hold one (field ``flight``).

:func:`controller_config` is the one function from a scenario and a
controller name to the controller's configuration, :func:`build_controller`
to the controller itself. The controller knows the *nominal* vehicle only:
its model, its Kalman filter (the plant's lag, drag and thrust limit) and a
preset's model drag all come from :meth:`Scenario.make_plant` of the nominal
parameters, whatever vehicle the plant flies (a mass-mismatch run, ``track
--mass-scale``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, ClassVar, Mapping, Optional

from quadmpc.engine.names import HORIZON_RANGE
from quadmpc.engine.validation import FieldError, Flag, Int, OneOf, OrNone, Real, Spec, Vector, check_fields
from quadmpc.experiments.names import PLANT_CONTROLLERS
from quadmpc.experiments.rotorpy_options import rotorpy_fields, rotorpy_plant_kwargs
from quadmpc.quadrotor.estimation import MAX_BANDWIDTH_PERIODS, EstimatorSettings
from quadmpc.quadrotor.latency import LATENCY, check_latency
from quadmpc.quadrotor.measurement import MEASUREMENT_SPECS, MeasurementSettings
from quadmpc.quadrotor.names import FIRST_INTERVALS, PLANT_NAMES, PRESET_NAMES
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.presets import PRESET_SETS, preset_fields
from quadmpc.quadrotor.timing import PLANT_INNER_DT, check_rate, inner_steps, update_period
from quadmpc.quadrotor.vehicle import Vehicle, vehicle_from_name_or_file

if TYPE_CHECKING:
    from quadmpc.quadrotor.controllers import ControllerConfig

# The scenario's checks need only the light modules above: a refused option loads no CasADi or scipy
# (tests/test_cli_speed.py). The controllers, plants and rotorpy load where a scenario is flown.

__all__ = [
    "ADAPTIVE_CONTROLLERS",
    "CGMRES_CONTROLLERS",
    "Scenario",
    "build_controller",
    "controller_config",
    "require_defaults",
]

#: Controllers whose settings include k_max (the C/GMRES family): k_max ≤ 3N applies, and the
#: offset-free options and presets are theirs (ipopt and smc fly without them).
CGMRES_CONTROLLERS: tuple[str, ...] = ("improved", "improved-python", "cgmres", "mcgmres")
#: Controllers that accept the adaptive horizon.
ADAPTIVE_CONTROLLERS: tuple[str, ...] = ("improved", "improved-python", "cgmres")

# The plant class of each plant name, as the plants' own messages name it (their inner step).
_PLANT_CLASSES: Mapping[str, str] = MappingProxyType({"rigid": "RigidBodyPlant", "pointmass": "PointMassPlant",
                                                      "rotorpy": "RotorpyPlant"})


def require_defaults(obj: Any, owner: str, defaults: Mapping[str, Any], why: str) -> None:
    """Reject a field of ``obj`` that an owner sets itself and so must stay at its default.

    The preset sets the update rate, the prediction model and the offset-free
    options of its :class:`Scenario`; ``bench`` sets the horizon of each run and
    ``compare`` the horizon and k_max: a value given there would be ignored.

    Parameters
    ----------
    obj : object
        The settings holding the fields (a :class:`Scenario`).
    owner : str
        How the message names ``obj`` (``"Scenario"``, ``"BenchSettings.flight"``).
    defaults : mapping
        Field name -> the value it must keep.
    why : str
        Who sets the fields instead (``"the preset 'offset-free' sets it itself"``).

    Raises
    ------
    ValueError
        A :class:`~quadmpc.engine.validation.FieldError` naming ``<owner>.<field>``.
    """
    for key, default in defaults.items():
        value = getattr(obj, key)
        if value != default:
            raise FieldError(f"{owner}.{key}", f"{owner}.{key}: {why} (leave it at {default!r}), got {value!r}")


def _one_line(exc: BaseException) -> str:
    """The first line of an exception's message (library messages may be long)."""
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


@dataclass(frozen=True)
class Scenario:
    """The flight conditions and NMPC options shared by every command.

    Parameters
    ----------
    plant : {"rigid", "pointmass", "rotorpy"}, default "rigid"
        Simulation plant; ``"rotorpy"`` needs the ``rotorpy`` extra (a
        ValueError saying how to install it otherwise).
    horizon : int, default 10
        N of the NMPC controllers, in [1, 500] (the engine's range).
    kmax : int, default 5
        GMRES iterations per update (d_max), >= 1 (the owners bound it by 3N
        where a C/GMRES controller flies).
    duration : float or None, default None
        Flight time, s, in (0, 1e6]; None = the owner's default (``track``,
        ``bench`` and ``compare``: 30 s, ``sweep``: the fault scenario's). The
        owners add their own bounds (at least one update period; ``compare``:
        [1, 1e5] s).
    dt : float, default 0.1
        Shooting interval δ, s, in (0, 10]; also the update period when
        ``rate`` is None.
    rate : float or None, default None
        Update rate 1/Δt, Hz, apart from δ (e.g. 100); None = 1/δ. Valid: not
        slower than δ (1/rate ≤ δ) and dividing the plant's inner-loop rate
        (1 kHz) into a whole number of steps.
    discretization : {"euler", "rk4"}, default "euler"
        Prediction model of the NMPC controllers.
    first_interval : {"step", "update"}, default "step"
        First prediction interval δ or the update period
        (:attr:`~quadmpc.quadrotor.controllers.ControllerConfig.first_interval`).
    offset_free : bool, default False
        The one-step offset-free estimate (C/GMRES controllers; not with ``estimator``).
    estimator : bool, default False
        Offset-free prediction through the [p, v, d] Kalman filter of
        :mod:`quadmpc.quadrotor.estimation` that knows the *nominal* plant's
        inner-loop lag, drag and thrust limit
        (:func:`~quadmpc.quadrotor.estimation.estimator_for_plant`), for the
        C/GMRES controllers; not with ``offset_free``.
    estimator_bandwidth : float, default 1.5
        ω_d of the filter's disturbance estimate, rad/s, in (0, 1e4] here and
        (0, 0.2/Δt] for the filter (2 rad/s at 10 Hz).
    preset : str or None, default None
        A named configuration of :mod:`quadmpc.quadrotor.presets`
        (``"offset-free"``: 100 Hz, RK4, first interval Δt, retuned Q, the
        Kalman filter at 4 rad/s, the plant's linear drag in the model) for
        the C/GMRES controllers, built from the nominal plant; ipopt and smc
        fly at its rate. The settings it sets itself
        (:data:`~quadmpc.quadrotor.presets.PRESET_SETS`) must keep their defaults.
    rotorpy : mapping or sequence of (key, value) pairs, default none given
        Options of the plant (:data:`~quadmpc.experiments.rotorpy_options.ROTORPY_DEFAULTS`:
        the ``vehicle``, a name or a TOML vehicle file, for every plant; rotorpy's
        wind, gusts, gust seed, inner loop; valid values
        :data:`~quadmpc.experiments.rotorpy_options.ROTORPY_SPECS`); a
        non-default rotorpy value needs ``plant = "rotorpy"``. Stored as (key, value)
        pairs of every option. The vehicle is the *nominal* one
        (:meth:`nominal_vehicle`): the plant's and the controllers' model.
    mocap_noise : tuple of 2 float, default (0, 0)
        σ_p (m) and σ_v (m/s) of the Gaussian noise on every position and
        velocity axis of what every controller sees
        (:mod:`quadmpc.quadrotor.measurement`), each in [0, 1]. With noise,
        the Kalman filter of the estimator and of a preset takes σ_p, σ_v as
        its measurement noise and hands the NMPC its estimate
        (``EstimatorSettings.feedback = "filtered"``).
    latency : float, default 0
        Delay of the measurement, s, in [0, N·δ) (shorter than the horizon).
    compensate_latency : float or None, default None
        The latency every controller compensates (predicts the late state
        forward over, :mod:`quadmpc.quadrotor.latency`), s, in [0, N·δ);
        None = ``latency`` (the sensor's delay is known), 0 = none.
    measurement_seed : int, default 0
        Seed of the measurement noise, in [0, 2³² − 1].

    Raises
    ------
    ValueError
        A :class:`~quadmpc.engine.validation.FieldError` naming
        ``Scenario.<field>`` and its valid range.
    """

    plant: str = "rigid"
    horizon: int = 10
    kmax: int = 5
    duration: Optional[float] = None
    dt: float = 0.1
    rate: Optional[float] = None
    discretization: str = "euler"
    first_interval: str = "step"
    offset_free: bool = False
    estimator: bool = False
    estimator_bandwidth: float = 1.5
    preset: Optional[str] = None
    rotorpy: Any = ()
    mocap_noise: tuple = (0.0, 0.0)
    latency: float = 0.0
    compensate_latency: Optional[float] = None
    measurement_seed: int = 0

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "plant": OneOf(PLANT_NAMES),
        "horizon": Int(lo=HORIZON_RANGE[0], hi=HORIZON_RANGE[1]),
        "kmax": Int(lo=1),
        "duration": OrNone(Real(lo=0.0, hi=1e6, lo_open=True, unit="s")),
        "dt": Real(lo=0.0, hi=10.0, lo_open=True, unit="s"),
        "rate": OrNone(Real(lo=0.0, lo_open=True, unit="Hz")),
        "discretization": OneOf(("euler", "rk4")),
        "first_interval": OneOf(FIRST_INTERVALS),
        "offset_free": Flag(),
        "estimator": Flag(),
        "estimator_bandwidth": Real(lo=0.0, lo_open=True, hi=1e4, unit="rad/s"),
        "preset": OrNone(OneOf(PRESET_NAMES)),
        "mocap_noise": Vector(Real(lo=0.0, hi=1.0, unit="(σ_p m, σ_v m/s)"), 2),
        "latency": LATENCY,
        "compensate_latency": OrNone(LATENCY),
        "measurement_seed": MEASUREMENT_SPECS["seed"],
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        for key in ("latency", "compensate_latency"):
            if getattr(self, key) is not None:
                try:
                    check_latency(f"Scenario.{key}", getattr(self, key), self.horizon, self.dt)
                except ValueError as exc:
                    raise FieldError(f"Scenario.{key}", str(exc)) from None
        object.__setattr__(self, "rotorpy", rotorpy_fields("Scenario", self.plant, self.rotorpy))
        if self.preset is not None:
            require_defaults(self, "Scenario", PRESET_SETS, f"the preset {self.preset!r} sets it itself")
        inner_dt = PLANT_INNER_DT[self.plant]
        if self.rate is not None:
            try:
                update_period(self.rate, self.dt)
                check_rate(self.rate, inner_dt)
            except ValueError as exc:
                raise FieldError("Scenario.rate", f"Scenario.rate: {_one_line(exc)}") from None
        else:
            try:
                inner_steps(self.dt, inner_dt, _PLANT_CLASSES[self.plant])  # the plant's own rule, before it is built
            except ValueError as exc:
                raise FieldError("Scenario.dt", f"Scenario.dt: {_one_line(exc)}") from None
        vehicle = self.nominal_vehicle()
        if self.plant == "rotorpy" and vehicle.rotors is None:
            raise FieldError("Scenario.vehicle", f"Scenario.vehicle: {vehicle.name!r} states no [rotors]: the rotorpy "
                                                 "plant needs the rotor layout (docs/vehicle.md)")
        if self.plant == "rigid" and vehicle.has_inertia_products:
            raise FieldError("Scenario.vehicle", f"Scenario.vehicle: {vehicle.name!r} has products of inertia; the "
                                                 "rigid plant takes principal axes: fly it on --plant rotorpy")
        if self.estimator and self.offset_free:
            raise FieldError("Scenario.estimator", "Scenario.estimator: estimator and offset_free are two "
                                                   "estimators of the same bias: choose one")
        self._check_bandwidth()
        try:
            from quadmpc.quadrotor.rotorpy import require_rotorpy

            if self.plant == "rotorpy":
                require_rotorpy()
        except ImportError as exc:  # quadmpc.quadrotor.rotorpy.RotorpyMissing: one line saying how to install it
            raise FieldError("Scenario.plant", f"Scenario.plant: {exc}") from None

    def _check_bandwidth(self) -> None:
        """ω_d of the filter: (0, 0.2/Δt] where the filter runs (the discrete filter's rule,
        :data:`~quadmpc.quadrotor.estimation.MAX_BANDWIDTH_PERIODS`); a value given without the filter is refused."""
        default = self.defaults("estimator_bandwidth")["estimator_bandwidth"]
        if not self.estimator:
            if self.estimator_bandwidth != default and self.preset is None:
                raise FieldError("Scenario.estimator_bandwidth", "Scenario.estimator_bandwidth applies with "
                                 f"Scenario.estimator only (the Kalman filter), got {self.estimator_bandwidth!r} "
                                 "without it")
            return
        period = self.update_period
        limit = MAX_BANDWIDTH_PERIODS / period
        if self.estimator_bandwidth > limit:
            raise FieldError("Scenario.estimator_bandwidth", (
                f"Scenario.estimator_bandwidth must be in (0, {MAX_BANDWIDTH_PERIODS:g}/Δt] = (0, {limit:g}] rad/s at "
                f"the update period Δt = {period:g} s (the discrete filter's disturbance estimate must stay well "
                f"inside the update rate), got {self.estimator_bandwidth!r}"))

    # ------------------------------------------------------------------ derived values
    @property
    def update_rate(self) -> float | None:
        """The update rate in Hz: ``rate``, the preset's with ``preset``, or None (1/dt)."""
        return preset_fields(self.preset)["rate"] if self.preset is not None else self.rate

    @property
    def update_period(self) -> float:
        """The update period Δt in s (the plant's outer period): 1/rate (the preset's rate), or δ = dt."""
        rate = self.update_rate
        return self.dt if rate is None else 1.0 / rate

    @classmethod
    def defaults(cls, *keys: str) -> dict[str, Any]:
        """The default value of each field named in ``keys``."""
        fields = {f.name: f.default for f in dataclasses.fields(cls)}
        return {key: fields[key] for key in keys}

    def changed(self, *keys: str) -> dict[str, Any]:
        """The fields named in ``keys`` whose values differ from their defaults, with those values."""
        return {key: getattr(self, key) for key, default in self.defaults(*keys).items()
                if getattr(self, key) != default}

    @property
    def compensated_latency(self) -> float:
        """The latency the controllers compensate, s: ``compensate_latency``, or the sensor's ``latency``."""
        return self.latency if self.compensate_latency is None else self.compensate_latency

    def force_lag(self) -> float:
        """The force lag (s) of the latency compensation's model: the nominal plant's, as the filter's
        (:func:`~quadmpc.quadrotor.estimation.estimator_for_plant`); 0 without a compensated latency."""
        from quadmpc.quadrotor.estimation import estimator_for_plant

        return estimator_for_plant(self.make_plant()).lag if self.compensated_latency else 0.0

    def measurement(self, seed: int | None = None) -> MeasurementSettings | None:
        """The sensor of the scenario (None: the true state); ``seed`` replaces ``measurement_seed``."""
        sigma_p, sigma_v = self.mocap_noise
        if not (sigma_p or sigma_v or self.latency):
            return None
        return MeasurementSettings(position_noise=sigma_p, velocity_noise=sigma_v, latency=self.latency,
                                   seed=self.measurement_seed if seed is None else seed)

    def tuned_estimator(self, estimator: EstimatorSettings | None) -> EstimatorSettings | None:
        """A filter with the scenario's mocap noise as its measurement noise, handing on its estimate.

        Unchanged without noise (or without a filter). A σ of 0 keeps the
        filter's own value for that axis (its covariance must be positive).
        """
        sigma_p, sigma_v = self.mocap_noise
        if estimator is None or not (sigma_p or sigma_v):
            return estimator
        return dataclasses.replace(estimator, position_noise=sigma_p or estimator.position_noise,
                                   velocity_noise=sigma_v or estimator.velocity_noise, feedback="filtered")

    def nominal_vehicle(self) -> Vehicle:
        """The scenario's vehicle (option ``vehicle``: a name or a TOML file), which the plant flies and the
        controllers model unless a run scales it (``mass_scale``)."""
        return vehicle_from_name_or_file(self.rotorpy_option("vehicle"))

    def rotorpy_option(self, key: str) -> Any:
        """The value of the rotorpy option ``key`` (a ``rotorpy_*`` key)."""
        return dict(self.rotorpy)[key]

    def plant_kwargs(self, seed: int | None = None) -> dict[str, Any]:
        """The rotorpy keyword arguments of :func:`~quadmpc.quadrotor.plant_factory.make_plant` (empty for other plants).

        ``seed`` replaces the gust seed (a sweep run's seed).
        """
        if self.plant != "rotorpy":
            return {}
        return rotorpy_plant_kwargs(self.rotorpy, seed=seed)

    def make_plant(self, vehicle: Vehicle | None = None, *, controller: str | None = None,
                   seed: int | None = None) -> Any:
        """The plant settings (not compiled) of the scenario.

        Parameters
        ----------
        vehicle : Vehicle, optional
            The vehicle that flies; default the nominal one (the controller's knowledge). The
            rigid plant's attitude PID is tuned for the nominal one.
        controller : str, optional
            For ``"se3"`` (:data:`PLANT_CONTROLLERS`) the rotorpy plant updates at
            its inner rate (``outer_dt = inner_dt``, 1 ms) with the thrust projected
            on the body z axis at every step (rotorpy's SE3 + ``cmd_ctatt`` loop);
            otherwise the plant of the update period.
        seed : int, optional
            Seed of the rotorpy Dryden gust instead of the scenario's.
        """
        from quadmpc.quadrotor.plant_factory import make_plant

        nominal = self.nominal_vehicle()
        vehicle = nominal if vehicle is None else vehicle
        if isinstance(vehicle, VehicleParams):
            raise ValueError("Scenario.make_plant takes a Vehicle (e.g. scenario.nominal_vehicle().scaled(1.3)), "
                             "not VehicleParams")
        plant = make_plant(self.plant, vehicle, self.update_period, tuned_for=nominal, **self.plant_kwargs(seed))
        if controller in PLANT_CONTROLLERS:
            plant = dataclasses.replace(plant, outer_dt=plant.inner_dt, thrust="projected")
        return plant


# ------------------------------------------------------------------ scenario -> controller
def controller_config(scenario: Scenario, name: str, reference: Any = None, *, jvp: str | None = None,
                      lyapunov: str | None = None, adaptive: bool = False) -> ControllerConfig:
    """The registry configuration of controller ``name`` on ``scenario``.

    The model is the nominal vehicle. The offset-free options and the preset
    apply to the C/GMRES controllers only (ipopt and smc fly without them, at
    the same update rate); the adaptive horizon to
    :data:`ADAPTIVE_CONTROLLERS`. The estimator, and a preset's filter and model
    drag, come from the *nominal* plant (``scenario.make_plant()``): the
    controller is not told the true vehicle's mass.

    Parameters
    ----------
    scenario : Scenario
    name : str
        A registry controller (:data:`quadmpc.quadrotor.names.CONTROLLER_NAMES`).
    reference : Reference, optional
        The reference; default the configuration's (the paper's lissajous).
    jvp, lyapunov : str or None
        F_U v products and contraction-check rule; None = the controller's own.
    adaptive : bool
        Adaptive horizon (for :data:`ADAPTIVE_CONTROLLERS`; the others fly with N fixed).

    Raises
    ------
    ValueError
        For a controller outside the registry, or an invalid combination
        (from :class:`~quadmpc.quadrotor.controllers.ControllerConfig`).
    """
    from quadmpc.quadrotor.controllers import ControllerConfig
    from quadmpc.quadrotor.estimation import estimator_for_plant
    from quadmpc.quadrotor.presets import preset_config

    if name in PLANT_CONTROLLERS:
        raise ValueError(f"controller {name} is not a registry controller (no ControllerConfig); "
                         "use build_controller")
    cgmres = name in CGMRES_CONTROLLERS
    common: dict[str, Any] = dict(name=name, horizon=scenario.horizon, kmax=scenario.kmax, dt=scenario.dt,
                                  vehicle=scenario.nominal_vehicle(), jvp=jvp, lyapunov=lyapunov,
                                  adaptive=adaptive and name in ADAPTIVE_CONTROLLERS,
                                  latency=scenario.compensated_latency, latency_lag=scenario.force_lag())
    if reference is not None:
        common["reference"] = reference
    if scenario.preset is not None and cgmres:
        config = preset_config(scenario.preset, scenario.make_plant(), **common)
        return dataclasses.replace(config, estimator=scenario.tuned_estimator(config.estimator))
    estimator = (scenario.tuned_estimator(estimator_for_plant(scenario.make_plant(), scenario.estimator_bandwidth))
                 if scenario.estimator and cgmres else None)
    return ControllerConfig(**common, rate=scenario.update_rate, discretization=scenario.discretization,
                            offset_free=scenario.offset_free and cgmres, first_interval=scenario.first_interval,
                            estimator=estimator)


def build_controller(scenario: Scenario, name: str, reference: Any = None, *, build_dir: Any = None,
                     **options: Any) -> Any:
    """The controller object of ``name`` on ``scenario``, ready for :func:`quadmpc.quadrotor.sim.simulate`.

    Registry controllers through :func:`controller_config` (``options``: its
    ``jvp``, ``lyapunov``, ``adaptive``) and
    :func:`~quadmpc.quadrotor.controllers.make_controller` (compiling or
    reusing their kernels in ``build_dir``); ``"se3"``:
    :class:`~quadmpc.quadrotor.rotorpy.adapter.RotorpySE3` with the nominal
    mass and the rotorpy vehicle, updating every
    ``scenario.make_plant(controller="se3").outer_dt`` (1 ms).

    Raises
    ------
    ValueError
        An invalid combination; see :func:`controller_config`.
    """
    if name == "se3":
        from quadmpc.quadrotor.references import make_reference
        from quadmpc.quadrotor.latency import LatencyCompensator
        from quadmpc.quadrotor.rotorpy.adapter import RotorpySE3

        nominal = scenario.nominal_vehicle()
        se3 = RotorpySE3(reference if reference is not None else make_reference("lissajous"),
                         params=nominal.params, vehicle=nominal.require_rotors(),
                         dt=scenario.make_plant(controller=name).outer_dt)
        se3.model_vehicle = nominal
        if scenario.compensated_latency:
            se3 = LatencyCompensator(se3, scenario.compensated_latency, nominal.params, lag=scenario.force_lag())
        return se3
    from quadmpc.quadrotor.controllers import make_controller

    return make_controller(controller_config(scenario, name, reference, **options), build_dir=build_dir)
