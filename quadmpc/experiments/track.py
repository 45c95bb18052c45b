"""One closed-loop scenario flown by one or several controllers: what ``quadmpc track`` does.

:func:`fly` flies one controller on the scenario of a
:class:`~quadmpc.experiments.config.TrackSettings`; :func:`run_track` flies the main
controller and every ``compare`` one and returns a :class:`TrackRun`;
:func:`write_track` writes its result files, figures (and animation) into a
staged folder that replaces ``out`` only when complete. The command line
(:mod:`quadmpc.cli.track`) only parses options and prints.

Files in ``out``: ``<controller>.npz``, ``<controller>.csv`` and
``<controller>.summary.json`` per controller, ``summary.json`` (the
:func:`track_summary` document), the figures :data:`TRACK_FIGURES` as PNG
and ``trajectory.gif`` when animated.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence, Union

from quadmpc.experiments.config import TrackSettings
from quadmpc.experiments.names import PLANT_CONTROLLERS, TRACK_CONTROLLER_NAMES
from quadmpc.experiments.scenario import CGMRES_CONTROLLERS
from quadmpc.quadrotor.disturbances import Disturbance
from quadmpc.engine.interrupt import raise_if_interrupted
from quadmpc.engine.io import atomic_write_text, staged_directory, strict_json
from quadmpc.engine.progress import during
from quadmpc.quadrotor.results import ExitStatus, SimResult, compute_metrics

if TYPE_CHECKING:
    from quadmpc.quadrotor.references import Reference

# Nothing numerical beyond numpy at import: compare's and bench's settings import this module, and a
# refused option loads no CasADi (tests/test_cli_speed.py); the simulator loads where a run flies.

__all__ = [
    "TRACK_FIGURES",
    "TRACK_OUTPUTS",
    "PREFLIGHT_POINTS",
    "TrackRun",
    "check_start",
    "check_track_memory",
    "csv_start",
    "fly",
    "preflight",
    "run_label",
    "run_track",
    "scenario_title",
    "stop_if_interrupted",
    "summary_json",
    "track_summary",
    "track_table",
    "write_track",
]

PathLike = Union[str, "os.PathLike[str]"]

#: Figures written by ``track`` (keys of :data:`quadmpc.experiments.plotting.FIGURES`; paper figure numbers in the docs).
TRACK_FIGURES: tuple[str, ...] = (
    "trajectory_3d", "position_errors", "inputs", "velocities", "attitude", "update_times",
)  # fmt: skip


def fly(
    settings: TrackSettings,
    name: str,
    *,
    reference: Reference | None = None,
    disturbance: Disturbance | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> SimResult:
    """Fly the scenario of ``settings`` with controller ``name``.

    Parameters
    ----------
    settings : TrackSettings
        The scenario (N, k_max and the other controller settings apply to
        ``name``).
    name : str
        Controller name.
    reference : Reference, optional
        Already built reference (default ``settings.reference()``).
    disturbance : Disturbance, optional
        Gusts (default ``settings.disturbance()``).
    progress : callable, optional
        ``progress(k, K)`` after every update, passed to :func:`quadmpc.quadrotor.sim.simulate`.

    Returns
    -------
    SimResult
        Whatever its status; ``info`` carries the controller's description.

    Raises
    ------
    quadmpc.experiments.config.SettingError
        For an invalid combination of settings.
    quadmpc.engine.codegen.CompilerError
        If a native kernel cannot be built.
    """
    reference = reference if reference is not None else settings.reference()
    controller = settings.make_controller(name, reference)
    from quadmpc.quadrotor.sim import simulate

    return simulate(
        controller,
        reference,
        settings.make_plant(name),
        settings.flight.duration,
        x0=settings.initial_state(),
        disturbance=disturbance if disturbance is not None else settings.disturbance(),
        progress=progress,
        measurement=settings.flight.measurement(),
    )


def stop_if_interrupted(result: SimResult) -> SimResult:
    """``result``, unless Ctrl-C interrupted its flight: then KeyboardInterrupt with its message.

    ``bench`` and ``compare`` stop whole on Ctrl-C and write nothing (``track``
    keeps and writes the flights done, :func:`run_track`).
    """
    if result.status is ExitStatus.INTERRUPTED:
        raise KeyboardInterrupt(result.message)
    # A Ctrl-C that native code swallowed after the flight's last update.
    raise_if_interrupted()
    return result


def _vector(values: Any) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in values) + ")"


#: Most controller instants :func:`preflight` samples the reference at: a longer flight is checked at this many
#: instants spread evenly over it (the first and the last among them), so the check stays well under a second.
PREFLIGHT_POINTS = 100_000


def _preflight_times(settings: TrackSettings) -> Any:
    """The controller instants ``k·Δt`` that :func:`preflight` checks, s: all, or :data:`PREFLIGHT_POINTS` of them."""
    import numpy as np

    from quadmpc.engine.memory import updates_of

    period = settings.flight.update_period
    K = updates_of(settings.flight.duration, period)
    if K + 1 <= PREFLIGHT_POINTS:
        return period * np.arange(K + 1)
    return period * np.unique(np.round(np.linspace(0.0, K, PREFLIGHT_POINTS)))


def check_track_memory(settings: TrackSettings) -> None:
    """Refuse a ``track`` whose flights would not fit in memory (:func:`quadmpc.experiments.footprint.check_track`).

    Raises
    ------
    quadmpc.experiments.config.SettingError
        Key ``duration``: the estimate, the limit and what to lower (or a malformed
        ``QUADMPC_MEMORY_LIMIT``).
    """
    from quadmpc.experiments.config import SettingError
    from quadmpc.experiments.footprint import check_track

    try:
        check_track(settings)
    except ValueError as exc:
        raise SettingError("duration", str(exc)) from None


def preflight(settings: TrackSettings, reference: Reference) -> None:
    """Reject a scenario that cannot be flown, before anything is compiled.

    Checks that the flights fit in memory (:func:`check_track_memory`), then at every
    controller instant ``k·Δt`` of the flight (Δt the update period; at
    :data:`PREFLIGHT_POINTS` instants spread over a longer one): the
    reference is finite; the feed-forward force ``m (a_r + g e3)`` that the
    reference needs (true mass, paper §4.1) lies inside every controller's
    input box; and the start ``x0`` is within
    :data:`quadmpc.quadrotor.sim.DIVERGENCE_LIMIT` of the reference's start (farther,
    the simulator stops the run as diverged at once).

    Parameters
    ----------
    settings : TrackSettings
    reference : Reference
        ``settings.reference()``.

    Raises
    ------
    quadmpc.experiments.config.SettingError
        Key ``duration`` (:func:`check_track_memory`), ``x0``, ``reference_csv`` or
        ``trajectory``, saying what would be needed.
    """
    import numpy as np

    from quadmpc.experiments.config import SettingError
    from quadmpc.quadrotor.params import DIVERGENCE_LIMIT

    check_track_memory(settings)
    key = "reference_csv" if settings.reference_csv is not None else "trajectory"
    source = f"the reference {settings.reference_csv}" if settings.reference_csv is not None else (
        f"the {settings.trajectory} reference")
    times = _preflight_times(settings)
    with np.errstate(all="ignore"):
        try:
            sample = reference.evaluate(times)
        except (ValueError, OverflowError, FloatingPointError) as exc:
            raise SettingError(key, f"{source} is not finite: {str(exc).strip().splitlines()[0]} (are the "
                                    "waypoints within a sane range?)") from None
        bad = ~(np.all(np.isfinite(sample.p), axis=1) & np.all(np.isfinite(sample.v), axis=1)
                & np.all(np.isfinite(sample.a), axis=1) & np.isfinite(sample.yaw))
    if bad.any():
        t_bad = float(times[int(np.argmax(bad))])
        raise SettingError(key, f"{source} is not finite at t = {t_bad:g} s (position, velocity or "
                                "acceleration overflows: are the waypoints within a sane range?)")
    params = settings.plant_params()
    force = params.mass * (sample.a + np.array([0.0, 0.0, params.gravity]))
    for name in settings.controllers:
        if name in PLANT_CONTROLLERS:
            continue  # rotorpy's SE3 has no input box
        config = settings.controller_config(name, reference)
        lo, hi = np.asarray(config.u_min, dtype=float), np.asarray(config.u_max, dtype=float)
        excess = np.maximum(lo - force, force - hi)  # > 0 outside the box, N
        if np.any(excess > 0.0):
            k, axis = np.unravel_index(int(np.argmax(excess)), excess.shape)
            raise SettingError(key, (
                f"{source} needs a force m(a_r + g e3) of {force[k, axis]:.4g} N on axis {'xyz'[axis]} at "
                f"t = {times[k]:g} s, outside the input box [{lo[axis]:g}, {hi[axis]:g}] N of {name}: "
                "slow it down or enlarge the box"))
    check_start(settings, sample.p[0])


def csv_start(settings: TrackSettings) -> Any:
    """The position of a CSV reference at t = 0 from the file's rows alone, before any spline is built.

    Returns
    -------
    numpy.ndarray, shape (3,), or None
        The first waypoint, m, when it is at ``t >= 0`` (the reference holds it
        before); None without a CSV or when t = 0 falls inside the spline.

    Raises
    ------
    quadmpc.experiments.config.SettingError
        Key ``reference_csv``: the file is unreadable or invalid.
    """
    from quadmpc.experiments.config import SettingError
    from quadmpc.quadrotor.references.csv_file import read_waypoints

    if settings.reference_csv is None:
        return None
    try:
        rows = read_waypoints(settings.reference_csv)
    except ValueError as exc:
        raise SettingError("reference_csv", str(exc).strip().splitlines()[0]) from None
    return rows.positions[0].copy() if rows.times[0] >= 0.0 else None


def check_start(settings: TrackSettings, start: Any) -> None:
    """Refuse ``x0`` farther than :data:`~quadmpc.quadrotor.params.DIVERGENCE_LIMIT` from ``start`` (3,), m.

    ``start`` is the reference's position at t = 0.

    Raises
    ------
    quadmpc.experiments.config.SettingError
        Key ``x0``, naming the distance and the limit.
    """
    import numpy as np

    from quadmpc.experiments.config import SettingError
    from quadmpc.quadrotor.params import DIVERGENCE_LIMIT

    here = np.asarray(settings.x0, dtype=float)
    there = np.asarray(start, dtype=float)
    diff = here - there
    scale = float(np.max(np.abs(diff)))
    distance = scale * float(np.linalg.norm(diff / scale)) if scale > 0.0 else 0.0
    if not math.isfinite(distance) or distance > DIVERGENCE_LIMIT:
        raise SettingError("x0", (
            f"x0 = {_vector(here)} m is {distance:.4g} m from the reference start {_vector(there)} m; "
            f"a run whose position error exceeds {DIVERGENCE_LIMIT:g} m is stopped as diverged, "
            f"so start within {DIVERGENCE_LIMIT:g} m of it"))


def run_label(settings: TrackSettings, name: str) -> str:
    """``improved (N=10, kmax=5)``: the controller with only the settings that apply to it."""
    if name in CGMRES_CONTROLLERS:
        horizon = "adaptive N from " if settings.adaptive and name != "mcgmres" else "N="
        return f"{name} ({horizon}{settings.flight.horizon}, kmax={settings.flight.kmax})"
    if name == "se3":
        return "se3 (rotorpy's SE3Control, 1 kHz)"
    return name if name == "smc" else f"{name} (N={settings.flight.horizon})"


@dataclasses.dataclass(frozen=True)
class TrackRun:
    """The flights of one ``track`` scenario.

    Attributes
    ----------
    settings : TrackSettings
    results : mapping controller name -> SimResult
        In flight order, the main controller first. After an interrupted
        flight the later controllers are not flown.
    """

    settings: TrackSettings
    results: Mapping[str, SimResult]
    reference: Reference | None = None

    @property
    def waypoints(self) -> Any:
        """Waypoint positions (n, 3), m, of a CSV reference; None for an analytic one."""
        positions = getattr(self.reference, "positions", None)
        return None if positions is None else [list(p) for p in positions]

    @property
    def interrupted(self) -> str | None:
        """Name of the controller whose flight was interrupted (Ctrl-C), else None."""
        for name, result in self.results.items():
            if result.status is ExitStatus.INTERRUPTED:
                return name
        return None

    @property
    def failed(self) -> dict[str, SimResult]:
        """The runs that did not reach their end (status other than ``ok`` and ``constraint_violated``)."""
        return {name: r for name, r in self.results.items() if not r.status.reached_end}


def run_track(
    settings: TrackSettings,
    *,
    reference: Reference | None = None,
    on_start: Callable[[str], Any] | None = None,
    on_done: Callable[[str, SimResult], Any] | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> TrackRun:
    """Fly every controller of ``settings`` on its scenario.

    Parameters
    ----------
    settings : TrackSettings
    reference : Reference, optional
        Already built (and validated) reference, default ``settings.reference()``.
    on_start, on_done : callable, optional
        ``on_start(name)`` before and ``on_done(name, result)`` after each flight.
    progress : callable, optional
        ``progress(k, K)`` after every update (see :func:`fly`).

    Returns
    -------
    TrackRun
        Flying stops at the first interrupted run.
    """
    reference = reference if reference is not None else settings.reference()
    results: dict[str, SimResult] = {}
    for name in settings.controllers:
        if on_start is not None:
            on_start(name)
        result = fly(settings, name, reference=reference, progress=progress)
        results[name] = result
        if on_done is not None:
            on_done(name, result)
        if result.status is ExitStatus.INTERRUPTED:
            break
    return TrackRun(settings=settings, results=results, reference=reference)


def track_summary(run: TrackRun, out: PathLike | None) -> dict[str, Any]:
    """The ``summary.json`` (and ``--json``) document.

    The main controller's metrics (:func:`~quadmpc.quadrotor.results.compute_metrics`) sit at the top level, every run's
    (with its status and message) under ``runs``; ``status`` is the first
    failed run's status, else ``ok``; ``main_status`` the main controller's. Every run's ``vehicles`` are the
    plant's and the controller's model vehicle (:class:`~quadmpc.quadrotor.vehicle.Vehicle` descriptions).
    """
    runs = {}
    for name, r in run.results.items():
        with during(f"computing the metrics of {name} ({len(r):,} samples)"):
            metrics = compute_metrics(r)
        runs[name] = {"controller": name, "status": r.status.value, "message": r.message, **{
            k: v for k, v in metrics.items() if k != "status"},
            "vehicles": {"plant": r.info.get("plant_vehicle"), "model": r.info.get("model_vehicle")},
            "max_force_box_violation_N": max(r.violations.values(), default=0.0)}
    main = runs[run.settings.controller]
    bad = [r for r in runs.values() if r["status"] != "ok"]
    return {
        **main,
        "status": bad[0]["status"] if bad else "ok",
        "main_status": main["status"],
        "settings": run.settings.to_dict(),
        "out": None if out is None else str(out),
        "runs": runs,
    }


def scenario_title(settings: TrackSettings) -> str:
    """A short description of the scenario for figure titles: ``lissajous, rigid plant, 30 s``."""
    reference = (Path(settings.reference_csv).name if settings.reference_csv is not None else settings.trajectory)
    parts = [reference, f"{settings.flight.plant} plant", f"{settings.flight.duration:g} s"]
    if settings.wind != "none":
        parts.append(f"{settings.wind} gusts")
    if settings.mass_scale != 1.0 or settings.inertia_scale != 1.0:
        parts.append(f"mass ×{settings.mass_scale:g}, inertia ×{settings.inertia_scale:g}")
    return ", ".join(parts)


def summary_json(summary: Mapping[str, Any]) -> str:
    """``summary`` as strict JSON text (non-finite numbers become null), newline-terminated."""
    return json.dumps(strict_json(summary), indent=2, allow_nan=False) + "\n"


def _fmt(value: Any, scale: float = 1.0, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value * scale:.{digits}f}"


def _table(rows: Sequence[Sequence[str]], header: Sequence[str]) -> str:
    """A plain aligned text table."""
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows)]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(header, widths)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines)


def track_table(summary: Mapping[str, Any]) -> str:
    """A plain text table of the runs of a :func:`track_summary`, one row per controller."""
    rows = []
    for name, m in summary["runs"].items():
        rows.append([
            name, m["status"], _fmt(m["rmse_m"], 1e3), _fmt(m["rmse_after_5s_m"], 1e3),
            _fmt(m["closed_loop_cost"], 1.0, 3), _fmt(m["fallback_rate"], 100.0, 1),
            _fmt(m["median_update_us"], 1.0, 1), _fmt(m["p99_update_us"], 1.0, 1),
            _fmt(m["max_update_us"], 1.0, 1), str(m["bound_violations"]),
            f"{m.get('max_force_box_violation_N', 0.0):.3g}",
        ])
    header = ["controller", "status", "RMSE[mm]", "RMSE>5s[mm]", "cost", "fallback[%]",
              "median[us]", "p99[us]", "max[us]", "violations", "max violation[N]"]
    return _table(rows, header)


#: Files an earlier ``track`` may have written into the folder: a new one replaces or removes them.
TRACK_OUTPUTS: tuple[str, ...] = tuple(
    f"{name}{suffix}" for name in TRACK_CONTROLLER_NAMES for suffix in (".npz", ".csv", ".summary.json")
) + tuple(f"{name}.png" for name in TRACK_FIGURES) + ("summary.json", "trajectory.gif")


def write_track(
    run: TrackRun,
    out: PathLike,
    summary: Mapping[str, Any],
    *,
    animate: bool = False,
    json_path: PathLike | None = None,
    animate_progress: Callable[[int, int], Any] | None = None,
) -> Path:
    """Write the results, figures and summary of ``run`` into the folder ``out``.

    Everything goes into a staged sibling folder that replaces ``out`` only
    when complete (:func:`quadmpc.engine.io.staged_directory`). In an existing
    ``out`` the files of an earlier ``track`` (:data:`TRACK_OUTPUTS`: e.g.
    the results of a ``--compare`` controller not flown this time) are
    removed, other files are kept. ``json_path`` (the summary once more,
    written atomically) is written last inside the staging, so a failure there
    leaves ``out`` as it was.

    Parameters
    ----------
    run : TrackRun
    out : str or os.PathLike
    summary : mapping
        The :func:`track_summary` document.
    animate : bool
        Also write ``trajectory.gif`` of the main controller.
    json_path : str or os.PathLike, optional
        Another file receiving the summary.
    animate_progress : callable, optional
        ``progress(k, K)`` after every animation frame.

    Returns
    -------
    pathlib.Path
        ``out``.
    """
    from quadmpc.experiments.animation import animate_trajectory
    from quadmpc.experiments.plotting import write_figures
    from quadmpc.quadrotor.results import save_csv, save_npz, save_summary_json

    raise_if_interrupted()  # nothing is written after a Ctrl-C, even one native code swallowed
    out = Path(out)
    text = summary_json(summary)
    main = run.settings.controller
    with staged_directory(out, clean=TRACK_OUTPUTS) as stage:
        loud = False  # whether the files were reported: then the figures are too, at once, not after a quiet second
        for name, result in run.results.items():
            # A long run's files take seconds each: a line a second on stderr (nothing for a short one).
            with during(f"writing {name}.npz ({len(result):,} samples)") as wrote:
                save_npz(result, stage / f"{name}.npz")
            loud = loud or wrote.lines > 0
            with during(f"writing {name}.csv ({len(result):,} rows)") as wrote:
                save_csv(result, stage / f"{name}.csv")
            loud = loud or wrote.lines > 0
            save_summary_json(result, stage / f"{name}.summary.json")
        drawing = f"drawing the figures of {len(run.results)} run(s)"
        if loud:
            logging.getLogger("quadmpc.progress").info(drawing + " ...")
        with during(drawing) as drawn:
            write_figures(run.results, stage, TRACK_FIGURES, subtitle=scenario_title(run.settings), progress=drawn,
                          waypoints=run.waypoints)
        if animate:
            animate_trajectory(run.results[main], stage / "trajectory.gif", title=main, progress=animate_progress)
        atomic_write_text(stage / "summary.json", text)
        # Last chance before the staged folder replaces ``out``: a Ctrl-C during the writing.
        raise_if_interrupted()
        if json_path is not None:
            atomic_write_text(json_path, text)
    return out
