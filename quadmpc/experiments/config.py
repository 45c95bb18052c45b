"""Settings of ``quadmpc track``: one scenario flown by one or several controllers.

:class:`TrackSettings` holds a :class:`~quadmpc.experiments.scenario.Scenario`
(plant, N, k_max, flight time, rates, offset-free options, rotorpy options)
and what only ``track`` has (reference, controllers, gusts, mass mismatch,
start), as a frozen, validated dataclass with the factories that turn it into
the library's objects. :meth:`TrackSettings.from_keys` builds it from the flat
keys of the command line and of configuration files (:data:`TRACK_KEYS`,
:mod:`quadmpc.experiments.config_file`).

Errors are :class:`SettingError` (a :class:`ValueError`) carrying the key of
the offending setting, so that the command line can name the option
(``--kmax``) and the library user the field (``kmax``).
"""

from __future__ import annotations

import dataclasses
import os
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Mapping, Union

from quadmpc.engine.validation import FieldError, Flag, InstanceOf, OneOf, OrNone, Real, Seq, Spec, Text, Vector, check_kmax
from quadmpc.experiments.names import PLANT_CONTROLLERS, TRACK_CONTROLLER_NAMES
from quadmpc.experiments.rotorpy_options import ROTORPY_DEFAULTS, ROTORPY_SPECS
from quadmpc.experiments.scenario import ADAPTIVE_CONTROLLERS, CGMRES_CONTROLLERS, Scenario
from quadmpc.quadrotor.names import DISTURBANCE_MODES, GUST_PRESET_NAMES, REFERENCE_NAMES
from quadmpc.quadrotor.params import DEFAULT_X0, VehicleParams

if TYPE_CHECKING:
    from quadmpc.quadrotor.controllers import ControllerConfig
    from quadmpc.quadrotor.disturbances import Disturbance
    from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
    from quadmpc.quadrotor.references import Reference
    from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant

# The settings' own checks need only the light modules above (a refused option loads no CasADi or
# scipy, tests/test_cli_speed.py); the factories below load the references, plants and controllers.

__all__ = [
    "TRACK_DURATION",
    "TRACK_KEYS",
    "TRACK_SPECS",
    "SettingError",
    "TrackSettings",
    "one_line",
]

#: Flight time of ``track`` when the scenario leaves it open, s.
TRACK_DURATION = 30.0

#: Keys a configuration file of ``quadmpc track`` may hold (canonical spelling).
TRACK_KEYS: tuple[str, ...] = (
    "trajectory", "trajectory_params", "reference_csv", "controller", "plant", "N", "kmax",
    "duration", "dt", "rate", "discretization", "jvp", "lyapunov", "adaptive", "offset_free",
    "estimator", "estimator_bandwidth", "first_interval", "wind", "wind_model",
    "mass_scale", "inertia_scale", "x0", "compare", "out", "json", "animate", "progress",
    "rotorpy_wind", "rotorpy_wind_mean", "rotorpy_gust_sigma", "vehicle", "rotorpy_seed",
    "rotorpy_inner", "preset", "mocap_noise", "latency", "compensate_latency", "seed",
)  # fmt: skip

# Keys of the scenario (TrackSettings.flight), each with its Scenario field; the rotorpy_* keys go
# into Scenario.rotorpy.
_SCENARIO_FIELDS: Mapping[str, str] = MappingProxyType({
    "plant": "plant", "N": "horizon", "kmax": "kmax", "duration": "duration", "dt": "dt", "rate": "rate",
    "discretization": "discretization", "first_interval": "first_interval", "offset_free": "offset_free",
    "estimator": "estimator", "estimator_bandwidth": "estimator_bandwidth", "preset": "preset",
    "mocap_noise": "mocap_noise", "latency": "latency", "compensate_latency": "compensate_latency",
    "seed": "measurement_seed",
})
# The settings in the order of to_dict (the former flat fields; N last).
_DICT_KEYS: tuple[str, ...] = (
    "trajectory", "trajectory_params", "reference_csv", "controller", "compare", "plant", "kmax",
    "duration", "dt", "rate", "discretization", "jvp", "lyapunov", "adaptive", "offset_free", "estimator",
    "estimator_bandwidth", "first_interval", "preset", "wind", "wind_model", "mass_scale", "inertia_scale", "x0",
    *ROTORPY_DEFAULTS, "mocap_noise", "latency", "compensate_latency", "seed", "N",
)  # fmt: skip


