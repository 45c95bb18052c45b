"""The memory a command's flights will hold, estimated from its settings before anything is built.

Every quadrotor flight (:func:`quadmpc.quadrotor.sim.simulate`) keeps one row per
controller update until its files are written: the state, input, period means
and reference (36 numbers) and the update records (7), :data:`KEPT_PER_UPDATE`
bytes in all. While it flies it also holds the reference sampled at every
instant and the record buffer's spare room (:data:`FLYING_PER_UPDATE`);
writing the result files and figures needs :data:`WRITING_PER_UPDATE` more.
The offset-free filter keeps its estimate of every update
(:data:`ESTIMATE_PER_UPDATE`), and the rotorpy plant's Dryden gust is drawn for
the whole flight at its 1 kHz step (:data:`GUST_PER_INNER_STEP`). The figures
were measured (peak resident memory against the number of updates, rigid
plant and rotorpy's) and rounded up; the estimate is meant to be within a
few tens of percent, enough to refuse a run that cannot fit, not to budget
one that can.

:func:`track_bytes`, :func:`compare_bytes`, :func:`bench_bytes` and
:func:`sweep_bytes` add these up per command; :func:`check_track`,
:func:`check_compare`, :func:`check_bench` and :func:`check_sweep` compare the
total with the limit (:func:`quadmpc.engine.memory.check_memory`) and refuse
the command with the estimate, the limit and the options to lower.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Optional, Sequence

from quadmpc.engine.memory import check_memory, run_bytes, updates_of
from quadmpc.experiments.faults import fault_scenario
from quadmpc.experiments.scenario import CGMRES_CONTROLLERS, PLANT_CONTROLLERS, Scenario
from quadmpc.quadrotor.timing import PLANT_INNER_DT

__all__ = [
    "ESTIMATE_PER_UPDATE",
    "EXAMPLE_PER_UPDATE",
    "FLYING_PER_UPDATE",
    "GUST_PER_INNER_STEP",
    "KEPT_PER_UPDATE",
    "POOLED_PER_UPDATE",
    "WRITING_PER_UPDATE",
    "FlightBytes",
    "bench_bytes",
    "check_bench",
    "check_compare",
    "check_example",
    "check_sweep",
    "check_track",
    "compare_bytes",
    "flight_bytes",
    "sweep_bytes",
    "track_bytes",
]

#: Bytes a finished flight keeps per update: 36 float64 of the result arrays, 7 of the records, with room.
KEPT_PER_UPDATE = 400
#: Bytes more while flying: the reference sampled at every instant, the instants, the record buffer's doubling.
FLYING_PER_UPDATE = 500
#: Bytes more while writing a flight's files and figures (CSV text, compressed npz, figure paths).
WRITING_PER_UPDATE = 1500
#: Bytes of the offset-free filter's estimate kept per update (a (3,) array in a list).
ESTIMATE_PER_UPDATE = 150
#: Bytes per update of ``bench``'s pooled update times and their percentiles.
POOLED_PER_UPDATE = 48
#: Bytes per update of one solver's run of an engine example (``quadmpc example``): its arrays and records, and
#: its whole run written as JSON (a Python float and list slot per number while it is written).
EXAMPLE_PER_UPDATE = 2000
#: Bytes per 1 ms step of the rotorpy plant's Dryden gust (wind and noise drawn for the flight, regrown by doubling).
GUST_PER_INNER_STEP = 120


@dataclass(frozen=True)
class FlightBytes:
    """The estimate of one flight.

    Attributes
    ----------
    updates : int
        Controller updates.
    kept : int
        Bytes held from the end of the flight until the command ends.
    flying : int
        Bytes held during the flight only (released when it ends).
    """

    updates: int
    kept: int
    flying: int


def flight_bytes(flight: Scenario, controller: str, duration: float) -> FlightBytes:
    """The bytes of one flight of ``controller`` on ``flight`` lasting ``duration`` s.

    ``se3`` updates at the plant's inner rate (1 kHz); the other controllers at
    ``flight.update_period``.
    """
    period = PLANT_INNER_DT["rotorpy"] if controller in PLANT_CONTROLLERS else flight.update_period
    updates = updates_of(duration, period)
    per_update = KEPT_PER_UPDATE
    estimated = (flight.estimator or flight.preset is not None) and controller in CGMRES_CONTROLLERS
    if estimated:
        per_update += ESTIMATE_PER_UPDATE
    gust = flight.plant == "rotorpy" and flight.rotorpy_option("rotorpy_wind") == "dryden"
    inner_steps = max(int(round(period / PLANT_INNER_DT["rotorpy"])), 1) if gust else 0
    flying = run_bytes(updates, FLYING_PER_UPDATE, inner_steps=inner_steps, per_inner_step=GUST_PER_INNER_STEP)
    return FlightBytes(updates, run_bytes(updates, per_update), flying)


def _total(flights: Iterable[FlightBytes], writing: bool) -> int:
    """Every flight's kept bytes, the largest flying surplus, and (``writing``) the files of all of them."""
    flights = list(flights)
    kept = sum(f.kept for f in flights)
    flying = max((f.flying for f in flights), default=0)
    written = WRITING_PER_UPDATE * sum(f.updates for f in flights) if writing else 0
    return kept + max(flying, written)


def track_bytes(settings: Any) -> int:
    """Peak bytes of ``quadmpc track`` (a :class:`~quadmpc.experiments.config.TrackSettings`): every controller's
    flight kept for the figures, then written."""
    return _total((flight_bytes(settings.flight, name, settings.flight.duration) for name in settings.controllers),
                  writing=True)


