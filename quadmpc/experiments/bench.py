"""Time per control update, the paper's Table 1 (Ma et al., Drones 2024).

For each controller and horizon N, the paper's lissajous is flown in closed
loop through :func:`quadmpc.quadrotor.sim.simulate` (``repeat`` times) and the wall
time of every update (``records().update_ns``, ``perf_counter_ns`` around
the controller's update alone) is pooled: median, p95, p99, p99.9 and max in
µs, the native kernel's own median (``solver_ns``), the number of updates,
the position RMSE after 5 s, and the ratio of the median to the median of
``ipopt`` (the paper's "Hamiltonian-based NMPC") at the same N measured in
the same run of the benchmark. Apart from the measurements, and labelled as
quoted figures with their source, a report repeats the paper's own Table 1
and peer timings quoted from quadmpc's design reference (measured elsewhere;
nothing here reproduces them).

The numbers describe *this* machine: :func:`machine_info` records the CPU,
core count, Python, CasADi, numpy and compiler with every report.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import os
import platform
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence, Union

import numpy as np

from quadmpc.engine.interrupt import raise_if_interrupted
from quadmpc.engine.names import HORIZON_RANGE
from quadmpc.engine.io import atomic_write_text
from quadmpc.engine.validation import FieldError, InstanceOf, Int, OneOf, OrNone, Real, Seq, check_fields, check_kmax
from quadmpc.experiments.rotorpy_options import describe_rotorpy
from quadmpc.experiments.scenario import CGMRES_CONTROLLERS, Scenario, build_controller, require_defaults
from quadmpc.quadrotor.names import CONTROLLER_NAMES
from quadmpc.quadrotor.params import DEFAULT_X0
from quadmpc.quadrotor.results import SimResult, compute_metrics

__all__ = [
    "BENCH_CONTROLLERS",
    "BENCH_DURATION",
    "PAPER_TABLE1_US",
    "PAPER_SOURCE",
    "PEERS_SOURCE",
    "PEERS_US",
    "BenchReport",
    "BenchSettings",
    "machine_info",
    "render_markdown",
    "report_json",
    "run_bench",
    "write_json",
    "write_markdown",
]

PathLike = Union[str, "os.PathLike[str]"]

#: Controllers benchmarked by default.
BENCH_CONTROLLERS: tuple[str, ...] = ("improved", "improved-python", "mcgmres", "ipopt")
#: Flight time of one run when the bench's scenario leaves it open, s.
BENCH_DURATION = 30.0

# The horizons N of every quoted table (the paper's and the quoted peers' columns alike).
_QUOTED_HORIZONS: tuple[int, ...] = (5, 10, 15)


def _quoted(columns: Mapping[str, Sequence[float]], **source: str) -> tuple[Mapping[str, Mapping[int, float]],
                                                                           Mapping[str, str]]:
    """A quoted table and where it comes from, both read-only.

    Parameters
    ----------
    columns : mapping
        Column name -> µs per update at N = 5, 10, 15.
    **source : str
        ``source``, ``machine``, ``date`` and any other fact about the figures, in the order reported.

    Returns
    -------
    table : mapping
        Column name -> {N: µs}.
    source : mapping
    """
    table = MappingProxyType({name: MappingProxyType(dict(zip(_QUOTED_HORIZONS, values, strict=True)))
                              for name, values in columns.items()})
    return table, MappingProxyType(source)


#: The paper's Table 1 (Ma et al. 2024), µs per update at N = 5, 10, 15, and where it comes from
#: (quoted, not measured here).
PAPER_TABLE1_US, PAPER_SOURCE = _quoted(
    {"improved C/GMRES (paper)": (1.2e3, 4.1e3, 6.5e3), "Hamiltonian NMPC (paper)": (0.15e6, 0.19e6, 1.28e6)},
    source="Ma et al., Drones 2024, Table 1", machine="the authors' machine (not this one)", date="published 2024",
)
#: Peer timings QUOTED from quadmpc's design reference (not published), median µs per update on the
#: point-mass problem. Not measured by quadmpc, on another machine than the one a report describes; and where
#: they come from: figures quoted from the design reference, reproduced by nothing here.
PEERS_US, PEERS_SOURCE = _quoted(
    {
        "C++ C/GMRES, kmax 5, no bounds": (3.2, 5.6, 7.8),
        "C++ C/GMRES, box, kmax 10": (8.7, 16.3, 24.6),
        "acados SQP-RTI (solver)": (22.0, 37.0, 54.0),
        "IPOPT via CasADi": (1.8e3, 2.2e3, 2.7e3),
    },
    source="quadmpc's design reference (not published with quadmpc), quoted as written there",
    machine="a 2-core Zen 4 VM, as the design reference states (not this machine)",
    date="measurement date not stated in the design reference; quoted into quadmpc on 2026-12-14",
    problem="the paper's point-mass problem, N = 5/10/15, shooting interval 0.1 s; acados: solver time only",
    reproduced="no: nothing in this repository runs these peers",
)
# Which paper column a controller corresponds to (the others have none).
_PAPER_COLUMN: Mapping[str, str] = MappingProxyType({
    "improved": "improved C/GMRES (paper)",
    "improved-python": "improved C/GMRES (paper)",
    "cgmres": "improved C/GMRES (paper)",
    "ipopt": "Hamiltonian NMPC (paper)",
})


def _bench_flight() -> Scenario:
    """The default scenario of the bench: the point-mass plant (the quoted peers were timed on it)."""
    return Scenario(plant="pointmass")


# Options of the flight that BenchSettings.to_dict names only when set (the report's keys stay those of
# the bench's first settings, which flew none of them).
_OTHER_FLIGHT_KEYS: tuple[str, ...] = ("rate", "discretization", "first_interval", "offset_free", "estimator",
                                       "estimator_bandwidth", "preset")


@dataclasses.dataclass(frozen=True)
class BenchSettings:
    """What to benchmark: a scenario flown with each controller and horizon.

    Parameters
    ----------
    horizons : tuple of int
        Horizons N, default (5, 10, 15); each in [1, 500] (the engine's range), no duplicates.
        Each run flies its scenario with one of them (``flight.horizon`` stays at its default).
    controllers : tuple of str
        Controller names, default :data:`BENCH_CONTROLLERS`; no duplicates.
    repeat : int
        Runs per (controller, N), default 3, in [1, 1000]; the update times
        of all runs are pooled.
    updates : int or None
        Updates per run (sets the flight time to ``updates × Δt``, Δt the
        update period), for long deadline statistics; default None (from
        ``flight.duration``); >= 1.
    deadline_us : float or None
        Deadline per update, µs: rows report the share of updates over it;
        default None; > 0.
    flight : Scenario
        Plant (default ``"pointmass"``: the quoted peers were timed on the
        point-mass problem; its rotorpy options), k_max of the C/GMRES
        controllers (in [1, 3 min(N)] when one flies), flight time of one run
        (None: :data:`BENCH_DURATION`; at least one update period; ignored
        when ``updates`` is given), shooting interval δ (the control period
        unless ``flight.rate`` is set) and the other options of
        :class:`~quadmpc.experiments.scenario.Scenario`.

    Raises
    ------
    ValueError
        A :class:`~quadmpc.engine.validation.FieldError` naming the field
        (``BenchSettings.horizons[1]``, ``BenchSettings.flight.kmax``,
        ``Scenario.plant``) and its valid range.
    """

    horizons: tuple = (5, 10, 15)
    controllers: tuple = BENCH_CONTROLLERS
    repeat: int = 3
    updates: int | None = None
    deadline_us: float | None = None
    flight: Scenario = dataclasses.field(default_factory=_bench_flight)

    def __post_init__(self) -> None:
        check_fields(
            self,
            horizons=Seq(Int(lo=HORIZON_RANGE[0], hi=HORIZON_RANGE[1]), unique=True),
            controllers=Seq(OneOf(CONTROLLER_NAMES), unique=True),
            repeat=Int(lo=1, hi=1000),
            updates=OrNone(Int(lo=1, hi=10**8)),
            deadline_us=OrNone(Real(lo=0.0, lo_open=True, unit="µs")),
            flight=InstanceOf(Scenario),
        )
        require_defaults(self.flight, "BenchSettings.flight", Scenario.defaults("horizon"),
                         "the bench flies each N of horizons")
        if self.flight.duration is None:
            object.__setattr__(self, "flight", dataclasses.replace(self.flight, duration=BENCH_DURATION))
        flight = self.flight
        if flight.duration < flight.update_period - 1e-12:
            raise FieldError("BenchSettings.flight.duration",
                             f"BenchSettings.flight.duration must be at least one update period "
                             f"{flight.update_period:g} s, got {flight.duration:g}")
        if any(c in CGMRES_CONTROLLERS for c in self.controllers):
            check_kmax("BenchSettings.flight.kmax", flight.kmax, n_unknowns=3 * min(self.horizons))

    @property
    def flight_time(self) -> float:
        """Duration of one run, s."""
        return self.updates * self.flight.update_period if self.updates is not None else float(self.flight.duration)

    def scenario(self, horizon: int) -> Scenario:
        """The :class:`~quadmpc.experiments.scenario.Scenario` of the runs with horizon N = ``horizon``.

        Its duration is left open (None): the bench's flight time
        (:attr:`flight_time`, from ``updates``) may exceed a scenario's range.
        """
        return dataclasses.replace(self.flight, horizon=horizon, duration=None)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable settings: the fields with the flight's flat among them, and ``flight_time_s``.

        The flight's other options (rate, prediction model, offset-free options, preset) appear
        when they differ from their defaults.
        """
        f = self.flight
        out: dict[str, Any] = {
            "horizons": list(self.horizons), "kmax": f.kmax, "controllers": list(self.controllers),
            "duration": f.duration, "repeat": self.repeat, "plant": f.plant, "dt": f.dt, "updates": self.updates,
            "deadline_us": self.deadline_us, "rotorpy": dict(f.rotorpy),
        }
        out.update(f.changed(*_OTHER_FLIGHT_KEYS))
        out["flight_time_s"] = self.flight_time
        return out


def _quoted_json(table: Mapping[str, Mapping[int, float]]) -> dict[str, dict[str, float]]:
    """A quoted table as JSON: N as a string key."""
    return {name: {str(n): v for n, v in column.items()} for name, column in table.items()}


@dataclasses.dataclass(frozen=True)
class BenchReport:
    """The outcome of :func:`run_bench`.

    Attributes
    ----------
    settings : BenchSettings
    machine : dict
        :func:`machine_info`.
    rows : tuple of dict
        One per (controller, N), in the order run; keys: ``controller``,
        ``N``, ``kmax``, ``median_us``, ``p95_us``, ``p99_us``, ``p999_us``,
        ``max_us``, ``kernel_median_us``, ``n_updates``, ``rmse_after_5s_m``,
        ``ratio_to_ipopt`` (None without an ipopt row at that N),
        ``over_deadline`` (share of updates over the deadline, None without
        one), ``fallback_rate``, ``status`` (``"ok"`` or the first bad
        status among the runs), ``paper_us`` (the paper's Table 1 figure for
        this controller and N, or None).
    warnings : tuple of str
        What makes this run's timings suspect (:func:`timing_warnings`):
        a loaded machine, a controller slower at a shorter horizon.
    """

    settings: BenchSettings
    machine: dict
    rows: tuple
    warnings: tuple = ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON document: ``machine``, ``settings``, ``rows`` (measured by this run), and apart
        from them the quoted ``paper_us``, ``peers_us`` with their ``quoted_sources``."""
        return {
            "machine": self.machine,
            "settings": self.settings.to_dict(),
            "rows": [dict(r) for r in self.rows],
            "warnings": list(self.warnings),
            "paper_us": _quoted_json(PAPER_TABLE1_US),
            "peers_us": _quoted_json(PEERS_US),
            "quoted_sources": {"paper_us": dict(PAPER_SOURCE), "peers_us": dict(PEERS_SOURCE)},
        }


# --------------------------------------------------------------------------- machine
def _cpu_model() -> str | None:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def _load_average() -> float | None:
    """The 1-minute load average (runnable processes), None where the system does not tell."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return None


#: A 1-minute load average above the CPUs this process may use, less the one the bench keeps busy itself,
#: plus this slack: other work competed with the timed updates.
LOAD_SLACK = 0.5
#: A controller's median update at a longer horizon below this share of its median at a shorter one: the
#: shorter horizon's runs were slowed by something else (an update's work grows with N).
MONOTONE_SHARE = 0.5


def timing_warnings(machine: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> tuple[str, ...]:
    """Why the timings of a bench run are suspect, in words for its report (empty: nothing seen).

    Parameters
    ----------
    machine : mapping
        :func:`machine_info` with ``load_average`` (``start``/``end``, 1-minute, None if unknown).
    rows : sequence of mapping
        The rows of :class:`BenchReport` (``controller``, ``N``, ``median_us``).

    Returns
    -------
    tuple of str
        A loaded machine (load above the available CPUs less the bench's own, plus :data:`LOAD_SLACK`), and
        each controller whose median at a longer horizon is below :data:`MONOTONE_SHARE` of a shorter one's.
    """
    out = []
    cores = machine.get("cores_available") or machine.get("cores") or 1
    loads = [v for v in (machine.get("load_average") or {}).values() if v is not None]
    if loads and max(loads) > cores - 1 + LOAD_SLACK:
        out.append(f"the machine was loaded: 1-minute load average up to {max(loads):.2f} on {cores} CPU(s), "
                   f"one of them this bench's; other work competed with the timed updates: compare ratios "
                   f"within this run, and run it again on a quiet machine for absolute numbers")
    by_controller: dict[str, list] = {}
    for r in rows:
        if r.get("median_us") is not None:
            by_controller.setdefault(r["controller"], []).append(r)
    for name, rs in by_controller.items():
        rs.sort(key=lambda r: r["N"])
        for short, long in zip(rs, rs[1:]):
            if long["median_us"] < MONOTONE_SHARE * short["median_us"]:
                out.append(f"{name}: median {short['median_us']:.1f} µs at N = {short['N']} but "
                           f"{long['median_us']:.1f} µs at N = {long['N']} (an update's work grows with N): the "
                           f"N = {short['N']} runs were slowed by something else")
    return tuple(out)


def machine_info() -> dict[str, Any]:
    """Identity of the machine and software the timings were taken on.

    Returns
    -------
    dict
        ``cpu`` (model name from /proc/cpuinfo), ``cores`` (logical CPUs),
        ``cores_available`` (CPU affinity of this process), ``platform``,
        ``python``, ``casadi``, ``numpy``, ``compiler`` (the native-kernel
        toolchain identity, None if no compiler), ``date`` (ISO 8601, UTC),
        ``load_average`` (``start``: the 1-minute load average now; :func:`run_bench`
        adds ``end``).
    """
    import casadi

    from quadmpc.engine.codegen import CompilerError, Toolchain

    try:
        compiler = Toolchain().identity
    except CompilerError:
        compiler = None
    try:
        available = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        available = os.cpu_count()
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "cores_available": available,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "casadi": casadi.__version__,
        "numpy": np.__version__,
        "compiler": compiler,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "load_average": {"start": _load_average()},
    }


# ----------------------------------------------------------------------------- runs
def _percentile(values: np.ndarray, q: float) -> float | None:
    return float(np.percentile(values, q)) if values.size else None


def _finite_or_none(value: float) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _one_run(settings: BenchSettings, name: str, horizon: int, plant: Any, progress: Any) -> SimResult:
    """One closed-loop lissajous flight with a freshly built controller."""
    # The simulator and the reference load CasADi: where the runs start, not where BenchSettings check.
    from quadmpc.experiments.track import stop_if_interrupted
    from quadmpc.quadrotor.references import Lissajous
    from quadmpc.quadrotor.sim import simulate

    reference = Lissajous()
    controller = build_controller(settings.scenario(horizon), name, reference)
    return stop_if_interrupted(simulate(controller, reference, plant, settings.flight_time, x0=DEFAULT_X0,
                                        progress=progress))


def _row(settings: BenchSettings, name: str, horizon: int, runs: Sequence[SimResult]) -> dict[str, Any]:
    """Statistics of the pooled update times of ``runs``."""
    update_us = np.concatenate([r.records.update_ns for r in runs]).astype(np.float64) / 1e3
    kernel_us = np.concatenate([r.records.solver_ns for r in runs]).astype(np.float64) / 1e3
    metrics = [compute_metrics(r) for r in runs]
    rmse = [m["rmse_after_5s_m"] for m in metrics if math.isfinite(m["rmse_after_5s_m"])]
    fallbacks = sum(m["fallbacks"] for m in metrics)
    bad = [r for r in runs if r.status.value != "ok"]
    paper = _PAPER_COLUMN.get(name)
    return {
        "controller": name,
        "N": horizon,
        "kmax": settings.flight.kmax if name in CGMRES_CONTROLLERS else None,
        "median_us": _percentile(update_us, 50),
        "p95_us": _percentile(update_us, 95),
        "p99_us": _percentile(update_us, 99),
        "p999_us": _percentile(update_us, 99.9),
        "max_us": float(update_us.max()) if update_us.size else None,
        "kernel_median_us": _percentile(kernel_us, 50),
        "n_updates": int(update_us.size),
        "rmse_after_5s_m": float(np.median(rmse)) if rmse else None,
        "ratio_to_ipopt": None,
        "over_deadline": (
            float(np.mean(update_us > settings.deadline_us)) if settings.deadline_us is not None and update_us.size
            else None
        ),
        "fallback_rate": fallbacks / update_us.size if update_us.size else None,
        "status": bad[0].status.value if bad else "ok",
        "message": bad[0].message if bad else "",
        "paper_us": PAPER_TABLE1_US[paper].get(horizon) if paper else None,
    }


def run_bench(
    settings: BenchSettings,
    *,
    on_row: Callable[[dict], None] | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> BenchReport:
    """Fly every (N, controller) ``repeat`` times and tabulate the update times.

    Parameters
    ----------
    settings : BenchSettings
    on_row : callable, optional
        Called with each row as soon as it is measured (before the ratios to
        ipopt, which need the whole N, are filled in).
    progress : callable, optional
        ``progress(k, K)`` after every update of every run, passed to
        :func:`quadmpc.quadrotor.sim.simulate` (it runs outside the timed update).

    Returns
    -------
    BenchReport

    Raises
    ------
    quadmpc.engine.codegen.CompilerError
        If a native kernel cannot be built.
    """
    machine = machine_info()
    # One compiled plant for every run (its buffers are reused run after run).
    plant = settings.scenario(min(settings.horizons)).make_plant().compile()
    rows: list[dict[str, Any]] = []
    for horizon in settings.horizons:
        for name in settings.controllers:
            runs = [_one_run(settings, name, horizon, plant, progress) for _ in range(settings.repeat)]
            row = _row(settings, name, horizon, runs)
            rows.append(row)
            if on_row is not None:
                on_row(dict(row))
    # Ratios only against ipopt measured in this same benchmark run, so that
    # both numbers come from the same machine state.
    ipopt = {r["N"]: r["median_us"] for r in rows if r["controller"] == "ipopt"}
    for r in rows:
        base = ipopt.get(r["N"])
        if base and r["median_us"] is not None:
            r["ratio_to_ipopt"] = r["median_us"] / base
    for r in rows:
        for key, value in r.items():
            if isinstance(value, float):
                r[key] = _finite_or_none(value)
    machine["load_average"]["end"] = _load_average()
    return BenchReport(settings=settings, machine=machine, rows=tuple(rows),
                       warnings=timing_warnings(machine, rows))


# ---------------------------------------------------------------------------- output
def _fmt(value: Any, digits: int = 1, scale: float = 1.0) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        v = value * scale
        return f"{v:.{digits}f}" if abs(v) < 1e5 else f"{v:.3g}"
    return str(value)


def _fmt_us(value: float | None) -> str:
    """µs with a sensible number of digits (1.2 / 12.3 / 1234)."""
    if value is None:
        return "–"
    if value < 10:
        return f"{value:.2f}"
    if value < 1000:
        return f"{value:.1f}"
    return f"{value:.0f}"


def render_markdown(report: BenchReport) -> str:
    """The report as Markdown: the measurements, then the paper and the peers.

    Returns
    -------
    str
    """
    s = report.settings
    m = report.machine
    lines = [
        "# quadmpc bench — time per control update (paper Table 1)",
        "",
        "## Measured by this run",
        "",
        f"Machine: {m.get('cpu')}, {m.get('cores')} cores ({m.get('cores_available')} available); "
        f"Python {m.get('python')}, CasADi {m.get('casadi')}, numpy {m.get('numpy')}; "
        f"compiler {m.get('compiler')}; {m.get('date')}.",
        "",
        f"Closed-loop lissajous on the {s.flight.plant} plant"
        + (f" ({describe_rotorpy(s.flight.rotorpy)})" if s.flight.plant == "rotorpy" else "")
        + f", {s.flight_time:g} s per run (Δt = {s.flight.update_period:g} s), "
        f"{s.repeat} run(s) per row, update times pooled; k_max = {s.flight.kmax} for the C/GMRES controllers.",
        "",
    ]
    lines += [f"**Warning:** {w}." for w in report.warnings] + ([""] if report.warnings else [])
    deadline = s.deadline_us is not None
    head = ["controller", "N", "kmax", "median µs", "p95 µs", "p99 µs", "p99.9 µs", "max µs",
            "kernel median µs", "updates", "RMSE > 5 s [mm]", "× ipopt", "paper µs (quoted)"]
    if deadline:
        head.append(f"over {s.deadline_us:g} µs")
    head.append("status")
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in report.rows:
        cells = [
            r["controller"], str(r["N"]), _fmt(r["kmax"]), _fmt_us(r["median_us"]), _fmt_us(r["p95_us"]),
            _fmt_us(r["p99_us"]), _fmt_us(r["p999_us"]), _fmt_us(r["max_us"]), _fmt_us(r["kernel_median_us"]),
            str(r["n_updates"]), _fmt(r["rmse_after_5s_m"], 3, 1e3),
            "–" if r["ratio_to_ipopt"] is None else f"{r['ratio_to_ipopt']:.3g}", _fmt_us(r["paper_us"]),
        ]
        if deadline:
            cells.append("–" if r["over_deadline"] is None else f"{100 * r['over_deadline']:.3g} %")
        cells.append(r["status"])
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "`median µs` is the wall time of the controller's update alone (Python call included); "
        "`kernel median µs` the time inside the native kernel (IPOPT: its own wall time).",
        "",
        "## Quoted figures — not measured by this run, not on this machine",
        "",
    ]
    for title, values, source in (("Paper (µs per update)", PAPER_TABLE1_US, PAPER_SOURCE),
                                  ("Peers (median µs per update)", PEERS_US, PEERS_SOURCE)):
        columns = list(values)
        lines.append(f"{title}: " + "; ".join(f"{k} {v}" for k, v in source.items()) + ".")
        lines += ["", "| N | " + " | ".join(columns) + " |", "|" + "---|" * (len(columns) + 1)]
        for n in s.horizons:
            lines.append(f"| {n} | " + " | ".join(_fmt_us(values[c].get(n)) for c in columns) + " |")
        lines.append("")
    return "\n".join(lines)


def report_json(report: BenchReport) -> str:
    """:meth:`BenchReport.to_dict` as strict JSON text, newline-terminated."""
    return json.dumps(report.to_dict(), indent=2, allow_nan=False) + "\n"


def write_json(report: BenchReport, path: PathLike) -> None:
    """Write :func:`report_json`, atomically."""
    raise_if_interrupted()  # nothing is written after a Ctrl-C, even one native code swallowed
    atomic_write_text(path, report_json(report))


def write_markdown(report: BenchReport, path: PathLike) -> None:
    """Write :func:`render_markdown`, atomically."""
    raise_if_interrupted()  # nothing is written after a Ctrl-C, even one native code swallowed
    atomic_write_text(path, render_markdown(report))
