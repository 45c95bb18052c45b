"""Settings of one closed-loop scenario, and TOML configuration files.

:class:`TrackSettings` is everything ``quadmpc track`` needs to fly one
scenario (reference, controller, plant, wind, mismatch) as a frozen,
validated dataclass, with the factories that turn it into the library's
objects (:class:`~quadmpc.quadrotor.controllers.ControllerConfig`, a plant, a
:class:`~quadmpc.quadrotor.disturbances.Disturbance`). :func:`load_config` reads a TOML
file holding any of the command-line settings, rejecting unknown keys.

Errors are :class:`SettingError` (a :class:`ValueError`) carrying the key of
the offending setting, so that the command line can name the option
(``--kmax``) and the library user the field (``kmax``).

TOML layout
-----------
Keys are the long option names of ``quadmpc track`` without the dashes;
``-`` and ``_`` are interchangeable and ``N`` may also be written ``n`` or
``horizon``. The keys may sit at the top level or in a ``[track]`` table::

    trajectory = "circle"
    N = 15
    kmax = 10
    wind = "strong"
    compare = ["mcgmres", "ipopt"]

    [trajectory_params]      # keyword arguments of make_reference
    radius = 0.8
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping, Sequence, Union

from quadmpc.quadrotor.controllers import (
    CONTROLLER_NAMES,
    FIRST_INTERVALS,
    ControllerConfig,
    check_rate,
    make_controller,
    update_period,
)
from quadmpc.quadrotor.estimation import estimator_for_plant
from quadmpc.quadrotor.disturbances import DISTURBANCE_MODES, GUST_PRESET_NAMES, Disturbance, gust_preset
from quadmpc.quadrotor.params import DEFAULT_X0, VehicleParams
from quadmpc.quadrotor.plant_factory import PLANT_NAMES, make_plant, require_plant
from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.presets import PRESET_NAMES, PRESET_SETS, preset_config, preset_fields
from quadmpc.quadrotor.rotorpy.plant import INNER_LOOPS, RotorpyPlant
from quadmpc.quadrotor.rotorpy.vehicle import VEHICLE_NAMES
from quadmpc.quadrotor.rotorpy.wind import WIND_KINDS, WindSpec
from quadmpc.quadrotor.references import REFERENCE_NAMES, CsvReference, Reference, make_reference
from quadmpc.engine.validation import FieldError, Flag, Int, OneOf, OrNone, Real, Seq, Spec, Text, Vector, check_kmax

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "ADAPTIVE_CONTROLLERS",
    "CGMRES_CONTROLLERS",
    "PLANT_CONTROLLERS",
    "PLANT_NAMES",
    "TRACK_CONTROLLER_NAMES",
    "TRACK_KEYS",
    "TRACK_SPECS",
    "SettingError",
    "TrackSettings",
    "load_config",
    "describe_rotorpy",
    "make_plant",
    "rotorpy_fields",
    "rotorpy_plant_kwargs",
]

PathLike = Union[str, "os.PathLike[str]"]

# Inner-loop step (s) of each command-line plant: the update rate must divide its rate.
_PLANT_INNER_DT = {"rigid": RigidBodyPlant.inner_dt, "pointmass": PointMassPlant.inner_dt,
                   "rotorpy": RotorpyPlant.inner_dt}
#: Defaults of the rotorpy plant's options (issue 10's scenarios); any other
#: value needs ``plant = "rotorpy"``.
ROTORPY_DEFAULTS: Mapping[str, Any] = MappingProxyType({
    "rotorpy_wind": "none", "rotorpy_wind_mean": (2.0, 0.0, 0.0), "rotorpy_gust_sigma": (1.0, 1.0, 0.5),
    "rotorpy_vehicle": "paper-hummingbird", "rotorpy_seed": 0, "rotorpy_inner": "rotorpy",
})
#: Controllers whose settings include k_max (the C/GMRES family): k_max ≤ 3N applies.
CGMRES_CONTROLLERS: tuple[str, ...] = ("improved", "improved-python", "cgmres", "mcgmres")
#: Controllers that accept the adaptive horizon.
ADAPTIVE_CONTROLLERS: tuple[str, ...] = ("improved", "improved-python", "cgmres")
#: Controllers of ``track`` that are not in the registry, each with the one plant it flies on: ``se3`` is
#: rotorpy's own SE3 geometric controller (``SE3Control``, default gains) at the plant's inner rate (1 kHz)
#: with rotorpy's attitude loop (:class:`quadmpc.quadrotor.rotorpy.adapter.RotorpySE3`; issue 10's comparison row).
PLANT_CONTROLLERS: Mapping[str, str] = MappingProxyType({"se3": "rotorpy"})
#: Every controller name ``track`` accepts (``--controller``, ``--compare``).
TRACK_CONTROLLER_NAMES: tuple[str, ...] = CONTROLLER_NAMES + tuple(PLANT_CONTROLLERS)

#: Keys a configuration file of ``quadmpc track`` may hold (canonical spelling).
TRACK_KEYS: tuple[str, ...] = (
    "trajectory", "trajectory_params", "reference_csv", "controller", "plant", "N", "kmax",
    "duration", "dt", "rate", "discretization", "jvp", "lyapunov", "adaptive", "offset_free",
    "estimator", "estimator_bandwidth", "first_interval", "wind", "wind_model",
    "mass_scale", "inertia_scale", "x0", "compare", "out", "json", "animate", "progress",
    "rotorpy_wind", "rotorpy_wind_mean", "rotorpy_gust_sigma", "rotorpy_vehicle", "rotorpy_seed",
    "rotorpy_inner", "preset",
)  # fmt: skip

# Alternative spellings accepted in files, mapped to the canonical key.
_KEY_ALIASES: tuple[tuple[str, str], ...] = (("n", "N"), ("horizon", "N"))


class SettingError(FieldError):
    """An invalid setting; ``key`` names it (a :data:`TRACK_KEYS` entry or a field).

    Parameters
    ----------
    key : str
        Setting at fault, e.g. ``"kmax"``.
    message : str
        One-line explanation including the valid range.
    """

    def __init__(self, key: str, message: str) -> None:
        super().__init__(key, message)
        self.key = key


#: Valid values of every setting (TrackSettings fields and configuration-file
#: keys alike; see :mod:`quadmpc.engine.validation`). Cross-field rules (k_max <= 3N,
#: the adaptive horizon's N, duration >= dt) are checked by TrackSettings.
TRACK_SPECS: Mapping[str, Spec] = MappingProxyType({
    "trajectory": OneOf(REFERENCE_NAMES),
    "reference_csv": OrNone(Text()),
    "controller": OneOf(TRACK_CONTROLLER_NAMES),
    "compare": Seq(OneOf(TRACK_CONTROLLER_NAMES), min_len=0, unique=True),
    "plant": OneOf(PLANT_NAMES),
    "N": Int(lo=1, hi=500),
    "kmax": Int(lo=1),
    "duration": Real(lo=0.0, hi=1e6, lo_open=True, unit="s"),
    "dt": Real(lo=0.0, hi=10.0, lo_open=True, unit="s"),
    "rate": OrNone(Real(lo=0.0, lo_open=True, unit="Hz")),
    "discretization": OneOf(("euler", "rk4")),
    "jvp": OrNone(OneOf(("fd", "ad"))),
    "lyapunov": OrNone(OneOf(("strict", "ball", "off"))),
    "adaptive": Flag(),
    "offset_free": Flag(),
    "estimator": Flag(),
    "estimator_bandwidth": Real(lo=0.0, lo_open=True, hi=1e4, unit="rad/s"),
    "preset": OrNone(OneOf(PRESET_NAMES)),
    "first_interval": OneOf(FIRST_INTERVALS),
    "wind": OneOf(GUST_PRESET_NAMES),
    "wind_model": OneOf(DISTURBANCE_MODES),
    "mass_scale": Real(lo=0.0, hi=100.0, lo_open=True),
    "inertia_scale": Real(lo=0.0, hi=100.0, lo_open=True),
    "x0": Vector(Real(unit="m"), 3),
    "out": Text(),
    "json": Text(),
    "animate": Flag(),
    "progress": OrNone(Flag()),
    "rotorpy_wind": OneOf(WIND_KINDS),
    "rotorpy_wind_mean": Vector(Real(lo=-100.0, hi=100.0, unit="m/s"), 3),
    "rotorpy_gust_sigma": Vector(Real(lo=0.0, hi=100.0, unit="m/s"), 3),
    "rotorpy_vehicle": OneOf(VEHICLE_NAMES),
    "rotorpy_seed": Int(lo=0, hi=2**63 - 1),
    "rotorpy_inner": OneOf(INNER_LOOPS),
})


#: ROTORPY_DEFAULTS keys that make up the rotorpy wind (:class:`~quadmpc.quadrotor.rotorpy.wind.WindSpec` field of
#: each); every other key is passed to :func:`~quadmpc.quadrotor.plant_factory.make_plant` as a keyword argument.
_ROTORPY_WIND_FIELDS: Mapping[str, str] = MappingProxyType({
    "rotorpy_wind": "kind", "rotorpy_wind_mean": "mean", "rotorpy_gust_sigma": "sigma", "rotorpy_seed": "seed",
})


def rotorpy_fields(owner: str, plant: str, values: Any = None, *, fixed: Sequence[str] = ()) -> tuple:
    """The rotorpy plant's options of a settings class (bench, compare, sweep), validated like TrackSettings'.

    One definition of these options for every command: the keys and
    defaults are :data:`ROTORPY_DEFAULTS`, the valid values
    :data:`TRACK_SPECS` (the ``rotorpy_*`` fields of :class:`TrackSettings`).

    Parameters
    ----------
    owner : str
        Class name used in messages (``"SweepSpec"``).
    plant : str
        The settings' plant: a value other than the default needs ``"rotorpy"``.
    values : mapping or sequence of (key, value) pairs, optional
        Options given; missing keys take their defaults.
    fixed : sequence of str
        Keys the owner sets itself (e.g. the sweep seeds each run's gust):
        they must keep their defaults.

    Returns
    -------
    tuple of (str, value) pairs
        Every key of :data:`ROTORPY_DEFAULTS`, in its order, with its
        normalised value (hashable and picklable).

    Raises
    ------
    ValueError
        Naming ``owner.<key>``: an unknown key, an invalid value, a fixed key
        set, or a non-default value with another plant.
    """
    given = dict(values.items() if isinstance(values, Mapping) else (values or ()))
    unknown = sorted(set(given) - set(ROTORPY_DEFAULTS), key=str)
    if unknown:
        raise FieldError(f"{owner}.rotorpy", f"{owner}.rotorpy: unknown option {unknown[0]!r}; valid: "
                         + ", ".join(ROTORPY_DEFAULTS))
    out = []
    for key, default in ROTORPY_DEFAULTS.items():
        value = TRACK_SPECS[key].check(f"{owner}.{key}", given.get(key, default))
        if key in fixed and value != default:
            raise FieldError(f"{owner}.{key}", f"{owner}.{key} is set by {owner} itself (default {default!r}), "
                             f"got {value!r}")
        if value != default and plant != "rotorpy":
            raise FieldError(f"{owner}.{key}", f"{owner}.{key} applies to plant rotorpy only, not {plant!r}")
        out.append((key, value))
    return tuple(out)


def rotorpy_plant_kwargs(fields: Any, seed: int | None = None) -> dict[str, Any]:
    """Keyword arguments of :func:`~quadmpc.quadrotor.plant_factory.make_plant` for rotorpy options.

    Parameters
    ----------
    fields : mapping or sequence of (key, value) pairs
        Validated options (:func:`rotorpy_fields`, or a settings object's
        ``rotorpy_*`` values).
    seed : int, optional
        Seed of the Dryden gust instead of ``rotorpy_seed`` (a sweep's run seed).

    Returns
    -------
    dict
        ``rotorpy_wind`` (a :class:`~quadmpc.quadrotor.rotorpy.wind.WindSpec`) and the
        other options (``rotorpy_vehicle``, ...) as given.
    """
    values = dict(ROTORPY_DEFAULTS)
    values.update(fields.items() if isinstance(fields, Mapping) else fields)
    wind = {name: values.pop(key) for key, name in _ROTORPY_WIND_FIELDS.items()}
    if seed is not None:
        wind["seed"] = int(seed)
    return {"rotorpy_wind": WindSpec(**wind), **values}


def describe_rotorpy(fields: Any, seed: str | None = None) -> str:
    """The rotorpy options in words for reports (``"rotorpy wind dryden (mean 2, 0, 0 m/s, ...), vehicle ..."``).

    ``seed`` replaces the gust seed's value in the text (e.g. ``"per run"``).
    """
    values = dict(ROTORPY_DEFAULTS)
    values.update(fields.items() if isinstance(fields, Mapping) else fields)
    vec = lambda v: ", ".join(f"{x:g}" for x in v)  # noqa: E731
    wind = values["rotorpy_wind"]
    text = f"rotorpy wind {wind}"
    if wind == "constant":
        text += f" ({vec(values['rotorpy_wind_mean'])} m/s)"
    elif wind == "dryden":
        text += (f" (mean {vec(values['rotorpy_wind_mean'])} m/s, gust σ {vec(values['rotorpy_gust_sigma'])} m/s "
                 f"stationary, seed {values['rotorpy_seed'] if seed is None else seed})")
    others = [f"{key.removeprefix('rotorpy_')} {value}" for key, value in values.items()
              if key not in _ROTORPY_WIND_FIELDS]
    return ", ".join([text, *others])


def _check(key: str, value: Any, label: str | None = None) -> Any:
    """``TRACK_SPECS[key].check`` raising :class:`SettingError` with ``key``."""
    try:
        return TRACK_SPECS[key].check(key if label is None else label, value)
    except FieldError as exc:
        raise SettingError(key, str(exc)) from None


# ---------------------------------------------------------------------- the settings
@dataclasses.dataclass(frozen=True)
class TrackSettings:
    """One closed-loop scenario flown by one or several controllers.

    Parameters
    ----------
    trajectory : str
        Reference name, one of :data:`~quadmpc.quadrotor.references.REFERENCE_NAMES`,
        default ``"lissajous"`` (the paper's). Ignored with ``reference_csv``.
    trajectory_params : tuple of (str, value) pairs
        Keyword arguments of :func:`~quadmpc.quadrotor.references.make_reference`,
        default none (the paper's parameters for lissajous).
    reference_csv : str or None
        CSV of timed waypoints (:meth:`CsvReference.from_file`), default None.
    controller : str
        Main controller, one of :data:`~quadmpc.quadrotor.controllers.CONTROLLER_NAMES`
        or ``"se3"`` (:data:`PLANT_CONTROLLERS`: rotorpy's SE3 geometric
        controller at 1 kHz, with ``plant = "rotorpy"`` and
        ``rotorpy_inner = "rotorpy"`` only), default ``"improved"``.
    compare : tuple of str
        Further controllers flown on the same scenario, default none; no
        duplicates, none equal to ``controller``.
    plant : {"rigid", "pointmass", "rotorpy"}
        Default ``"rigid"``. ``"rotorpy"`` needs the ``rotorpy`` extra (a
        SettingError saying how to install it otherwise).
    horizon : int
        N, default 10, in [1, 500] like Ocp.horizon (5, 10 or 15 with ``adaptive``).
    kmax : int
        GMRES iterations per update (d_max), default 5, in [1, 3N].
    duration : float
        Flight time, s, default 30, in [dt, 1e6].
    dt : float
        Shooting interval δ, s, default 0.1, in (0, 10]; also the update
        period when ``rate`` is None.
    rate : float or None
        Update rate 1/Δt, Hz, set apart from δ (e.g. 100); default None = 1/δ.
        Valid: not slower than the shooting interval (1/rate ≤ δ) and dividing
        the plant's inner-loop rate (1 kHz) into a whole number of steps; the
        plant's outer period is 1/rate.
    discretization : {"euler", "rk4"}
        Prediction model, default ``"euler"``.
    jvp : {"fd", "ad"} or None
        F_U v products; None = each controller's own.
    lyapunov : {"strict", "ball", "off"} or None
        Contraction-check rule; None = each controller's own.
    adaptive : bool
        Adaptive horizon (improved, improved-python, cgmres), default False.
        A compared controller that has no adaptive horizon flies with N fixed.
    offset_free : bool
        Offset-free prediction for the C/GMRES controllers, default False; a
        compared ipopt/smc flies without it.
    estimator : bool
        Offset-free prediction through the [p, v, d] Kalman filter
        (:mod:`quadmpc.quadrotor.estimation`) for the C/GMRES controllers, with the
        plant's inner-loop lag, drag and thrust limit
        (:func:`~quadmpc.quadrotor.estimation.estimator_for_plant`); default False; not
        with ``offset_free``.
    estimator_bandwidth : float
        Its bandwidth ω_d, rad/s, default 1.5, in (0, 0.2/Δt].
    first_interval : {"step", "update"}
        First prediction interval δ (default) or the update period Δt
        (:attr:`~quadmpc.quadrotor.controllers.ControllerConfig.first_interval`).
    preset : str or None
        A named configuration of :mod:`quadmpc.quadrotor.presets` (``"offset-free"``:
        issue 10's), default None. The C/GMRES controllers get
        :func:`~quadmpc.quadrotor.presets.preset_config` of the *nominal* plant
        (``mass_scale``/``inertia_scale`` not told to the controller); a
        compared ipopt/smc flies at the preset's rate. The settings it sets
        itself (:data:`~quadmpc.quadrotor.presets.PRESET_SETS`: rate, discretization,
        first_interval, estimator, estimator_bandwidth, offset_free) must keep
        their defaults beside it.
    wind : {"none", "small", "strong"}
        Gust preset (SPEC §7: at 10, 15, 20 s for 0.2 s), default ``"none"``.
    wind_model : {"acceleration", "drag"}
        How gusts act on the plant, default ``"acceleration"``.
    mass_scale, inertia_scale : float
        Plant parameter mismatch: the plant's mass and inertia are the
        model's times these factors, default 1, in (0, 100].
    x0 : tuple of 3 float
        Initial position, m, default the paper's (0.1, 0.01, 0.01); the
        vehicle starts at rest and level.
    rotorpy_wind : {"none", "constant", "dryden"}
        Wind of the rotorpy plant (:class:`~quadmpc.quadrotor.rotorpy.wind.WindSpec`),
        default ``"none"``. Options other than the defaults need
        ``plant = "rotorpy"``.
    rotorpy_wind_mean : tuple of 3 float
        Constant / mean wind, m/s, default (2, 0, 0); each in [−100, 100].
    rotorpy_gust_sigma : tuple of 3 float
        Dryden gust standard deviation per axis, m/s, default (1, 1, 0.5);
        each in [0, 100].
    rotorpy_vehicle : str
        rotorpy vehicle preset (:data:`~quadmpc.quadrotor.rotorpy.vehicle.VEHICLE_NAMES`),
        default ``"paper-hummingbird"`` (issue 10's vehicle).
    rotorpy_seed : int
        Seed of the Dryden gust, default 0, >= 0.
    rotorpy_inner : {"rotorpy", "quadmpc"}
        Attitude loop of the rotorpy plant: rotorpy's ``cmd_ctatt`` controller
        (default) or quadmpc's inner loop (decoupling + attitude PID) whose
        thrust and torque are mapped to rotorpy's motor-speed commands
        (:attr:`quadmpc.quadrotor.rotorpy.plant.RotorpyPlant.inner`).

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
    plant: str = "rigid"
    horizon: int = 10
    kmax: int = 5
    duration: float = 30.0
    dt: float = 0.1
    rate: float | None = None
    discretization: str = "euler"
    jvp: str | None = None
    lyapunov: str | None = None
    adaptive: bool = False
    offset_free: bool = False
    estimator: bool = False
    estimator_bandwidth: float = 1.5
    first_interval: str = "step"
    preset: str | None = None
    wind: str = "none"
    wind_model: str = "acceleration"
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    x0: tuple = DEFAULT_X0[:3]
    rotorpy_wind: str = "none"
    rotorpy_wind_mean: tuple = (2.0, 0.0, 0.0)
    rotorpy_gust_sigma: tuple = (1.0, 1.0, 0.5)
    rotorpy_vehicle: str = "paper-hummingbird"
    rotorpy_seed: int = 0
    rotorpy_inner: str = "rotorpy"

    def __post_init__(self) -> None:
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
        _check("plant", self.plant)
        object.__setattr__(self, "horizon", _check("N", self.horizon))
        object.__setattr__(self, "adaptive", _check("adaptive", self.adaptive))
        if self.adaptive and self.horizon not in (5, 10, 15):
            raise SettingError("horizon", f"with the adaptive horizon, N must be 5, 10 or 15; got {self.horizon}")
        object.__setattr__(self, "kmax", _check("kmax", self.kmax))
        names = (self.controller,) + compare
        if any(n in CGMRES_CONTROLLERS for n in names):
            # The adaptive horizon starts at N but may shrink to N_min = 5:
            # kmax must then fit 3 N_min (CgmresSettings applies the same rule).
            n_for_kmax = 5 if self.adaptive and any(n in ADAPTIVE_CONTROLLERS for n in names) else self.horizon
            try:
                check_kmax("kmax", self.kmax, 3 * n_for_kmax)
            except FieldError as exc:
                raise SettingError("kmax", str(exc)) from None
        object.__setattr__(self, "dt", _check("dt", self.dt))
        _check("preset", self.preset)
        if self.preset is not None:
            for key, default in PRESET_SETS.items():
                if getattr(self, key) != default:
                    raise SettingError(key, f"{key}: the preset {self.preset!r} sets it itself (leave it at "
                                            f"{default!r}), got {getattr(self, key)!r}")
        object.__setattr__(self, "duration", _check("duration", self.duration))
        if self.rate is not None:
            object.__setattr__(self, "rate", _check("rate", self.rate))
            try:
                update_period(self.rate, self.dt)
                check_rate(self.rate, _PLANT_INNER_DT.get(self.plant, RigidBodyPlant.inner_dt))
            except ValueError as exc:
                raise SettingError("rate", _one_line(exc)) from None
        if self.duration < self.update_period - 1e-12:
            raise SettingError("duration", f"duration must be at least one control period {self.update_period:g} s, got {self.duration:g}")
        _check("discretization", self.discretization)
        _check("jvp", self.jvp)
        _check("lyapunov", self.lyapunov)
        if self.adaptive and self.controller not in ADAPTIVE_CONTROLLERS:
            raise SettingError("adaptive", f"the adaptive horizon is available for {', '.join(ADAPTIVE_CONTROLLERS)}, not {self.controller!r}")
        object.__setattr__(self, "offset_free", _check("offset_free", self.offset_free))
        for key in ("estimator", "estimator_bandwidth", "first_interval"):
            object.__setattr__(self, key, _check(key, getattr(self, key)))
        if self.estimator and self.offset_free:
            raise SettingError("estimator", "estimator and offset_free are two estimators of the same bias: choose one")
        if self.estimator and self.controller not in CGMRES_CONTROLLERS:
            raise SettingError("estimator", f"estimator is available for {', '.join(CGMRES_CONTROLLERS)}, not {self.controller!r}")
        if self.offset_free and self.controller not in CGMRES_CONTROLLERS:
            raise SettingError("offset_free", f"offset_free is available for {', '.join(CGMRES_CONTROLLERS)}, not {self.controller!r}")
        _check("wind", self.wind)
        _check("wind_model", self.wind_model)
        for key in ("mass_scale", "inertia_scale"):
            object.__setattr__(self, key, _check(key, getattr(self, key)))
        object.__setattr__(self, "x0", _check("x0", self.x0))
        for key in ROTORPY_DEFAULTS:
            object.__setattr__(self, key, _check(key, getattr(self, key)))
            if self.plant != "rotorpy" and getattr(self, key) != ROTORPY_DEFAULTS[key]:
                raise SettingError(key, f"{key} applies to plant = rotorpy only, not {self.plant!r}")
        for key, names in (("controller", (self.controller,)), ("compare", compare)):
            for name in names:
                need = PLANT_CONTROLLERS.get(name)
                if need is not None and self.plant != need:
                    raise SettingError(key, f"{key} {name} (rotorpy's SE3 geometric controller) flies on plant = "
                                            f"{need} only, not {self.plant!r}: add --plant {need}")
        if "se3" in self.controllers and self.rotorpy_inner != "rotorpy":
            raise SettingError("rotorpy_inner", "controller se3 is rotorpy's SE3 with rotorpy's own attitude loop: "
                                                f"it needs rotorpy_inner = 'rotorpy', got {self.rotorpy_inner!r}")
        try:
            require_plant(self.plant)
        except ImportError as exc:  # quadmpc.quadrotor.rotorpy.RotorpyMissing: one line saying how to install it
            raise SettingError("plant", str(exc)) from None

    # ------------------------------------------------------------------ factories
    @property
    def update_period(self) -> float:
        """The update period Δt in s (the plant's outer period): 1/rate (the preset's rate with ``preset``), or δ = dt."""
        rate = self.update_rate
        return self.dt if rate is None else 1.0 / rate

    @property
    def update_rate(self) -> float | None:
        """The update rate in Hz: ``rate``, the preset's with ``preset``, or None (1/dt)."""
        return preset_fields(self.preset)["rate"] if self.preset is not None else self.rate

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
        if self.reference_csv is not None:
            try:
                return CsvReference.from_file(self.reference_csv)
            except (OSError, ValueError) as exc:
                # The message names the file already (CsvReference.from_file).
                raise SettingError("reference_csv", _one_line(exc)) from None
        try:
            return make_reference(self.trajectory, **dict(self.trajectory_params))
        except (TypeError, ValueError) as exc:
            raise SettingError("trajectory_params", f"trajectory_params: {_one_line(exc)}") from None

    def model_params(self) -> VehicleParams:
        """The controller's (nominal) vehicle, SPEC §1."""
        return VehicleParams()

    def plant_params(self) -> VehicleParams:
        """The true vehicle: the nominal one scaled by ``mass_scale``/``inertia_scale``."""
        return self.model_params().scaled(self.mass_scale, self.inertia_scale)

    def rotorpy_wind_spec(self) -> WindSpec:
        """The rotorpy plant's wind (:class:`~quadmpc.quadrotor.rotorpy.wind.WindSpec`)."""
        return self.rotorpy_plant_kwargs()["rotorpy_wind"]

    def rotorpy_plant_kwargs(self) -> dict[str, Any]:
        """:func:`rotorpy_plant_kwargs` of this scenario's ``rotorpy_*`` settings."""
        return rotorpy_plant_kwargs({key: getattr(self, key) for key in ROTORPY_DEFAULTS})

    def make_plant(self, controller: str | None = None) -> Union[RigidBodyPlant, PointMassPlant, RotorpyPlant]:
        """The plant settings (not compiled) that ``controller`` flies on.

        For ``"se3"`` the rotorpy plant updates at its inner rate
        (``outer_dt = inner_dt``, 1 ms) with the thrust projected on the body z
        axis at every step (``thrust="projected"``), i.e. rotorpy's SE3 +
        ``cmd_ctatt`` loop; for every other controller (and None) the plant of
        the update period.
        """
        plant = make_plant(self.plant, self.plant_params(), self.update_period, **self.rotorpy_plant_kwargs())
        if controller in PLANT_CONTROLLERS:
            plant = dataclasses.replace(plant, outer_dt=plant.inner_dt, thrust="projected")
        return plant

    def make_controller(self, name: str, reference: Reference | None = None) -> Any:
        """The controller object of ``name``, ready for :func:`quadmpc.quadrotor.sim.simulate`.

        Registry controllers through :meth:`controller_config` and
        :func:`~quadmpc.quadrotor.controllers.make_controller` (compiling or reusing
        their kernels); ``"se3"``: :class:`~quadmpc.quadrotor.rotorpy.adapter.RotorpySE3`
        with the model's mass and the rotorpy vehicle, updating every
        ``make_plant("se3").outer_dt`` (1 ms).
        """
        reference = reference if reference is not None else self.reference()
        if name == "se3":
            from quadmpc.quadrotor.rotorpy.adapter import RotorpySE3
            from quadmpc.quadrotor.rotorpy.vehicle import vehicle_preset

            return RotorpySE3(reference, params=self.model_params(), vehicle=vehicle_preset(self.rotorpy_vehicle),
                              dt=self.make_plant(name).outer_dt)
        return make_controller(self.controller_config(name, reference))

    def disturbance(self) -> Disturbance:
        """The gust scenario of ``wind`` and ``wind_model``."""
        return gust_preset(self.wind, mode=self.wind_model)

    def initial_state(self) -> tuple[float, ...]:
        """``[p0; v0]`` (6,), m and m/s: ``x0`` at rest."""
        return tuple(self.x0) + (0.0, 0.0, 0.0)

    def controller_config(self, name: str, reference: Reference | None = None) -> ControllerConfig:
        """The registry configuration of controller ``name`` on this scenario.

        Parameters
        ----------
        name : str
            A controller name.
        reference : Reference, optional
            The reference, if already built (default :meth:`reference`).

        Raises
        ------
        SettingError
            When the combination is invalid (key ``controller``), or for a
            controller outside the registry (``se3``: see :meth:`make_controller`).
        """
        if name in PLANT_CONTROLLERS:
            raise SettingError("controller", f"controller {name} is not a registry controller (no ControllerConfig); "
                                             "use TrackSettings.make_controller")
        if self.preset is not None and name in CGMRES_CONTROLLERS:
            nominal = make_plant(self.plant, self.model_params(), self.update_period, **self.rotorpy_plant_kwargs())
            try:
                return preset_config(self.preset, nominal, name=name, horizon=self.horizon, kmax=self.kmax,
                                     dt=self.dt, reference=reference if reference is not None else self.reference(),
                                     params=self.model_params(), jvp=self.jvp, lyapunov=self.lyapunov,
                                     adaptive=self.adaptive and name in ADAPTIVE_CONTROLLERS)
            except ValueError as exc:
                raise SettingError("controller", f"controller {name}: {_one_line(exc)}") from None
        try:
            config = ControllerConfig(
                name=name,
                horizon=self.horizon,
                kmax=self.kmax,
                dt=self.dt,
                rate=self.update_rate,
                reference=reference if reference is not None else self.reference(),
                params=self.model_params(),
                discretization=self.discretization,
                jvp=self.jvp,
                lyapunov=self.lyapunov,
                adaptive=self.adaptive and name in ADAPTIVE_CONTROLLERS,
                offset_free=self.offset_free and name in CGMRES_CONTROLLERS,
                first_interval=self.first_interval,
                estimator=(estimator_for_plant(self.make_plant(), self.estimator_bandwidth)
                           if self.estimator and name in CGMRES_CONTROLLERS else None),
            )
            config.settings()  # validates the controller's own settings now, before any run
        except ValueError as exc:
            key = "estimator_bandwidth" if "EstimatorSettings.bandwidth" in str(exc) else "controller"
            raise SettingError(key, f"controller {name}: {_one_line(exc)}") from None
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
            raise SettingError("dt", f"dt: {_one_line(exc)}") from None
        try:
            self.disturbance()
        except ValueError as exc:
            raise SettingError("wind", _one_line(exc)) from None
        return reference

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable settings (keys as in configuration files)."""
        out = {key: getattr(self, key) for key in (f.name for f in dataclasses.fields(self))}
        out["N"] = out.pop("horizon")
        out["trajectory_params"] = dict(self.trajectory_params)
        out["compare"] = list(self.compare)
        out["x0"] = list(self.x0)
        return out


def _one_line(exc: BaseException) -> str:
    """The first line of an exception's message (library messages may be long)."""
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


# ------------------------------------------------------------------------- TOML files
def load_config(path: PathLike, allowed: Sequence[str] = TRACK_KEYS, section: str = "track") -> dict[str, Any]:
    """Read a TOML configuration file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    allowed : sequence of str
        Canonical keys accepted (default :data:`TRACK_KEYS`).
    section : str
        Name of an optional table holding the keys (default ``"track"``).

    Returns
    -------
    dict
        Canonical key -> value, as written in the file.

    Raises
    ------
    SettingError
        Key ``config``: unreadable file, invalid TOML, or an unknown key (the
        message names it and lists the valid keys). Key of the setting: a
        value of the wrong type or outside its range (:data:`TRACK_SPECS`,
        the same checks as :class:`TrackSettings`; a string ``"20"`` is not a
        number, ``1`` is not ``true``).
    """
    where = str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise SettingError("config", f"cannot read config {where}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise SettingError("config", f"config {where} is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise SettingError("config", f"config {where} is not valid TOML: {_one_line(exc)}") from None
    if section in data and isinstance(data[section], dict):
        rest = sorted(k for k in data if k != section)
        if rest:
            raise SettingError("config", f"config {where}: unknown key {rest[0]!r} beside the [{section}] table")
        data = data[section]
    aliases = dict(_KEY_ALIASES)
    allowed_set = set(allowed)
    out: dict[str, Any] = {}
    for raw_key, value in data.items():
        key = raw_key.replace("-", "_")
        key = aliases.get(key, key) if key not in allowed_set else key
        if key not in allowed_set:
            raise SettingError(
                "config",
                f"config {where}: unknown key {raw_key!r}; valid keys are {', '.join(allowed)}",
            )
        if key in out:
            raise SettingError("config", f"config {where}: key {raw_key!r} given twice")
        if key == "compare" and isinstance(value, str):
            value = [value]
        if key in TRACK_SPECS:
            # The same specs as TrackSettings: a file's "20" is not the number 20.
            try:
                TRACK_SPECS[key].check(repr(raw_key), value)
            except FieldError as exc:
                raise SettingError(key, f"config {where}: {exc}") from None
        out[key] = value
    return out
