"""What a Monte-Carlo sweep flies: :class:`SweepSpec` (the campaign), :class:`RunSpec` (one run), :func:`expand`.

Both hold the flight's :class:`~quadmpc.experiments.scenario.Scenario`
(plant, N, k_max, rates, offset-free options or preset, rotorpy options) and
build their controllers with :func:`~quadmpc.experiments.scenario.controller_config`,
as ``track`` does: from the *nominal* plant, whatever vehicle a run flies.
Run ``i`` of every controller gets the same seed (:func:`run_seed`), so the
controllers are compared on identical gust storms and mass draws.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, ClassVar, Mapping

import numpy as np

from quadmpc.engine.validation import FieldError, InstanceOf, Int, OneOf, Seq, Spec, check_fields, check_kmax
from quadmpc.experiments.names import FAULT_NAMES
from quadmpc.experiments.rotorpy_options import ROTORPY_DEFAULTS
from quadmpc.experiments.scenario import CGMRES_CONTROLLERS, Scenario, controller_config
from quadmpc.quadrotor.names import CONTROLLER_NAMES

if TYPE_CHECKING:
    from quadmpc.quadrotor.controllers import ControllerConfig

__all__ = ["RunSpec", "SweepSpec", "expand", "run_seed"]

# Largest runs per controller: far above any campaign; keeps file names and
# memory sane if a typo asks for 10**9.
_MAX_RUNS = 1_000_000
_SCENARIO = OneOf(FAULT_NAMES)
_SEED = Int(lo=0, hi=2**63 - 1)
#: rotorpy options a sweep sets itself: each run's Dryden gust is seeded by the run's seed.
_ROTORPY_PER_RUN = ("rotorpy_seed",)


def _check_flight(owner: str, flight: Any) -> None:
    """The rules of a sweep's scenario (ValueError naming ``owner.flight.<field>``).

    A run's record identifies it without δ (every sweep flies the
    configuration's δ = 0.1 s) and seeds the rotorpy gust itself.
    """
    InstanceOf(Scenario).check(f"{owner}.flight", flight)
    dt = Scenario.defaults("dt")["dt"]  # the configuration's δ (ControllerConfig.dt), without loading the solvers
    if flight.dt != dt:
        raise FieldError(f"{owner}.flight.dt", f"{owner}.flight.dt: a sweep flies the shooting interval "
                                               f"δ = {dt:g} s, got {flight.dt!r}")
    for key in _ROTORPY_PER_RUN:
        if flight.rotorpy_option(key) != ROTORPY_DEFAULTS[key]:
            raise FieldError(f"{owner}.flight.{key}", f"{owner}.flight.{key} is set by {owner} itself (each run's "
                                                      f"seed), got {flight.rotorpy_option(key)!r}")


@dataclass(frozen=True)
class SweepSpec:
    """A Monte-Carlo campaign.

    Parameters
    ----------
    controllers : tuple of str, default ("improved", "smc")
        Controller names (:data:`quadmpc.quadrotor.names.CONTROLLER_NAMES`),
        distinct, at least one. A list is accepted and stored as a tuple.
    scenario : str, default "strong-gust"
        Fault scenario (:data:`quadmpc.experiments.names.FAULT_NAMES`).
    runs : int, default 10
        Runs per controller, in [1, 1e6].
    seed : int, default 0
        Master seed, ``>= 0``.
    flight : Scenario, default all defaults
        Plant, N, k_max (here in [1, 3N]), duration (at least one update
        period; None = the fault scenario's, :data:`quadmpc.experiments.faults.DEFAULT_DURATION`),
        update rate (every controller flies at it), prediction model,
        offset-free options or preset (for the C/GMRES controllers: at least
        one must fly; ipopt and smc fly without them) and rotorpy options
        (:class:`~quadmpc.experiments.scenario.Scenario`). The shooting
        interval keeps δ = 0.1 s, and ``rotorpy_seed`` its default: each run's
        Dryden gust is seeded by the run's seed.

    Raises
    ------
    ValueError
        Naming the invalid field (``SweepSpec.<field>``, ``SweepSpec.flight.<field>``), before any work;
        :meth:`check_controllers` builds the controllers' configurations.
    """

    controllers: tuple = ("improved", "smc")
    scenario: str = "strong-gust"
    runs: int = 10
    seed: int = 0
    flight: Scenario = dataclasses.field(default_factory=Scenario)

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`); the flight's k_max is also bounded by 3N.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "controllers": Seq(OneOf(CONTROLLER_NAMES), min_len=1, unique=True),
        "scenario": _SCENARIO,
        "runs": Int(lo=1, hi=_MAX_RUNS),
        "seed": _SEED,
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        _check_flight("SweepSpec", self.flight)
        flight = self.flight
        check_kmax("SweepSpec.flight.kmax", flight.kmax, 3 * flight.horizon)
        if flight.duration is not None and flight.duration < flight.update_period - 1e-12:
            # As track: a flight shorter than one update period has no update to judge.
            raise FieldError("SweepSpec.flight.duration", f"SweepSpec.flight.duration must be at least one control "
                             f"period {flight.update_period:g} s, got {flight.duration:g}")
        for flag in ("estimator", "offset_free", "preset"):
            if getattr(flight, flag) not in (False, None) and not any(c in CGMRES_CONTROLLERS for c in self.controllers):
                raise ValueError(f"SweepSpec.flight.{flag} applies to the C/GMRES controllers "
                                 f"({', '.join(CGMRES_CONTROLLERS)}); none of {list(self.controllers)} is one")

    def check_controllers(self) -> None:
        """Build every controller's configuration, before any run (:func:`expand` calls it).

        Apart from the constructor's checks, which need nothing numerical (so
        that a refused option stays fast): this one builds the controllers'
        settings and loads CasADi and scipy.

        Raises
        ------
        ValueError
            Naming ``SweepSpec.controllers``, ``SweepSpec.flight.rate`` or
            ``SweepSpec.flight.estimator_bandwidth``.
        """
        flight = self.flight
        for name in self.controllers:
            try:
                controller_config(flight, name)
            except ValueError as exc:
                text = str(exc)
                field = ("flight.estimator_bandwidth" if "bandwidth" in text else "flight.rate"
                         if text.startswith("rate") else "controllers")
                raise ValueError(f"SweepSpec.{field}: controller {name}: {text.splitlines()[0]}") from None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SweepSpec":
        """The spec of a :meth:`to_dict` document (``sweep.json``'s ``spec``): its inverse.

        Raises
        ------
        ValueError
            As the constructor; ``rotorpy_wind`` differing from the ``rotorpy`` mapping's.
        """
        flight = dict(data)
        own = {key: flight.pop(key) for key in ("controllers", "scenario", "runs", "seed") if key in flight}
        rotorpy = dict(flight.pop("rotorpy", None) or {})
        if "rotorpy_wind" in flight:
            wind = flight.pop("rotorpy_wind")
            if rotorpy.setdefault("rotorpy_wind", wind) != wind:
                raise FieldError("SweepSpec.rotorpy", f"SweepSpec.rotorpy: rotorpy_wind {rotorpy['rotorpy_wind']!r} "
                                                      f"differs from rotorpy_wind {wind!r}")
        return cls(**own, flight=Scenario(**flight, rotorpy=rotorpy))

    @property
    def update_period(self) -> float:
        """The update period Δt of every run, s: 1/rate (the preset's), or δ = 0.1 s."""
        return self.flight.update_period

    def to_dict(self) -> dict:
        """JSON-serialisable copy of the settings (the flight's fields among them, as in the records)."""
        flight = self.flight
        return {"controllers": list(self.controllers), "scenario": self.scenario, "runs": self.runs,
                "seed": self.seed, "duration": flight.duration, "horizon": flight.horizon, "kmax": flight.kmax, "plant": flight.plant,
                "offset_free": flight.offset_free, "rotorpy_wind": flight.rotorpy_option("rotorpy_wind"), "rate": flight.rate,
                "discretization": flight.discretization, "first_interval": flight.first_interval, "estimator": flight.estimator,
                "estimator_bandwidth": flight.estimator_bandwidth, "rotorpy": dict(flight.rotorpy), "preset": flight.preset}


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
    flight : Scenario
        As in :class:`SweepSpec` (same rules).
    """

    controller: str
    index: int
    scenario: str
    seed: int
    flight: Scenario = dataclasses.field(default_factory=Scenario)

    #: Valid values of the checked fields (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "controller": OneOf(CONTROLLER_NAMES),
        "scenario": _SCENARIO,
        "index": Int(lo=0, hi=_MAX_RUNS),
        "seed": _SEED,
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        _check_flight("RunSpec", self.flight)

    @property
    def file_name(self) -> str:
        """Name of the record file, ``<controller>-<index>.json``."""
        return f"{self.controller}-{self.index}.json"

    def controller_config(self) -> ControllerConfig:
        """The :class:`ControllerConfig` of this run (default reference, nominal vehicle):
        :func:`~quadmpc.experiments.scenario.controller_config`."""
        return controller_config(self.flight, self.controller)

    def identity(self) -> dict:
        """The fields that identify the run, as stored in its record."""
        flight = self.flight
        return {"controller": self.controller, "index": self.index, "scenario": self.scenario, "seed": self.seed,
                "horizon": flight.horizon, "kmax": flight.kmax, "duration": flight.duration, "plant": flight.plant,
                "offset_free": flight.offset_free, "rotorpy_wind": flight.rotorpy_option("rotorpy_wind"), "rate": flight.rate,
                "discretization": flight.discretization, "first_interval": flight.first_interval,
                "estimator": flight.estimator, "estimator_bandwidth": flight.estimator_bandwidth,
                "rotorpy": {k: list(v) if isinstance(v, tuple) else v for k, v in flight.rotorpy},
                "preset": flight.preset, "mocap_noise": list(flight.mocap_noise), "latency": flight.latency,
                "compensate_latency": flight.compensate_latency}

    def plant_kwargs(self) -> dict:
        """The rotorpy keyword arguments of :func:`~quadmpc.quadrotor.plant_factory.make_plant` for this run (gust seeded by
        :attr:`seed`); empty for the other plants."""
        return self.flight.plant_kwargs(seed=self.seed)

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
    InstanceOf(SweepSpec).check("spec", spec)
    spec.check_controllers()
    seeds = [run_seed(spec.seed, i) for i in range(spec.runs)]
    return [
        RunSpec(controller=c, index=i, scenario=spec.scenario, seed=seeds[i], flight=spec.flight)
        for c in spec.controllers
        for i in range(spec.runs)
    ]