def compare_bytes(settings: Any) -> int:
    """Peak bytes of ``quadmpc compare`` (a :class:`~quadmpc.experiments.compare.CompareSettings`): every run of
    every experiment kept for the report, then drawn."""
    flights = [flight_bytes(settings.flight, run.controller, settings.flight_time)
               for exp in settings.selected for run in exp.runs]
    return _total(flights, writing=True)


def bench_bytes(settings: Any) -> int:
    """Peak bytes of ``quadmpc bench`` (a :class:`~quadmpc.experiments.bench.BenchSettings`): the ``repeat`` runs of one
    controller and N kept until their times are pooled (rows keep numbers only)."""
    worst = 0
    for name in settings.controllers:
        one = flight_bytes(settings.flight, name, settings.flight_time)
        pooled = POOLED_PER_UPDATE * one.updates * settings.repeat
        worst = max(worst, settings.repeat * one.kept + max(one.flying, pooled))
    return worst


def sweep_bytes(spec: Any, workers: Optional[int] = 1) -> int:
    """Peak bytes of a sweep (a :class:`~quadmpc.experiments.sweep_spec.SweepSpec`) on this machine.

    Each run keeps only its record once done, so ``workers`` runs fly at once
    (1: in this process); None: no run flies here (an external scheduler).
    """
    if workers is None:
        return 0
    duration = _sweep_duration(spec)
    one = max(_total([flight_bytes(spec.flight, name, duration)], writing=False) for name in spec.controllers)
    return int(workers) * one


def _flights(count: int, updates: int) -> str:
    """``"1 flight of 300 updates"``, ``"17 flights of up to 3,000 updates"``."""
    return f"1 flight of {updates:,} updates" if count == 1 else f"{count} flights of up to {updates:,} updates"


def check_track(settings: Any) -> None:
    """Refuse a ``track`` over the memory limit (:func:`track_bytes`).

    Raises
    ------
    quadmpc.engine.memory.MemoryLimitError
        Field ``duration``.
    """
    flights = [flight_bytes(settings.flight, name, settings.flight.duration) for name in settings.controllers]
    check_memory(track_bytes(settings), f"track ({_flights(len(flights), max(f.updates for f in flights))})",
                 "--duration or --rate")


def check_compare(settings: Any) -> None:
    """Refuse a ``compare`` over the memory limit (:func:`compare_bytes`).

    Raises
    ------
    quadmpc.engine.memory.MemoryLimitError
        Field ``duration``.
    """
    flights = [flight_bytes(settings.flight, run.controller, settings.flight_time)
               for exp in settings.selected for run in exp.runs]
    check_memory(compare_bytes(settings), f"compare ({_flights(len(flights), max(f.updates for f in flights))})",
                 "--duration or the experiments (--only)")


def check_bench(settings: Any) -> None:
    """Refuse a ``bench`` over the memory limit (:func:`bench_bytes`).

    Raises
    ------
    quadmpc.engine.memory.MemoryLimitError
        Field ``updates`` when given, else ``duration``.
    """
    updates = max(flight_bytes(settings.flight, name, settings.flight_time).updates for name in settings.controllers)
    length = "--updates" if settings.updates is not None else "--duration"
    check_memory(bench_bytes(settings), f"bench ({settings.repeat} runs of {updates:,} updates kept at once)",
                 f"{length} or --repeat", field="updates" if settings.updates is not None else "duration")


def check_sweep(spec: Any, workers: Optional[int]) -> None:
    """Refuse a sweep whose runs flying at once on this machine would not fit (:func:`sweep_bytes`).

    Parameters
    ----------
    spec : SweepSpec
    workers : int or None
        Runs flying at once here (1: serial); None: none (an external scheduler's workers).

    Raises
    ------
    quadmpc.engine.memory.MemoryLimitError
        Field ``duration``.
    """
    if workers is None:
        return
    duration = _sweep_duration(spec)
    updates = updates_of(duration, spec.flight.update_period)
    at_once = f"{workers} runs at once" if workers > 1 else "one run at a time"
    check_memory(sweep_bytes(spec, workers), f"sweep ({at_once} of {updates:,} updates)",
                 "--duration" + (" or --workers" if workers > 1 else ""))


def _sweep_duration(spec: Any) -> float:
    """The flight time of every run of a sweep, s: the scenario's, else the fault scenario's default."""
    if spec.flight.duration is not None:
        return float(spec.flight.duration)
    return fault_scenario(spec.scenario, seed=0).duration


def check_example(name: str, solvers: Optional[Sequence[str]] = None, **changes: Any) -> None:
    """Refuse ``quadmpc example NAME`` over the memory limit: :data:`EXAMPLE_PER_UPDATE` per update and solver.

    Parameters
    ----------
    name : str
        The example (:func:`quadmpc.examples.load`).
    solvers : sequence of str, optional
        Default :data:`quadmpc.engine.closed_loop.DEFAULT_SOLVERS`.
    **changes
        Fields replacing the example's defaults (``duration``, ``horizon``), as for
        :func:`quadmpc.examples.report.run_example`.

    Raises
    ------
    quadmpc.engine.memory.MemoryLimitError
        Field ``duration``.
    ValueError
        For changes the example's settings refuse.
    """
    from quadmpc.engine.closed_loop import DEFAULT_SOLVERS
    from quadmpc.examples import load

    settings = load(name).default_settings()
    if changes:
        settings = settings.replace(**changes)
    runs = len(dict.fromkeys(DEFAULT_SOLVERS if solvers is None else solvers))
    updates = updates_of(settings.duration, settings.dt)
    check_memory(run_bytes(updates * runs, EXAMPLE_PER_UPDATE),
                 f"example {name} ({_flights(runs, updates).replace('flight', 'run')})", "--duration")