class SettingError(FieldError):
    """An invalid setting; ``key`` names it (a :data:`TRACK_KEYS` entry or a field).

    Parameters
    ----------
    key : str
        Setting at fault, e.g. ``"kmax"``.
    message : str
        One-line explanation including the valid range.
    written : str, optional
        The key as a configuration file spells it (``"n"``, ``"mass-scale"``), for an
        error of that file's value; default ``key``.
    """

    def __init__(self, key: str, message: str, *, written: str | None = None) -> None:
        super().__init__(key, message)
        self.key = key
        self.written = key if written is None else written


#: Valid values of every setting (TrackSettings fields, its scenario's and configuration-file
#: keys alike; see :mod:`quadmpc.engine.validation`). Cross-field rules (k_max <= 3N,
#: the adaptive horizon's N, duration >= dt) are checked by TrackSettings and Scenario.
TRACK_SPECS: Mapping[str, Spec] = MappingProxyType({
    "trajectory": OneOf(REFERENCE_NAMES),
    "reference_csv": OrNone(Text()),
    "controller": OneOf(TRACK_CONTROLLER_NAMES),
    "compare": Seq(OneOf(TRACK_CONTROLLER_NAMES), min_len=0, unique=True),
    **{key: Scenario.FIELD_SPECS[field] for key, field in _SCENARIO_FIELDS.items() if key != "duration"},
    "duration": Real(lo=0.0, hi=1e6, lo_open=True, unit="s"),
    "jvp": OrNone(OneOf(("fd", "ad"))),
    "lyapunov": OrNone(OneOf(("strict", "ball", "off"))),
    "adaptive": Flag(),
    "wind": OneOf(GUST_PRESET_NAMES),
    "wind_model": OneOf(DISTURBANCE_MODES),
    "mass_scale": Real(lo=0.0, hi=100.0, lo_open=True),
    "inertia_scale": Real(lo=0.0, hi=100.0, lo_open=True),
    "x0": Vector(Real(unit="m"), 3),
    "out": Text(),
    "json": Text(),
    "animate": Flag(),
    "progress": OrNone(Flag()),
    **ROTORPY_SPECS,
})


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message (library messages may be long)."""
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def _check(key: str, value: Any) -> Any:
    """``TRACK_SPECS[key].check`` raising :class:`SettingError` with ``key``."""
    try:
        return TRACK_SPECS[key].check(key, value)
    except FieldError as exc:
        raise SettingError(key, str(exc)) from None


def _scenario_error(exc: FieldError) -> SettingError:
    """A Scenario's error (``Scenario.rate: ...``) as the SettingError of its ``track`` key (``rate: ...``)."""
    field = exc.field.removeprefix("Scenario.")
    key = "N" if field == "horizon" else field
    text = str(exc).removeprefix("Scenario.")
    head = f"{field}: "
    if text.startswith(head) and text[len(head):].startswith(field):
        text = text[len(head):]  # "rate: rate must be ..." reads "rate must be ..."
    return SettingError(key, text)


