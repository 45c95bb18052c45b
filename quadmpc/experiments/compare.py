"""Every experiment of the paper in one call (Ma et al., Drones 2024, §4).

=============  =================================================  ===============
experiment     runs                                               paper
=============  =================================================  ===============
nominal        improved, mcgmres and ipopt on the lissajous       Fig. 3, 10–12
grid           improved N ∈ {5, 10} × k_max ∈ {1, 5, 10};         Figs. 4–5
               mcgmres N = 5 with d_max ∈ {1, 10}
gust_strong    improved vs mcgmres (N = 5, d_max 1 and 10),       Figs. 6–9
               strong gusts d = [2, 0.1, 1]
gust_small     the same with small gusts d = [0.2, 0.1, 0.3]      Figs. 6–9
=============  =================================================  ===============

The nominal experiment flies every controller with the defaults of
``quadmpc track`` (N = 10, k_max = 5); the gust experiments fly ``improved``
with those defaults against the paper's mC/GMRES settings (N = 5). Gusts act
at the paper's instants 10, 15, 20 s (0.2 s each) when the flight is long
enough; a flight too short for them (``quick``) gets one gust at half its
duration.

:func:`run_compare` flies everything (each run through
:func:`quadmpc.experiments.track.fly`) and returns a :class:`CompareReport`;
:func:`write_compare` writes the figures, ``report.md`` and ``compare.json``
into a staged directory that replaces the target only when complete.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, ClassVar, Mapping, Sequence, Union

from quadmpc.engine.interrupt import raise_if_interrupted
from quadmpc.engine.io import atomic_write_text, staged_directory, strict_json
from quadmpc.engine.progress import during
from quadmpc.engine.validation import Flag, InstanceOf, OneOf, Real, Seq, Spec, check_fields
from quadmpc.experiments.config import SettingError, TrackSettings
from quadmpc.experiments.names import EXPERIMENT_KEYS
from quadmpc.experiments.rotorpy_options import describe_rotorpy
from quadmpc.experiments.scenario import Scenario, require_defaults
from quadmpc.experiments.track import fly, stop_if_interrupted
from quadmpc.quadrotor.disturbances import gust_preset
from quadmpc.quadrotor.names import DISTURBANCE_MODES
from quadmpc.quadrotor.results import ExitStatus, SimResult, compute_metrics

__all__ = [
    "EXPERIMENTS",
    "CompareReport",
    "CompareSettings",
    "Experiment",
    "Run",
    "compare_json",
    "metrics_table",
    "run_compare",
    "write_compare",
]

PathLike = Union[str, "os.PathLike[str]"]

#: The paper's gust onsets, s (§4.4).
PAPER_GUST_TIMES: tuple[float, ...] = (10.0, 15.0, 20.0)
#: Length of each gust, s.
GUST_DURATION = 0.2
#: Flight time of ``quick`` mode, s.
QUICK_DURATION = 4.0
#: Flight time of every run when the scenario leaves it open, s (the paper's, as ``quadmpc track``).
COMPARE_DURATION = 30.0
#: Valid flight times of a comparison, s: long enough for the experiments, inside the scenario's range.
COMPARE_DURATION_RANGE = Real(lo=1.0, hi=1e5, unit="s")
# Options of the flight that CompareSettings.to_dict names only when set (the report's keys stay
# those of the first comparisons, which flew none of them).
_OTHER_FLIGHT_KEYS: tuple[str, ...] = ("dt", "rate", "discretization", "first_interval", "offset_free", "estimator",
                                       "estimator_bandwidth", "preset")

# ------------------------------------------------------------------ the experiments
#: Statuses that an experiment may expect of a run (the run left the reference), unlike a controller error.
DIVERGENCE_STATUSES: tuple[ExitStatus, ...] = (
    ExitStatus.DIVERGED, ExitStatus.ATTITUDE_SINGULAR, ExitStatus.NON_FINITE_STATE,
)


@dataclasses.dataclass(frozen=True)
class Run:
    """One flight of an experiment: a controller with its N and k_max (d_max).

    ``may_diverge`` marks a configuration that the experiment shows failing
    (mC/GMRES with d_max = 1: too few GMRES iterations for the plain
    continuation to track the optimum). Its divergence is a result of the
    experiment, reported as such, not a failure of the command.
    """

    label: str
    controller: str
    horizon: int
    kmax: int
    may_diverge: bool = False


@dataclasses.dataclass(frozen=True)
class Experiment:
    """A set of runs sharing a scenario and figures."""

    key: str
    title: str
    paper: str
    wind: str
    runs: tuple
    figures: tuple


def _label(name: str, horizon: int, kmax: int | None) -> str:
    return f"{name} N={horizon}" + ("" if kmax is None else f" kmax={kmax}")


def _gust_experiment(wind: str, title: str) -> Experiment:
    """The experiment of Figs. 6–9 under the gusts ``wind``: improved (N = 10, k_max = 5) against mcgmres
    (N = 5, d_max 1 and 10)."""
    runs = (
        Run(_label("improved", 10, 5), "improved", 10, 5),
        Run(_label("mcgmres", 5, 1), "mcgmres", 5, 1, may_diverge=True),
        Run(_label("mcgmres", 5, 10), "mcgmres", 5, 10),
    )
    return Experiment(key=f"gust_{wind}", title=title, paper="Figs. 6–9", wind=wind, runs=runs,
                      figures=("trajectory_3d", "inputs", "position_errors", "velocities", "attitude"))


#: The experiments of the paper's §4 (docs/experiments.md), in the order they are flown.
EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment(
        key="nominal",
        title="Nominal lissajous tracking",
        paper="Fig. 3 (3-D), Figs. 10–12 (attitude)",
        wind="none",
        runs=(
            Run(_label("improved", 10, 5), "improved", 10, 5),
            Run(_label("mcgmres", 10, 5), "mcgmres", 10, 5),
            Run(_label("ipopt", 10, None), "ipopt", 10, 5),
        ),
        figures=("trajectory_3d", "position_errors", "inputs", "velocities", "attitude", "update_times"),
    ),
    Experiment(
        key="grid",
        title="Horizon N and GMRES iterations d_max",
        paper="Figs. 4–5",
        wind="none",
        runs=tuple(
            Run(_label("improved", n, k), "improved", n, k) for n in (5, 10) for k in (1, 5, 10)
        ) + tuple(Run(_label("mcgmres", 5, k), "mcgmres", 5, k, may_diverge=k == 1) for k in (1, 10)),
        figures=("inputs", "position_errors"),
    ),
    _gust_experiment("strong", "Strong gusts d = [2, 0.1, 1]"),
    _gust_experiment("small", "Small gusts d = [0.2, 0.1, 0.3]"),
)


#: Files an earlier ``compare`` may have written into the folder: a new one replaces or removes them.
COMPARE_OUTPUTS: tuple[str, ...] = tuple(
    f"{e.key}_{f}.png" for e in EXPERIMENTS for f in e.figures
) + ("report.md", "compare.json")


@dataclasses.dataclass(frozen=True)
class CompareSettings:
    """Settings of :func:`run_compare`: the experiments, and the scenario every run of them flies.

    Parameters
    ----------
    quick : bool
        Short flights (:data:`QUICK_DURATION` s, one gust at half of it)
        for CI and tests, default False.
    wind_model : {"acceleration", "drag"}
        How the gusts act, default ``"acceleration"`` (docs/interpretations.md, "Gusts").
    experiments : tuple of str
        Keys of :data:`EXPERIMENTS` to fly, default all.
    flight : Scenario
        The scenario of every run (default: ``quadmpc track``'s): plant
        (default ``"rigid"``) and its rotorpy options (every run flies the
        same rotorpy wind, the paper's gusts act on top of it), flight time
        of every run (None: :data:`COMPARE_DURATION`; in
        :data:`COMPARE_DURATION_RANGE`), δ, rate, prediction model and the
        offset-free options. Each run sets its own N and k_max, so
        ``flight.horizon`` and ``flight.kmax`` stay at their defaults.

    Raises
    ------
    ValueError
        A :class:`~quadmpc.engine.validation.FieldError` naming the field
        (``CompareSettings.quick``, ``CompareSettings.flight.duration``,
        ``Scenario.plant``) and its valid range, or a
        :class:`~quadmpc.experiments.config.SettingError` of a run that
        cannot fly the scenario.
    """

    quick: bool = False
    wind_model: str = "acceleration"
    experiments: tuple = EXPERIMENT_KEYS
    flight: Scenario = dataclasses.field(default_factory=Scenario)

    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "quick": Flag(),
        "wind_model": OneOf(DISTURBANCE_MODES),
        "experiments": Seq(OneOf(EXPERIMENT_KEYS)),
        "flight": InstanceOf(Scenario),
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        require_defaults(self.flight, "CompareSettings.flight", Scenario.defaults("horizon", "kmax"),
                         "each run of an experiment sets its own")
        if self.flight.duration is None:
            object.__setattr__(self, "flight", dataclasses.replace(self.flight, duration=COMPARE_DURATION))
        COMPARE_DURATION_RANGE.check("CompareSettings.flight.duration", self.flight.duration)
        # A key named twice flies once.
        object.__setattr__(self, "experiments", tuple(dict.fromkeys(self.experiments)))
        for exp in self.selected:  # every run can fly the scenario, before anything flies
            for run in exp.runs:
                try:
                    self.run_settings(exp, run)
                except SettingError as exc:
                    raise SettingError(exc.key, f"{exc} (the run {run.label} of {exp.key})") from None

    @property
    def selected(self) -> tuple[Experiment, ...]:
        """The experiments to fly, in the order of :data:`EXPERIMENTS`."""
        return tuple(e for e in EXPERIMENTS if e.key in self.experiments)

    @property
    def flight_time(self) -> float:
        """Duration of every run, s."""
        return min(self.flight.duration, QUICK_DURATION) if self.quick else self.flight.duration

    @property
    def gust_times(self) -> tuple[float, ...]:
        """Gust onsets that fit in the flight, s (see the module docstring)."""
        times = tuple(t for t in PAPER_GUST_TIMES if t + GUST_DURATION + 1.0 <= self.flight_time)
        return times or (0.5 * self.flight_time,)

    def run_settings(self, exp: Experiment, run: Run) -> TrackSettings:
        """The ``track`` settings of one run: the scenario with the run's N, k_max and the flight time."""
        flight = dataclasses.replace(self.flight, horizon=run.horizon, kmax=run.kmax, duration=self.flight_time)
        return TrackSettings(controller=run.controller, wind=exp.wind, wind_model=self.wind_model, flight=flight)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable settings: the flight's duration, plant and rotorpy options among the fields
        (its other options when they differ from their defaults), the flight time and the gust onsets."""
        f = self.flight
        out: dict[str, Any] = {"duration": f.duration, "plant": f.plant, "quick": self.quick,
                               "wind_model": self.wind_model, "experiments": list(self.experiments),
                               "rotorpy": dict(f.rotorpy)}
        out.update(f.changed(*_OTHER_FLIGHT_KEYS))
        out["flight_time_s"] = self.flight_time
        out["gust_times_s"] = list(self.gust_times)
        return out


@dataclasses.dataclass(frozen=True)
class CompareReport:
    """Results of :func:`run_compare`: ``results[experiment key][run label]``."""

    settings: CompareSettings
    results: Mapping[str, Mapping[str, SimResult]]

    @property
    def experiments(self) -> tuple[Experiment, ...]:
        """The experiments flown, in the order of :data:`EXPERIMENTS`."""
        return tuple(e for e in EXPERIMENTS if e.key in self.results)

    def outcomes(self) -> list[tuple[Experiment, Run, SimResult, str]]:
        """Every run with its outcome: ``"ok"``, ``"expected"`` (a divergence the experiment expects) or ``"failed"``."""
        out = []
        for exp in self.experiments:
            for run in exp.runs:
                result = self.results[exp.key].get(run.label)
                if result is None:
                    continue
                if result.status is ExitStatus.OK:
                    kind = "ok"
                elif run.may_diverge and result.status in DIVERGENCE_STATUSES:
                    kind = "expected"
                else:
                    kind = "failed"
                out.append((exp, run, result, kind))
        return out

    @property
    def ok(self) -> bool:
        """Whether every run reached its planned duration or failed as its experiment expects."""
        return all(kind != "failed" for *_, kind in self.outcomes())


def run_compare(
    settings: CompareSettings,
    *,
    on_run: Callable[[Experiment, Run, SimResult], None] | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> CompareReport:
    """Fly every run of every selected experiment.

    Parameters
    ----------
    settings : CompareSettings
    on_run : callable, optional
        Called after each flight with the experiment, the run and its result.
    progress : callable, optional
        ``progress(k, K)`` after every update of every run (see :func:`fly`).

    Returns
    -------
    CompareReport
    """
    results: dict[str, dict[str, SimResult]] = {}
    for exp in settings.selected:
        disturbance = gust_preset(exp.wind, times=settings.gust_times, duration=GUST_DURATION,
                                  mode=settings.wind_model)
        runs: dict[str, SimResult] = {}
        for run in exp.runs:
            result = stop_if_interrupted(fly(settings.run_settings(exp, run), run.controller, disturbance=disturbance,
                                             progress=progress))
            runs[run.label] = result
            if on_run is not None:
                on_run(exp, run, result)
        results[exp.key] = runs
    return CompareReport(settings=settings, results=results)


# ---------------------------------------------------------------------------- tables
#: Columns of :func:`metrics_table`: (header, metric key, scale, digits).
TABLE_COLUMNS: tuple[tuple[str, str, float, int], ...] = (
    ("RMSE [mm]", "rmse_m", 1e3, 2),
    ("RMSE > 5 s [mm]", "rmse_after_5s_m", 1e3, 2),
    ("gust peak [mm]", "gust_peak_deviation_m", 1e3, 1),
    ("recovery [s]", "gust_recovery_time_s", 1.0, 1),
    ("cost", "closed_loop_cost", 1.0, 2),
    ("fallback [%]", "fallback_rate", 100.0, 1),
    ("median update [µs]", "median_update_us", 1.0, 1),
)


def _cell(value: Any, scale: float, digits: int) -> str:
    if isinstance(value, list):
        # Per-gust metrics: the worst gust (largest peak, slowest recovery).
        finite = [v for v in value if isinstance(v, (int, float)) and math.isfinite(v)]
        if not value:
            return "–"
        if len(finite) < len(value):
            return "not settled"
        value = max(finite)
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value * scale:.{digits}f}"


def metrics_table(results: Mapping[str, SimResult], *, gusts: bool = True) -> str:
    """A Markdown table of the run metrics (:mod:`quadmpc.quadrotor.results.metrics`), one row per run.

    Parameters
    ----------
    results : mapping label -> SimResult
    gusts : bool, default True
        Include the gust columns (worst gust of the run).

    Returns
    -------
    str
    """
    columns = [c for c in TABLE_COLUMNS if gusts or not c[1].startswith("gust_")]
    head = ["run", "status"] + [c[0] for c in columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, result in results.items():
        m = compute_metrics(result)
        cells = [label, result.status.value] + [_cell(m[key], scale, d) for _, key, scale, d in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _report_markdown(report: CompareReport, figures: Mapping[str, Sequence[str]]) -> str:
    s = report.settings
    lines = [
        "# quadmpc compare — the experiments of Ma et al. (Drones 2024)",
        "",
        f"Plant: {s.flight.plant}" + (f" ({describe_rotorpy(s.flight.rotorpy)})" if s.flight.plant == "rotorpy" else "")
        + f"; flight time {s.flight_time:g} s; gusts ({s.wind_model} model) at "
        f"{', '.join(f'{t:g}' for t in s.gust_times)} s, {GUST_DURATION:g} s each"
        + (" (quick mode)" if s.quick else "") + ".",
        "",
        "Metrics: position RMSE over the run and after 5 s; gust peak deviation and "
        "recovery (settling) time of the worst gust; closed-loop stage cost; share of updates "
        "with a fallback; median wall time of one controller update.",
        "",
    ]
    for exp in report.experiments:
        lines += [f"## {exp.title} ({exp.paper})", ""]
        lines.append(metrics_table(report.results[exp.key], gusts=exp.wind != "none"))
        lines.append("")
        bad = [(run.label, r, kind) for e, run, r, kind in report.outcomes() if e.key == exp.key and kind != "ok"]
        for label, r, kind in bad:
            note = " (expected: mC/GMRES with d_max = 1 does not keep up, the point of this experiment)" \
                if kind == "expected" else ""
            lines.append(f"- {label}: **{r.status.value}**{note} — {r.message}")
        if bad:
            lines.append("")
        lines += [f"![{exp.key} {f}]({exp.key}_{f}.png)" for f in figures[exp.key]]
        lines.append("")
    return "\n".join(lines)


def _report_json(report: CompareReport) -> dict[str, Any]:
    return {
        "settings": report.settings.to_dict(),
        "ok": report.ok,
        "experiments": [
            {
                "key": exp.key,
                "title": exp.title,
                "paper": exp.paper,
                "wind": exp.wind,
                "figures": [f"{exp.key}_{f}.png" for f in exp.figures],
                "runs": [
                    {
                        "label": run.label,
                        "controller": run.controller,
                        "N": run.horizon,
                        "kmax": run.kmax if run.controller != "ipopt" else None,
                        "status": report.results[exp.key][run.label].status.value,
                        "may_diverge": run.may_diverge,
                        "message": report.results[exp.key][run.label].message,
                        "metrics": compute_metrics(report.results[exp.key][run.label]),
                    }
                    for run in exp.runs
                    if run.label in report.results[exp.key]
                ],
            }
            for exp in report.experiments
        ],
    }


# ---------------------------------------------------------------------------- output
def compare_json(report: CompareReport) -> str:
    """The ``compare.json`` document as strict JSON text, newline-terminated."""
    return json.dumps(strict_json(_report_json(report)), indent=2, allow_nan=False) + "\n"


def write_compare(report: CompareReport, out: PathLike, *, json_path: PathLike | None = None) -> list[Path]:
    """Write every figure, ``report.md`` and ``compare.json`` into ``out``.

    Parameters
    ----------
    report : CompareReport
    out : path
        Output directory (created; replaced file by file if it exists, the
        figures of experiments not flown this time removed).
    json_path : path, optional
        Another file receiving ``compare.json``, written last inside the
        staging, so a failure there leaves ``out`` as it was.

    Returns
    -------
    list of pathlib.Path
        The files written, inside ``out``.
    """
    from quadmpc.experiments.plotting import write_figures  # matplotlib: only where figures are drawn

    raise_if_interrupted()  # nothing is written after a Ctrl-C, even one native code swallowed
    out = Path(out)
    names = {exp.key: exp.figures for exp in report.experiments}
    runs = sum(len(r) for r in report.results.values())
    # A long comparison's metrics and figures take seconds: a line a second on stderr (nothing for a short one).
    with during(f"computing the metrics of {runs} runs"):
        text = compare_json(report)
    with staged_directory(out, clean=COMPARE_OUTPUTS) as stage:
        written = []
        for exp in report.experiments:
            with during(f"drawing the figures of {exp.key}"):
                written += write_figures(report.results[exp.key], stage, exp.figures, prefix=f"{exp.key}_",
                                         subtitle=exp.title)
        with during("writing report.md"):
            markdown = _report_markdown(report, names)
        written.append(atomic_write_text(stage / "report.md", markdown))
        written.append(atomic_write_text(stage / "compare.json", text))
        # Last chance before the staged folder replaces ``out``: a Ctrl-C during the writing.
        raise_if_interrupted()
        if json_path is not None:
            atomic_write_text(json_path, text)
    return [out / p.relative_to(stage) for p in written]
