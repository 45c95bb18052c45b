"""Monte-Carlo campaigns of fault scenarios, run on Dask.

A :class:`SweepSpec` says which controllers, which fault scenario
(:data:`quadmpc.experiments.faults.FAULT_NAMES`), how many runs per controller and from
which master seed; :func:`expand` turns it into one picklable
:class:`RunSpec` per run. Run ``i`` of every controller gets the same seed
(derived from the master seed and ``i`` with :class:`numpy.random.SeedSequence`),
so the controllers are compared on identical gust storms and mass draws.

:func:`run_sweep` executes the runs on a ``distributed`` cluster (a
``LocalCluster`` it starts and stops itself, or an existing scheduler), or
in-process with ``serial=True``. Each worker builds its own controller and
plant from the RunSpec: ctypes handles do not pickle, and the native kernels
come from the content-hash cache (rebuilt from the hash where absent). Every
finished run is written at once, atomically, to
``out_dir/runs/<controller>-<index>.json``, so an interrupted campaign keeps
its finished runs and a rerun with the same ``out_dir`` resumes: runs whose
record exists are not run again. A run that raises is recorded with status
``"error"`` and the message, never dropped.

:func:`aggregate` summarises the records per controller and
:meth:`SweepResult.write` writes ``sweep.json``, ``sweep.md`` and
``sweep_rmse.png``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, ClassVar, Mapping, Optional, Sequence, Union

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quadmpc.experiments.config import CGMRES_CONTROLLERS, describe_rotorpy, rotorpy_fields, rotorpy_plant_kwargs
from quadmpc.quadrotor.controllers import CONTROLLER_NAMES, FIRST_INTERVALS, ControllerConfig, check_rate, update_period
from quadmpc.engine.description import HORIZON_RANGE
from quadmpc.quadrotor.estimation import estimator_for_plant
from quadmpc.experiments.faults import FAULT_NAMES, fault_scenario, run_scenario
from quadmpc.engine.io import atomic_write_text, strict_json
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.presets import PRESET_NAMES, PRESET_SETS
from quadmpc.quadrotor.plant_factory import PLANT_NAMES, make_plant
from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant
from quadmpc.engine.validation import Flag, Int, OneOf, OrNone, Real, Seq, Spec, check_fields, check_kmax

__all__ = [
    "RECORD_KEYS",
    "RunSpec",
    "SweepResult",
    "SweepSpec",
    "aggregate",
    "expand",
    "plot_rmse_distribution",
    "run_one",
    "run_sweep",
]

PathLike = Union[str, "os.PathLike[str]"]

#: Keys of every run record, in order.
RECORD_KEYS: tuple[str, ...] = (
    "controller", "index", "scenario", "seed", "horizon", "kmax", "duration", "plant", "offset_free",
    "status", "message", "rmse_m", "rmse_after_5s_m", "max_error_m", "fallbacks", "fallback_rate",
    "bound_violations", "degraded", "rotor_saturation_share", "wall_s", "rotorpy_wind",
    "rate", "discretization", "first_interval", "estimator", "estimator_bandwidth", "rotorpy", "mass_scale",
    "preset",
)  # fmt: skip

# Record fields that identify a run (checked when resuming from files).
_IDENTITY_KEYS = ("controller", "index", "scenario", "seed", "horizon", "kmax", "duration", "plant", "offset_free",
                  "rotorpy_wind", "rate", "discretization", "first_interval", "estimator", "estimator_bandwidth",
                  "rotorpy", "preset")

# Largest runs per controller: far above any campaign; keeps file names and
# memory sane if a typo asks for 10**9.
_MAX_RUNS = 1_000_000


# ----------------------------------------------------------------------- helpers
# Field specs (see :mod:`quadmpc.engine.validation`).
_CONTROLLERS = Seq(OneOf(CONTROLLER_NAMES), min_len=1, unique=True)
_SCENARIO = OneOf(FAULT_NAMES)
_SEED = Int(lo=0, hi=2**63 - 1)
_PLANT = OneOf(PLANT_NAMES)
_RATE = OrNone(Real(lo=0.0, lo_open=True, unit="Hz"))
_DISCRETIZATION = OneOf(("euler", "rk4"))
_FIRST_INTERVAL = OneOf(FIRST_INTERVALS)
_BANDWIDTH = Real(lo=0.0, lo_open=True, hi=1e4, unit="rad/s")
_PRESET = OrNone(OneOf(PRESET_NAMES))
# Inner-loop step (s) of each plant: the update rate must divide its rate.
_INNER_DT = {"rigid": RigidBodyPlant.inner_dt, "pointmass": PointMassPlant.inner_dt, "rotorpy": RotorpyPlant.inner_dt}
#: rotorpy options a sweep sets itself: each run's Dryden gust is seeded by the run's seed.
_ROTORPY_PER_RUN = ("rotorpy_seed",)


def _require_rotorpy(owner: str, plant: str) -> None:
    """ValueError naming ``owner.plant`` if the rotorpy plant is asked for and rotorpy is missing."""
    if plant == "rotorpy":
        from quadmpc.quadrotor.plant_factory import require_plant

        try:
            require_plant(plant)
        except ImportError as exc:  # quadmpc.quadrotor.rotorpy.RotorpyMissing
            raise ValueError(f"{owner}.plant: {exc}") from None




def _controller_config(name: str, spec: Any) -> ControllerConfig:
    """The ControllerConfig of controller ``name`` in a sweep (``spec``: a SweepSpec or RunSpec).

    The model is the nominal vehicle. The offset-free options apply to the
    C/GMRES controllers only (ipopt and smc fly without them, at the same
    update rate). The estimator, and a preset's filter and model drag, come
    from the *nominal* plant (:func:`quadmpc.quadrotor.estimation.estimator_for_plant`,
    :func:`quadmpc.quadrotor.presets.preset_config`): the controller is not told a
    run's mass.
    """
    cgmres = name in CGMRES_CONTROLLERS
    rate = spec.rate
    if spec.preset is not None:
        from quadmpc.quadrotor.presets import preset_fields

        rate = preset_fields(spec.preset)["rate"]
    period = ControllerConfig.dt if rate is None else update_period(rate, ControllerConfig.dt)

    def nominal() -> Any:
        kwargs = rotorpy_plant_kwargs(spec.rotorpy) if spec.plant == "rotorpy" else {}
        return make_plant(spec.plant, VehicleParams(), period, **kwargs)

    if spec.preset is not None and cgmres:
        from quadmpc.quadrotor.presets import preset_config

        return preset_config(spec.preset, nominal(), name=name, horizon=spec.horizon, kmax=spec.kmax)
    if spec.preset is not None:
        return ControllerConfig(name=name, horizon=spec.horizon, kmax=spec.kmax, rate=rate)
    kf = estimator_for_plant(nominal(), spec.estimator_bandwidth) if spec.estimator and cgmres else None
    return ControllerConfig(name=name, horizon=spec.horizon, kmax=spec.kmax, rate=rate,
                            discretization=spec.discretization, first_interval=spec.first_interval,
                            offset_free=spec.offset_free and cgmres, estimator=kf)


def _num(value: Any) -> float:
    """A record number (None for NaN) back to float."""
    return float("nan") if value is None else float(value)


# ------------------------------------------------------------------------ specs
@dataclass(frozen=True)
class SweepSpec:
    """A Monte-Carlo campaign.

    Parameters
    ----------
    controllers : tuple of str, default ("improved", "smc")
        Controller names (:data:`quadmpc.quadrotor.controllers.CONTROLLER_NAMES`),
        distinct, at least one. A list is accepted and stored as a tuple.
    scenario : str, default "strong-gust"
        Fault scenario (:data:`quadmpc.experiments.faults.FAULT_NAMES`).
    runs : int, default 10
        Runs per controller, in [1, 1e6].
    seed : int, default 0
        Master seed, ``>= 0``.
    duration : float or None, default None
        Simulated time per run, s, ``> 0``; None = the scenario default
        (:data:`quadmpc.experiments.faults.DEFAULT_DURATION`).
    horizon : int, default 10
        N of the NMPC controllers, in [1, 500] (the engine's range).
    kmax : int, default 5
        GMRES iterations per update, in [1, 3N].
    plant : {"rigid", "pointmass", "rotorpy"}, default "rigid"
    offset_free : bool, default False
        The one-step offset-free estimate (C/GMRES controllers; not with ``estimator``).
    rotorpy_wind : {"none", "constant", "dryden"}, default "none"
        Wind of the rotorpy plant: none, constant ``rotorpy_wind_mean``, or
        rotorpy's Dryden turbulence about it calibrated to
        ``rotorpy_gust_sigma`` (each run's gust seeded by the run's seed);
        "none" for the other plants.
    rate : float or None, default None
        Update rate 1/Δt, Hz, apart from the shooting interval δ = 0.1 s
        (:attr:`quadmpc.quadrotor.controllers.ControllerConfig.rate`); None = 1/δ.
        Valid: not slower than δ (≥ 10 Hz) and dividing the plant's 1 kHz
        inner loop into whole steps. Every controller flies at it.
    discretization : {"euler", "rk4"}, default "euler"
        Prediction model of the NMPC controllers.
    first_interval : {"step", "update"}, default "step"
        First prediction interval δ or the update period
        (:attr:`~quadmpc.quadrotor.controllers.ControllerConfig.first_interval`).
    estimator : bool, default False
        Offset-free prediction through the [p, v, d] Kalman filter of
        :mod:`quadmpc.quadrotor.estimation` that knows the plant's inner-loop lag, drag
        and thrust limit (:func:`~quadmpc.quadrotor.estimation.estimator_for_plant` of
        the nominal plant), for the C/GMRES controllers (ipopt and smc fly
        without it); not with ``offset_free``.
    estimator_bandwidth : float, default 1.5
        ω_d of the filter's disturbance estimate, rad/s, in (0, 0.2/Δt]
        (2 rad/s at 10 Hz, 20 rad/s at 100 Hz).
    rotorpy : mapping or sequence of (key, value) pairs, default none given
        Further options of the rotorpy plant: ``rotorpy_wind_mean`` (m/s,
        default (2, 0, 0)), ``rotorpy_gust_sigma`` (m/s, default (1, 1,
        0.5)), ``rotorpy_vehicle`` and the other ``rotorpy_*`` fields of
        :class:`quadmpc.experiments.config.TrackSettings` with their ranges
        (:func:`quadmpc.experiments.config.rotorpy_fields`), except ``rotorpy_seed`` (per
        run) and ``rotorpy_wind`` (its own field). Stored as (key, value)
        pairs of every option, ``rotorpy_wind`` included.
    preset : str or None, default None
        A named configuration of :mod:`quadmpc.quadrotor.presets` (``"offset-free"``:
        100 Hz, RK4, first interval Δt, retuned Q, the Kalman filter at
        4 rad/s and the plant's linear drag in the model) for the C/GMRES
        controllers, built by :func:`~quadmpc.quadrotor.presets.preset_config` from the
        nominal plant; ipopt and smc fly at the preset's rate without it. It
        sets ``rate``, ``discretization``, ``first_interval`` and the
        estimator itself: those (and ``offset_free``) must keep their defaults.

    Raises
    ------
    ValueError
        Naming the invalid field (``SweepSpec.<field>``), before any work.
    """

    controllers: tuple = ("improved", "smc")
    scenario: str = "strong-gust"
    runs: int = 10
    seed: int = 0
    duration: Optional[float] = None
    horizon: int = 10
    kmax: int = 5
    plant: str = "rigid"
    offset_free: bool = False
    rotorpy_wind: str = "none"
    rate: Optional[float] = None
    discretization: str = "euler"
    first_interval: str = "step"
    estimator: bool = False
    estimator_bandwidth: float = 1.5
    rotorpy: Any = ()
    preset: Optional[str] = None

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`); kmax is also bounded by 3N.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "controllers": _CONTROLLERS,
        "scenario": _SCENARIO,
        "runs": Int(lo=1, hi=_MAX_RUNS),
        "seed": _SEED,
        "duration": OrNone(Real(lo=0.0, lo_open=True, unit="s")),
        "horizon": Int(lo=HORIZON_RANGE[0], hi=HORIZON_RANGE[1]),
        "kmax": Int(lo=1),
        "plant": _PLANT,
        "offset_free": Flag(),
        "rate": _RATE,
        "discretization": _DISCRETIZATION,
        "first_interval": _FIRST_INTERVAL,
        "estimator": Flag(),
        "estimator_bandwidth": _BANDWIDTH,
        "preset": _PRESET,
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        check_kmax("SweepSpec.kmax", self.kmax, 3 * self.horizon)
        _check_run_options("SweepSpec", self)
        for flag in ("estimator", "offset_free", "preset"):
            if getattr(self, flag) not in (False, None) and not any(c in CGMRES_CONTROLLERS for c in self.controllers):
                raise ValueError(f"SweepSpec.{flag} applies to the C/GMRES controllers "
                                 f"({', '.join(CGMRES_CONTROLLERS)}); none of {list(self.controllers)} is one")
        _require_rotorpy("SweepSpec", self.plant)
        # Every controller's configuration now (rate against δ, the filter's
        # bandwidth against the update period, ...), before any run.
        for name in self.controllers:
            try:
                _controller_config(name, self)
            except ValueError as exc:
                text = str(exc)
                field = ("estimator_bandwidth" if "bandwidth" in text else "rate" if text.startswith("rate")
                         else "controllers")
                raise ValueError(f"SweepSpec.{field}: controller {name}: {text.splitlines()[0]}") from None

    @property
    def update_period(self) -> float:
        """The update period Δt of every run, s: 1/rate, or δ = 0.1 s."""
        if self.preset is not None:
            from quadmpc.quadrotor.presets import preset_fields

            return 1.0 / preset_fields(self.preset)["rate"]
        return ControllerConfig.dt if self.rate is None else 1.0 / self.rate

    def to_dict(self) -> dict:
        """JSON-serialisable copy of the fields."""
        d = asdict(self)
        d["controllers"] = list(self.controllers)
        d["rotorpy"] = dict(self.rotorpy)
        return d


def _check_run_options(owner: str, spec: Any) -> None:
    """The cross-field rules shared by SweepSpec and RunSpec (ValueError naming ``owner.<field>``).

    Normalises ``spec.rotorpy`` to the full tuple of (key, value) pairs, with
    ``rotorpy_wind`` taken from its own field.
    """
    given = dict(spec.rotorpy.items() if isinstance(spec.rotorpy, Mapping) else (spec.rotorpy or ()))
    if given.get("rotorpy_wind", spec.rotorpy_wind) != spec.rotorpy_wind:
        raise ValueError(f"{owner}.rotorpy: rotorpy_wind {given['rotorpy_wind']!r} differs from "
                         f"{owner}.rotorpy_wind {spec.rotorpy_wind!r}")
    given["rotorpy_wind"] = spec.rotorpy_wind
    object.__setattr__(spec, "rotorpy", rotorpy_fields(owner, spec.plant, given, fixed=_ROTORPY_PER_RUN))
    if spec.rate is not None:
        try:
            update_period(spec.rate, ControllerConfig.dt)
            check_rate(spec.rate, _INNER_DT.get(spec.plant, RigidBodyPlant.inner_dt))
        except ValueError as exc:
            raise ValueError(f"{owner}.rate: {str(exc).splitlines()[0]}") from None
    if spec.preset is not None:
        for key, default in PRESET_SETS.items():
            if getattr(spec, key) != default:
                raise ValueError(f"{owner}.{key}: the preset {spec.preset!r} sets it itself (leave it at "
                                 f"{default!r}), got {getattr(spec, key)!r}")
    if spec.estimator and spec.offset_free:
        raise ValueError(f"{owner}.estimator: estimator and offset_free are two estimators of the same bias: "
                         "choose one")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: everything a worker needs, picklable.

    Parameters
    ----------
    controller : str
        Controller name.
    index : int
        Run index within its controller, ``>= 0`` (names the record file).
    scenario : str
        Fault scenario name.
    seed : int
        Seed of the scenario's random parts (and of the rotorpy Dryden gust), ``>= 0``.
    horizon, kmax : int
        N and GMRES iterations.
    duration : float or None
        Simulated time, s (None = scenario default).
    plant : {"rigid", "pointmass", "rotorpy"}
    offset_free : bool
        Offset-free prediction for the C/GMRES controllers (ipopt and smc ignore it).
    rotorpy_wind : {"none", "constant", "dryden"}
        Wind of the rotorpy plant (see :class:`SweepSpec`).
    rate, discretization, first_interval, estimator, estimator_bandwidth, rotorpy, preset
        As in :class:`SweepSpec` (same defaults and ranges).
    """

    controller: str
    index: int
    scenario: str
    seed: int
    horizon: int
    kmax: int
    duration: Optional[float]
    plant: str
    offset_free: bool = False
    rotorpy_wind: str = "none"
    rate: Optional[float] = None
    discretization: str = "euler"
    first_interval: str = "step"
    estimator: bool = False
    estimator_bandwidth: float = 1.5
    rotorpy: Any = ()
    preset: Optional[str] = None

    #: Valid values of the checked fields (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "controller": OneOf(CONTROLLER_NAMES),
        "scenario": _SCENARIO,
        "plant": _PLANT,
        "index": Int(lo=0, hi=_MAX_RUNS),
        "seed": _SEED,
        "rate": _RATE,
        "discretization": _DISCRETIZATION,
        "first_interval": _FIRST_INTERVAL,
        "estimator": Flag(),
        "estimator_bandwidth": _BANDWIDTH,
        "preset": _PRESET,
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        _check_run_options("RunSpec", self)

    @property
    def file_name(self) -> str:
        """Name of the record file, ``<controller>-<index>.json``."""
        return f"{self.controller}-{self.index}.json"

    def controller_config(self) -> ControllerConfig:
        """The :class:`ControllerConfig` of this run (default reference, nominal vehicle)."""
        return _controller_config(self.controller, self)

    def identity(self) -> dict:
        """The fields that identify the run, as stored in its record."""
        return {"controller": self.controller, "index": self.index, "scenario": self.scenario, "seed": self.seed,
                "horizon": self.horizon, "kmax": self.kmax, "duration": self.duration, "plant": self.plant,
                "offset_free": self.offset_free, "rotorpy_wind": self.rotorpy_wind, "rate": self.rate,
                "discretization": self.discretization, "first_interval": self.first_interval,
                "estimator": self.estimator, "estimator_bandwidth": self.estimator_bandwidth,
                "rotorpy": {k: list(v) if isinstance(v, tuple) else v for k, v in self.rotorpy},
                "preset": self.preset}

    def plant_kwargs(self) -> dict:
        """The rotorpy keyword arguments of :func:`~quadmpc.quadrotor.plant_factory.make_plant` for this run (gust seeded by
        :attr:`seed`); empty for the other plants."""
        if self.plant != "rotorpy":
            return {}
        return rotorpy_plant_kwargs(self.rotorpy, seed=self.seed)

    def wind_spec(self) -> Any:
        """The rotorpy plant's :class:`~quadmpc.quadrotor.rotorpy.wind.WindSpec` of this run (None for other plants)."""
        return self.plant_kwargs().get("rotorpy_wind")


def run_seed(master_seed: int, index: int) -> int:
    """Seed of run ``index``: ``SeedSequence(master_seed, spawn_key=(index,))``, 32 bits.

    The same as ``SeedSequence(master_seed).spawn(n)[index]``, computed
    directly so that a run's seed does not depend on how many runs there are.
    """
    seq = np.random.SeedSequence(int(master_seed), spawn_key=(int(index),))
    return int(seq.generate_state(1, dtype=np.uint32)[0])


def expand(spec: SweepSpec) -> list[RunSpec]:
    """The runs of ``spec``: for each controller (in order), runs 0..runs−1.

    Run ``i`` has the seed :func:`run_seed` ``(spec.seed, i)`` for every
    controller (paired comparison).
    """
    if not isinstance(spec, SweepSpec):
        raise ValueError(f"spec must be a SweepSpec, got {type(spec).__name__}")
    seeds = [run_seed(spec.seed, i) for i in range(spec.runs)]
    return [
        RunSpec(controller=c, index=i, scenario=spec.scenario, seed=seeds[i], horizon=spec.horizon,
                kmax=spec.kmax, duration=spec.duration, plant=spec.plant, offset_free=spec.offset_free,
                rotorpy_wind=spec.rotorpy_wind, rate=spec.rate, discretization=spec.discretization,
                first_interval=spec.first_interval, estimator=spec.estimator,
                estimator_bandwidth=spec.estimator_bandwidth, rotorpy=spec.rotorpy, preset=spec.preset)
        for c in spec.controllers
        for i in range(spec.runs)
    ]


# ------------------------------------------------------------------------ a run
def _error_record(run: RunSpec, message: str, wall_s: float) -> dict:
    record = dict(run.identity())
    record.update(status="error", message=message, rmse_m=None, rmse_after_5s_m=None, max_error_m=None,
                  fallbacks=None, fallback_rate=None, bound_violations=None,
                  degraded=None, rotor_saturation_share=None, wall_s=wall_s, mass_scale=None)
    return strict_json({k: record[k] for k in RECORD_KEYS})


def run_one(run: RunSpec, build_dir: Optional[PathLike] = None) -> dict:
    """Build and run one scenario; return its JSON-serialisable record.

    Parameters
    ----------
    run : RunSpec
    build_dir : path, optional
        Native kernel cache; default :func:`quadmpc.engine.native.default_build_dir`
        (``$QUADMPC_BUILD_DIR`` where set).

    Returns
    -------
    dict
        Keys :data:`RECORD_KEYS`: the run identity, ``status`` (an
        :class:`~quadmpc.quadrotor.results.ExitStatus` value, or ``"error"`` if the run
        raised), ``message``, ``rmse_m``, ``rmse_after_5s_m``,
        ``max_error_m`` (m), ``fallbacks``, ``fallback_rate``,
        ``bound_violations``, ``degraded`` and ``rotor_saturation_share``
        (:func:`~quadmpc.quadrotor.results.compute_metrics`) and ``wall_s`` (wall time of the whole call,
        including building the controller, s). Non-finite numbers are None.

    Raises
    ------
    KeyboardInterrupt
        If the run was interrupted (no record: a resumed sweep reruns it).
    """
    t0 = time.perf_counter()
    try:
        from quadmpc.quadrotor.results import ExitStatus, compute_metrics

        scenario = fault_scenario(run.scenario, seed=run.seed, duration=run.duration)
        result = run_scenario(scenario, run.controller_config(), plant=run.plant, build_dir=build_dir,
                              plant_kwargs=run.plant_kwargs())
        if result.status is ExitStatus.INTERRUPTED:
            # The simulator turns Ctrl-C into a status; for a sweep it must
            # stop the campaign and leave no record, so a resume reruns it.
            raise KeyboardInterrupt(result.message)
        metrics = compute_metrics(result)
        record = dict(run.identity())
        record.update(
            status=result.status.value,
            message=result.message,
            rmse_m=metrics["rmse_m"],
            rmse_after_5s_m=metrics["rmse_after_5s_m"],
            max_error_m=metrics["max_error_m"],
            fallbacks=metrics["fallbacks"],
            fallback_rate=metrics["fallback_rate"],
            bound_violations=metrics["bound_violations"],
            degraded=metrics["degraded"],
            rotor_saturation_share=metrics["rotor_saturation_share"],
            wall_s=time.perf_counter() - t0,
            mass_scale=scenario.mass_scale,
        )
        return strict_json({k: record[k] for k in RECORD_KEYS})
    except Exception as exc:  # noqa: BLE001 - a failed run is data, never dropped
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return _error_record(run, tb, time.perf_counter() - t0)


def prebuild(spec: SweepSpec, build_dir: Optional[PathLike] = None) -> None:
    """Build (or find in the cache) the kernels the sweep's runs share.

    Done once in the driver before a local cluster starts, so that the
    workers load the libraries instead of compiling the same kernel in
    parallel. Plants with per-run parameters (``mass-mismatch``) are left to
    the workers.
    """
    from quadmpc.quadrotor.controllers import make_controller

    scenario = fault_scenario(spec.scenario, seed=0, duration=spec.duration)
    firsts = {run.controller: run for run in expand(dataclasses.replace(spec, runs=1))}
    for run in firsts.values():
        make_controller(run.controller_config(), build_dir=build_dir)
    if spec.scenario != "mass-mismatch":
        params = VehicleParams().scaled(scenario.mass_scale, scenario.inertia_scale)
        run = next(iter(firsts.values()))
        make_plant(spec.plant, params, spec.update_period, **run.plant_kwargs()).compile(build_dir=build_dir)


# ---------------------------------------------------------------- aggregation
def aggregate(records: Sequence[Mapping[str, Any]]) -> dict:
    """Per-controller summary of run records.

    Parameters
    ----------
    records : sequence of dict
        Records of :func:`run_one` (any order).

    Returns
    -------
    dict
        ``{"controllers": {name: summary}, "runs": int, "wall_s": float}``
        with, per controller (in order of first appearance):

        ``runs``, ``successes``, ``success_rate``
            A success is ``status == "ok"``, no bound violation and not
            ``degraded`` (the error stays above the threshold of
            :func:`~quadmpc.quadrotor.results.compute_metrics` after settling). A
            non-finite input is no criterion: it never reaches the plant
            (:func:`quadmpc.quadrotor.sim.simulate` ends the run with
            ``controller_error`` before applying it, already not ``ok``).
        ``degraded``
            Number of runs flagged degraded.
        ``rmse_after_5s_m``
            ``{"median", "p90", "worst"}`` (m) over the runs with a finite
            value (``numpy.percentile``, linear; worst = max); None if none.
        ``rmse_m_median`` (m), ``fallback_rate_mean``
            Over the runs with a finite value.
        ``failures``
            ``[{"index", "seed", "status", "degraded", "message"}]`` of the runs that are
            not successes.
        ``wall_s``
            Sum of the runs' wall times, s.

        The top-level ``wall_s`` is the sum over all runs (compute time,
        not the elapsed time of the sweep).
    """
    by_controller: dict[str, list[Mapping[str, Any]]] = {}
    for rec in records:
        by_controller.setdefault(str(rec["controller"]), []).append(rec)
    out: dict[str, Any] = {}
    for name, recs in by_controller.items():
        recs = sorted(recs, key=lambda r: int(r["index"]))
        success = [
            r["status"] == "ok" and r.get("bound_violations") == 0 and not r.get("degraded", False)
            for r in recs
        ]
        late = np.array([_num(r.get("rmse_after_5s_m")) for r in recs])
        late = late[np.isfinite(late)]
        whole = np.array([_num(r.get("rmse_m")) for r in recs])
        whole = whole[np.isfinite(whole)]
        fb = np.array([_num(r.get("fallback_rate")) for r in recs])
        fb = fb[np.isfinite(fb)]
        out[name] = {
            "runs": len(recs),
            "successes": int(sum(success)),
            "degraded": int(sum(bool(r.get("degraded")) for r in recs)),
            "success_rate": sum(success) / len(recs),
            "rmse_after_5s_m": {
                "median": float(np.median(late)) if late.size else None,
                "p90": float(np.percentile(late, 90)) if late.size else None,
                "worst": float(np.max(late)) if late.size else None,
            },
            "rmse_m_median": float(np.median(whole)) if whole.size else None,
            "fallback_rate_mean": float(np.mean(fb)) if fb.size else None,
            "failures": [
                {"index": int(r["index"]), "seed": int(r["seed"]), "status": r["status"],
                 "degraded": bool(r.get("degraded")),
                 "message": r["message"] or ("degraded: no longer tracks" if r.get("degraded") else "")}
                for r, ok in zip(recs, success) if not ok
            ],
            "wall_s": float(sum(_num(r.get("wall_s")) for r in recs if r.get("wall_s") is not None)),
        }
    return {
        "controllers": out,
        "runs": len(records),
        "wall_s": float(sum(c["wall_s"] for c in out.values())),
    }


# --------------------------------------------------------------------- results
def _new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, layout="constrained")
    # An explicit Agg canvas: rendering never depends on the pyplot backend.
    FigureCanvasAgg(fig)
    return fig


def plot_rmse_distribution(records: Union["SweepResult", Sequence[Mapping[str, Any]]], *,
                           title: Optional[str] = None) -> Figure:
    """Box plot of the position RMSE after 5 s per controller, runs overlaid.

    Parameters
    ----------
    records : SweepResult or sequence of run records
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        One box per controller (mm; log scale when the values are > 0 and
        span more than a decade), the
        individual runs as points; runs without a finite value are counted
        in the tick label.
    """
    recs = records.records if isinstance(records, SweepResult) else list(records)
    names: list[str] = []
    for r in recs:
        if r["controller"] not in names:
            names.append(r["controller"])
    fig = _new_figure((1.8 + 1.4 * max(len(names), 1), 4.0))
    ax = fig.subplots()
    data, labels = [], []
    for name in names:
        vals = np.array([_num(r.get("rmse_after_5s_m")) for r in recs if r["controller"] == name]) * 1e3
        finite = vals[np.isfinite(vals)]
        missing = vals.size - finite.size
        data.append(finite)
        labels.append(f"{name}\n(n={finite.size}" + (f", {missing} n/a)" if missing else ")"))
    positions = np.arange(1, len(names) + 1)
    nonempty = [i for i, d in enumerate(data) if d.size]
    if nonempty:
        ax.boxplot([data[i] for i in nonempty], positions=positions[nonempty], widths=0.5, showfliers=False)
        # Deterministic jitter: the figure is the same for the same records.
        rng = np.random.default_rng(0)
        for i in nonempty:
            ax.scatter(positions[i] + rng.uniform(-0.12, 0.12, data[i].size), data[i], s=12, alpha=0.6,
                       color=f"C{i % 10}", zorder=3)
        values = np.concatenate([data[i] for i in nonempty])
        # Log scale only where the values span more than a decade (a
        # linear axis reads better for tight distributions).
        if np.all(values > 0) and values.max() > 10.0 * values.min():
            ax.set_yscale("log")
    ax.set_xticks(positions, labels)
    ax.set_xlim(0.4, len(names) + 0.6)
    ax.set_ylabel("position RMSE after 5 s [mm]")
    ax.grid(True, axis="y", alpha=0.3)
    if title:
        ax.set_title(title)
    return fig


def _mm(value: Any) -> str:
    return "n/a" if value is None else f"{1e3 * float(value):.3f}"


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Outcome of :func:`run_sweep`.

    Parameters
    ----------
    spec : SweepSpec
    records : tuple of dict
        One record per run, ordered as :func:`expand`.
    aggregate : dict
        :func:`aggregate` of the records.
    wall_s : float
        Elapsed wall time of the sweep (including cluster start-up), s.
    resumed : int
        Runs whose record was read from ``out_dir`` instead of being run.
    """

    spec: SweepSpec
    records: tuple
    aggregate: dict
    wall_s: float
    resumed: int = 0

    def to_dict(self) -> dict:
        """JSON-serialisable content of ``sweep.json``."""
        return strict_json({"spec": self.spec.to_dict(), "wall_s": self.wall_s, "resumed": self.resumed,
                        "aggregate": self.aggregate, "records": list(self.records)})

    def markdown(self) -> str:
        """The per-controller summary as a Markdown table."""
        from quadmpc.quadrotor.results.metrics import DEFAULT_DEGRADED_THRESHOLD_M

        s = self.spec
        plant = f"Plant `{s.plant}`" + (f" ({describe_rotorpy(s.rotorpy, seed='per run')})"
                                        if s.plant == "rotorpy" else "")
        timing = ", ".join(
            [f"updates at {1.0 / s.update_period:g} Hz"]
            + ([f"preset {s.preset} for the C/GMRES controllers"] if s.preset is not None
               else [f"{s.discretization} prediction"])
            + (["first interval = update period"] if s.first_interval == "update" else [])
            + (["offset-free"] if s.offset_free else [])
            + ([f"Kalman estimator at {s.estimator_bandwidth:g} rad/s (C/GMRES controllers)"] if s.estimator else [])
        )
        lines = [
            f"# Sweep: {s.scenario}, {s.runs} runs per controller",
            "",
            f"{plant}, N = {s.horizon}, kmax = {s.kmax}, {timing}, duration "
            f"{'default' if s.duration is None else f'{s.duration:g} s'}, master seed {s.seed}; "
            f"wall time {self.wall_s:.1f} s ({self.resumed} runs resumed from files).",
            "",
            "A success is status ok, no bound violation and not degraded "
            f"(median error after 5 s above {DEFAULT_DEGRADED_THRESHOLD_M:g} m).",
            "",
            "| controller | runs | successes | success rate | degraded | RMSE after 5 s median [mm] | p90 [mm] "
            "| worst [mm] | mean fallback rate | failures |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
        ]
        for name, a in self.aggregate["controllers"].items():
            fails = ", ".join(f"#{f['index']} {'degraded' if f.get('degraded') else f['status']}"
                              for f in a["failures"][:5])
            if len(a["failures"]) > 5:
                fails += f", … ({len(a['failures'])} in all)"
            fb = a["fallback_rate_mean"]
            r = a["rmse_after_5s_m"]
            lines.append(
                f"| {name} | {a['runs']} | {a['successes']} | {a['success_rate']:.2f} | {a.get('degraded', 0)} "
                f"| {_mm(r['median'])} "
                f"| {_mm(r['p90'])} | {_mm(r['worst'])} | {'n/a' if fb is None else f'{fb:.3f}'} "
                f"| {fails or '—'} |"
            )
        return "\n".join(lines) + "\n"

    def write(self, out_dir: PathLike) -> dict:
        """Write ``sweep.json`` (atomic), ``sweep.md`` and ``sweep_rmse.png`` into ``out_dir``.

        Returns
        -------
        dict
            ``{"json", "markdown", "plot"}`` paths.
        """
        from quadmpc.experiments.plotting import save_figure

        out = Path(out_dir)
        paths = {
            "json": atomic_write_text(out / "sweep.json",
                                      json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n"),
            "markdown": atomic_write_text(out / "sweep.md", self.markdown()),
        }
        fig = plot_rmse_distribution(self, title=f"{self.spec.scenario}: {self.spec.runs} runs per controller")
        paths["plot"] = save_figure(fig, out / "sweep_rmse.png")
        return paths


# --------------------------------------------------------------------- the sweep
def _load_existing(path: Path, run: RunSpec) -> Optional[dict]:
    """The record at ``path`` if it exists and is readable; ValueError if it is another run's."""
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        # Writes are atomic, so this is a foreign or damaged file: run again.
        return None
    if not isinstance(record, dict) or any(k not in record for k in RECORD_KEYS):
        return None
    expected = strict_json(run.identity())
    got = {k: record[k] for k in _IDENTITY_KEYS}
    if got != expected:
        raise ValueError(
            f"out_dir holds a record of a different sweep at {path}: {got} (expected {expected}); "
            "use another out_dir"
        )
    return record


def _write_record(runs_dir: Path, run: RunSpec, record: dict) -> None:
    atomic_write_text(runs_dir / run.file_name, json.dumps(record, indent=1, allow_nan=False) + "\n")


def run_sweep(
    spec: SweepSpec,
    out_dir: PathLike,
    scheduler: Optional[str] = None,
    workers: Optional[int] = None,
    progress: Optional[Callable[[int, int, dict], None]] = None,
    *,
    serial: bool = False,
    build_dir: Optional[PathLike] = None,
    timeout: Optional[float] = None,
    write: bool = True,
) -> SweepResult:
    """Run a campaign, writing every run's record as it completes.

    Parameters
    ----------
    spec : SweepSpec
    out_dir : path
        Output directory; records go to ``out_dir/runs/<controller>-<index>.json``.
        Existing records of the same runs are reused (resume); a record of a
        different run under the same name is a ValueError.
    scheduler : str, optional
        Address of a running Dask scheduler (``"tcp://HOST:PORT"``). None:
        start a ``distributed.LocalCluster`` of ``workers`` single-threaded
        worker processes and stop it at the end.
    workers : int, optional
        Local worker processes, >= 1; default ``os.cpu_count()``. Ignored with
        ``scheduler`` or ``serial``.
    progress : callable, optional
        ``progress(done, total, record)`` after each finished (or resumed) run.
    serial : bool, default False
        Run in this process, one run after the other, without Dask.
    build_dir : path, optional
        Native kernel cache; default :func:`quadmpc.engine.native.default_build_dir`.
        Local workers get it as ``$QUADMPC_BUILD_DIR``; workers of an
        external scheduler use their own environment's cache.
    timeout : float, optional
        Seconds to wait for the runs on the cluster (``as_completed``
        timeout); None waits indefinitely.
    write : bool, default True
        Also write ``sweep.json``, ``sweep.md`` and the plot (:meth:`SweepResult.write`).

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        Bad arguments, or ``out_dir`` holding another sweep's records.
    TimeoutError
        If ``timeout`` expires (the records finished so far are on disk).
    """
    from quadmpc.engine import native

    if not isinstance(spec, SweepSpec):
        raise ValueError(f"spec must be a SweepSpec, got {type(spec).__name__}")
    if workers is not None:
        workers = Int(lo=1, hi=4096).check("workers", workers)
    if scheduler is not None and not isinstance(scheduler, str):
        raise ValueError(f"scheduler must be an address string such as 'tcp://HOST:PORT', got {scheduler!r}")
    if timeout is not None and not (isinstance(timeout, (int, float)) and not isinstance(timeout, bool)
                                    and timeout > 0):
        raise ValueError(f"timeout must be a number > 0 s or None, got {timeout!r}")
    t_start = time.perf_counter()
    out = Path(out_dir)
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    build = Path(build_dir) if build_dir is not None else native.default_build_dir()
    build = build.expanduser().resolve()

    runs = expand(spec)
    total = len(runs)
    done: dict[int, dict] = {}
    for i, run in enumerate(runs):
        record = _load_existing(runs_dir / run.file_name, run)
        if record is not None:
            done[i] = record
    resumed = len(done)
    if progress is not None:
        for count, i in enumerate(sorted(done), start=1):
            progress(count, total, done[i])
    todo = [i for i in range(total) if i not in done]

    def finish(i: int, record: dict) -> None:
        _write_record(runs_dir, runs[i], record)
        done[i] = record
        if progress is not None:
            progress(len(done), total, record)

    if todo and serial:
        for i in todo:
            finish(i, run_one(runs[i], build_dir=build))
    elif todo:
        _run_on_dask(runs, todo, finish, scheduler, workers, spec, build, timeout)

    records = tuple(done[i] for i in range(total))
    result = SweepResult(spec=spec, records=records, aggregate=aggregate(records),
                         wall_s=time.perf_counter() - t_start, resumed=resumed)
    if write:
        result.write(out)
    return result


def _run_on_dask(runs: list[RunSpec], todo: list[int], finish: Callable[[int, dict], None],
                 scheduler: Optional[str], workers: Optional[int], spec: SweepSpec, build: Path,
                 timeout: Optional[float]) -> None:
    """Submit ``runs[todo]`` to a cluster and hand each record to ``finish`` as it completes."""
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    client = None
    try:
        if scheduler is None:
            # Compile shared kernels once here rather than in every worker at once.
            prebuild(spec, build_dir=build)
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                # No dashboard; its HTTP server (health, metrics) on a free
                # port, so that concurrent clusters never collide on 8787.
                dashboard_address=None,
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                # Workers inherit this environment: the same kernel cache as
                # the driver, and single-threaded BLAS (one run per process).
                env={"QUADMPC_BUILD_DIR": str(build), "OMP_NUM_THREADS": "1",
                     "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"},
            )
            client = Client(cluster)
            build_arg: Optional[str] = str(build)
        else:
            client = Client(scheduler)
            # A remote worker resolves its own cache ($QUADMPC_BUILD_DIR there).
            build_arg = None
        # pure=False: a rerun is a new computation, never a cached key.
        futures = client.map(run_one, [runs[i] for i in todo], build_dir=build_arg, pure=False)
        index_of = {f.key: i for f, i in zip(futures, todo)}
        for future in as_completed(futures, timeout=timeout):
            i = index_of[future.key]
            try:
                record = future.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: record it, never drop the run
                record = _error_record(runs[i], f"{type(exc).__name__}: {exc}", math.nan)
            finish(i, record)
            # Release the finished task's result on the cluster.
            future.release()
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