# ---------------------------------------------------------------------- the settings
@dataclasses.dataclass(frozen=True)
class TrackSettings:
    """One closed-loop scenario flown by one or several controllers.

    Parameters
    ----------
    flight : Scenario
        Plant, N, k_max, flight time (None: :data:`TRACK_DURATION`, 30 s), δ,
        update rate, prediction model, offset-free options or preset, rotorpy
        options (:class:`~quadmpc.experiments.scenario.Scenario`); default
        all defaults. Cross-field rules here: k_max ≤ 3N where a C/GMRES
        controller flies (3·5 with the adaptive horizon), the adaptive
        horizon's N in {5, 10, 15}, a duration of at least one update period,
        the offset-free options for a C/GMRES main controller only.
    trajectory : str
        Reference name, one of :data:`~quadmpc.quadrotor.names.REFERENCE_NAMES`,
        default ``"lissajous"`` (the paper's). Ignored with ``reference_csv``.
    trajectory_params : tuple of (str, value) pairs
        Keyword arguments of :func:`~quadmpc.quadrotor.references.make_reference`,
        default none (the paper's parameters for lissajous).
    reference_csv : str or None
        CSV of timed waypoints (:meth:`CsvReference.from_file`), default None.
    controller : str
        Main controller, one of :data:`~quadmpc.quadrotor.names.CONTROLLER_NAMES`
        or ``"se3"`` (:data:`PLANT_CONTROLLERS`: rotorpy's SE3 geometric
        controller at 1 kHz, with ``plant = "rotorpy"`` and
        ``rotorpy_inner = "rotorpy"`` only), default ``"improved"``.
    compare : tuple of str
        Further controllers flown on the same scenario, default none; no
        duplicates, none equal to ``controller``.
    jvp : {"fd", "ad"} or None
        F_U v products; None = each controller's own.
    lyapunov : {"strict", "ball", "off"} or None
        Contraction-check rule; None = each controller's own.
    adaptive : bool
        Adaptive horizon (improved, improved-python, cgmres), default False.
        A compared controller that has no adaptive horizon flies with N fixed.
    wind : {"none", "small", "strong"}
        Gust preset (paper §4.4: at 10, 15, 20 s for 0.2 s), default ``"none"``.
    wind_model : {"acceleration", "drag"}
        How gusts act on the plant, default ``"acceleration"``.
    mass_scale, inertia_scale : float
        Plant parameter mismatch: the plant's mass and inertia are the
        model's times these factors, default 1, in (0, 100].
    x0 : tuple of 3 float
        Initial position, m, default the paper's (0.1, 0.01, 0.01); the
        vehicle starts at rest and level.

    Raises
    ------
    SettingError
        Naming the setting (``key``) and its valid range.
    """

    trajectory: str = "lissajous"
    trajectory_params: tuple = ()
    reference_csv: str | None = None
    controller: str = "improved"
    compare: tuple = ()
    jvp: str | None = None
    lyapunov: str | None = None
    adaptive: bool = False
    wind: str = "none"
    wind_model: str = "acceleration"
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    x0: tuple = DEFAULT_X0[:3]
    flight: Scenario = dataclasses.field(default_factory=Scenario)

    @classmethod
    def from_keys(cls, **keys: Any) -> "TrackSettings":
        """The settings of flat keys: those of :data:`TRACK_KEYS` that are settings, or field names.

        ``N`` may be written ``horizon``; the scenario's keys (``plant``,
        ``N``, ``rate``, ``rotorpy_wind``, ...) go into :attr:`flight`, the
        others are fields. The duration defaults to :data:`TRACK_DURATION`.

        Raises
        ------
        SettingError
            Naming the key, with the messages of :data:`TRACK_SPECS`; an
            unknown key is a SettingError of that key.
        """
        flight: dict[str, Any] = {"duration": TRACK_DURATION}
        rotorpy: dict[str, Any] = {}
        own: dict[str, Any] = {}
        fields = {f.name for f in dataclasses.fields(cls)} - {"flight"}
        for raw, value in keys.items():
            key = "N" if raw == "horizon" else raw
            if key in _SCENARIO_FIELDS:
                flight[_SCENARIO_FIELDS[key]] = _check(key, value)
            elif key in ROTORPY_DEFAULTS:
                rotorpy[key] = _check(key, value)
            elif key in fields:
                own[key] = value
            else:
                raise SettingError(key, f"{key} is no setting of TrackSettings")
        plant = flight.get("plant", "rigid")
        for key, value in rotorpy.items():
            # Scenario checks this too; here in the words of the command line (--plant rotorpy).
            if plant != "rotorpy" and value != ROTORPY_DEFAULTS[key] and key != "vehicle":  # the vehicle: any plant
                raise SettingError(key, f"{key} applies to plant = rotorpy only, not {plant!r}")
        try:
            scenario = Scenario(**flight, rotorpy=rotorpy)
        except FieldError as exc:
            raise _scenario_error(exc) from None
        return cls(**own, flight=scenario)

    def __post_init__(self) -> None:
        try:
            InstanceOf(Scenario).check("flight", self.flight)
        except FieldError as exc:
            raise SettingError("flight", str(exc)) from None
        if self.flight.duration is None:
            object.__setattr__(self, "flight", dataclasses.replace(self.flight, duration=TRACK_DURATION))
        flight = self.flight
        _check("trajectory", self.trajectory)
        params = self.trajectory_params
        if isinstance(params, Mapping):
            params = tuple(sorted(params.items()))
        if not isinstance(params, tuple) or not all(isinstance(p, tuple) and len(p) == 2 for p in params):
            raise SettingError("trajectory_params", "trajectory_params must be a table of keyword arguments")
        object.__setattr__(self, "trajectory_params", params)
        if isinstance(self.reference_csv, os.PathLike):
            object.__setattr__(self, "reference_csv", os.fspath(self.reference_csv))
        _check("reference_csv", self.reference_csv)
        _check("controller", self.controller)
        compare = _check("compare", () if self.compare is None else self.compare)
        if self.controller in compare:
            raise SettingError("compare", f"compare must not repeat the main controller {self.controller!r}, got {list(compare)}")
        object.__setattr__(self, "compare", compare)
        object.__setattr__(self, "adaptive", _check("adaptive", self.adaptive))
        if self.adaptive and flight.horizon not in (5, 10, 15):
            raise SettingError("horizon", f"with the adaptive horizon, N must be 5, 10 or 15; got {flight.horizon}")
        names = (self.controller,) + compare
        if any(n in CGMRES_CONTROLLERS for n in names):
            # The adaptive horizon starts at N but may shrink to N_min = 5:
            # kmax must then fit 3 N_min (CgmresSettings applies the same rule).
            n_for_kmax = 5 if self.adaptive and any(n in ADAPTIVE_CONTROLLERS for n in names) else flight.horizon
            try:
                check_kmax("kmax", flight.kmax, 3 * n_for_kmax)
            except FieldError as exc:
                raise SettingError("kmax", str(exc)) from None
        if flight.duration < flight.update_period - 1e-12:
            raise SettingError("duration", f"duration must be at least one control period {flight.update_period:g} s, got {flight.duration:g}")
        _check("jvp", self.jvp)
        _check("lyapunov", self.lyapunov)
        if self.adaptive and self.controller not in ADAPTIVE_CONTROLLERS:
            raise SettingError("adaptive", f"the adaptive horizon is available for {', '.join(ADAPTIVE_CONTROLLERS)}, not {self.controller!r}")
        for key in ("estimator", "offset_free"):
            if getattr(flight, key) and self.controller not in CGMRES_CONTROLLERS:
                raise SettingError(key, f"{key} is available for {', '.join(CGMRES_CONTROLLERS)}, not {self.controller!r}")
        _check("wind", self.wind)
        _check("wind_model", self.wind_model)
        for key in ("mass_scale", "inertia_scale"):
            object.__setattr__(self, key, _check(key, getattr(self, key)))
        object.__setattr__(self, "x0", _check("x0", self.x0))
        for key, names in (("controller", (self.controller,)), ("compare", compare)):
            for name in names:
                need = PLANT_CONTROLLERS.get(name)
                if need is not None and flight.plant != need:
                    raise SettingError(key, f"{key} {name} (rotorpy's SE3 geometric controller) flies on plant = "
                                            f"{need} only, not {flight.plant!r}: add --plant {need}")
        if "se3" in self.controllers and flight.rotorpy_option("rotorpy_inner") != "rotorpy":
            raise SettingError("rotorpy_inner", "controller se3 is rotorpy's SE3 with rotorpy's own attitude loop: "
                                                f"it needs rotorpy_inner = 'rotorpy', got {flight.rotorpy_option('rotorpy_inner')!r}")

    # ------------------------------------------------------------------ factories
    def setting(self, key: str) -> Any:
        """The value of a flat key (:data:`TRACK_KEYS` or a field name; ``N`` or ``horizon``)."""
        if key in ("N", "horizon"):
            return self.flight.horizon
        if key in _SCENARIO_FIELDS:
            return getattr(self.flight, _SCENARIO_FIELDS[key])
        if key in ROTORPY_DEFAULTS:
            return self.flight.rotorpy_option(key)
        return getattr(self, key)

    @property
    def controllers(self) -> tuple[str, ...]:
        """Every controller flown: the main one first."""
        return (self.controller,) + self.compare

    def reference(self) -> Reference:
        """The reference trajectory (from the CSV file when one is given).

        Raises
        ------
        SettingError
            ``reference_csv`` unreadable or invalid, or bad ``trajectory_params``.
        """
        from quadmpc.quadrotor.references import CsvReference, make_reference

        if self.reference_csv is not None:
            try:
                return CsvReference.from_file(self.reference_csv)
            except (OSError, ValueError) as exc:
                # The message names the file already (CsvReference.from_file).
                raise SettingError("reference_csv", one_line(exc)) from None
        try:
            return make_reference(self.trajectory, **dict(self.trajectory_params))
        except (TypeError, ValueError) as exc:
            raise SettingError("trajectory_params", f"trajectory_params: {one_line(exc)}") from None

    def plant_params(self) -> VehicleParams:
        """The true vehicle's mass, gravity and inertia: the nominal vehicle's scaled by ``mass_scale``/``inertia_scale``."""
        return self.flight.nominal_vehicle().params.scaled(self.mass_scale, self.inertia_scale)

    def plant_vehicle(self) -> Any:
        """The true :class:`~quadmpc.quadrotor.vehicle.Vehicle`: the nominal one (``vehicle``) scaled by
        ``mass_scale``/``inertia_scale`` (the controllers model the nominal one: the only model mismatch)."""
        return self.flight.nominal_vehicle().scaled(self.mass_scale, self.inertia_scale)

    def make_plant(self, controller: str | None = None) -> Union[RigidBodyPlant, PointMassPlant, RotorpyPlant]:
        """The plant settings (not compiled) that ``controller`` flies on: the true vehicle
        (:meth:`plant_vehicle`; see :meth:`Scenario.make_plant <quadmpc.experiments.scenario.Scenario.make_plant>`)."""
        return self.flight.make_plant(self.plant_vehicle(), controller=controller)

    def make_controller(self, name: str, reference: Reference | None = None) -> Any:
        """The controller object of ``name``, ready for :func:`quadmpc.quadrotor.sim.simulate`.

        Registry controllers through :meth:`controller_config` and
        :func:`~quadmpc.quadrotor.controllers.make_controller` (compiling or reusing
        their kernels); ``"se3"`` through :func:`~quadmpc.experiments.scenario.build_controller`.
        Both know the nominal vehicle only.
        """
        from quadmpc.experiments.scenario import build_controller
        from quadmpc.quadrotor.controllers import make_controller

        reference = reference if reference is not None else self.reference()
        if name in PLANT_CONTROLLERS:
            return build_controller(self.flight, name, reference)
        return make_controller(self.controller_config(name, reference))

    def disturbance(self) -> Disturbance:
        """The gust scenario of ``wind`` and ``wind_model``."""
        from quadmpc.quadrotor.disturbances import gust_preset

        return gust_preset(self.wind, mode=self.wind_model)

    def initial_state(self) -> tuple[float, ...]:
        """``[p0; v0]`` (6,), m and m/s: ``x0`` at rest."""
        return tuple(self.x0) + (0.0, 0.0, 0.0)

    def controller_config(self, name: str, reference: Reference | None = None) -> ControllerConfig:
        """The registry configuration of controller ``name`` on this scenario.

        :func:`~quadmpc.experiments.scenario.controller_config` of :attr:`flight`
        with this command's ``jvp``, ``lyapunov`` and ``adaptive``, validated at once.

        Parameters
        ----------
        name : str
            A controller name.
        reference : Reference, optional
            The reference, if already built (default :meth:`reference`).

        Raises
        ------
        SettingError
            When the combination is invalid (key ``controller``, or
            ``estimator_bandwidth``), or for a controller outside the registry
            (``se3``: see :meth:`make_controller`).
        """
        from quadmpc.experiments.scenario import controller_config

        if name in PLANT_CONTROLLERS:
            raise SettingError("controller", f"controller {name} is not a registry controller (no ControllerConfig); "
                                             "use TrackSettings.make_controller")
        try:
            config = controller_config(self.flight, name, reference if reference is not None else self.reference(),
                                       jvp=self.jvp, lyapunov=self.lyapunov, adaptive=self.adaptive)
            config.settings()  # validates the controller's own settings now, before any run
        except ValueError as exc:
            key = "estimator_bandwidth" if "EstimatorSettings.bandwidth" in str(exc) else "controller"
            raise SettingError(key, f"controller {name}: {one_line(exc)}") from None
        return config

    def validate(self) -> Reference:
        """Build everything that can fail before a run; returns the reference.

        Raises
        ------
        SettingError
            Naming the first invalid setting.
        """
        reference = self.reference()
        for name in self.controllers:
            if name not in PLANT_CONTROLLERS:
                self.controller_config(name, reference)
        try:
            self.make_plant()
        except ValueError as exc:
            # The plant's inner step must divide the control period.
            raise SettingError("dt", f"dt: {one_line(exc)}") from None
        try:
            self.disturbance()
        except ValueError as exc:
            raise SettingError("wind", one_line(exc)) from None
        return reference

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable settings (keys as in configuration files, the scenario's among them)."""
        out = {key: self.setting(key) for key in _DICT_KEYS}
        out["trajectory_params"] = dict(self.trajectory_params)
        out["compare"] = list(self.compare)
        out["x0"] = list(self.x0)
        return out
