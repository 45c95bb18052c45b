"""Figures of the paper's experiments, from :class:`~quadmpc.quadrotor.results.SimResult` s.

Every function takes one result, a sequence of results or a mapping
``label -> result`` (for comparisons) and returns a
:class:`matplotlib.figure.Figure`. Figures are built as plain ``Figure``
objects, never through ``pyplot``: no global figure registry, no GUI, no
``plt.show()``; this works headless and in worker processes. Save them with
:func:`save_figure` (atomic).

=========================  ================================================
function                   paper
=========================  ================================================
plot_trajectory_3d         Figs. 3 and 6: 3-D paths, reference in black
plot_inputs                Figs. 4 and 7: u_x, u_y, u_z with bounds dashed
plot_position_errors       Figs. 5 and 8: e_x, e_y, e_z and ‖e‖ on a log scale
plot_velocities            Fig. 9: velocities against the reference
plot_attitude              Figs. 10-12: Θ_d − Θ and Euler rates
plot_update_times          Table 1: distribution of the update wall time
=========================  ================================================

The video (an animated 3-D flight, GIF) is
:func:`quadmpc.experiments.animation.animate_trajectory`; what the figures
share (colours and line styles per run, gust shading, y ranges set by the
runs that reached their end, the legend and notes above the axes, a
cross where a run stopped early) is :mod:`quadmpc.experiments.figure_style`.
A line of more than :data:`~quadmpc.experiments.figure_style.MAX_LINE_POINTS`
samples is drawn through the extremes of short buckets of it (spikes stay, a
long run draws as fast as a short one); y ranges and end markers use every sample.
``plot_inputs`` zooms on the settled part (after ``settle`` s) when the first
seconds' spikes would otherwise hide it, and says so above the axes.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence, Union

import numpy as np
from matplotlib.figure import Figure

from quadmpc.engine.io import atomic_path
from quadmpc.engine.validation import Int, Real
from quadmpc.experiments.figure_style import (
    AXIS_NAMES, EULER_NAMES, REFERENCE_STYLE, Results, as_mapping, few_ticks, figure_legend, finish_time_axes,
    mark_ends, new_figure, padded_limits, run_color, run_style, scale_runs, set_ylim, shade_gusts, thin_index,
    time_grid,
)
from quadmpc.quadrotor.results import SimResult

__all__ = [
    "FIGURES",
    "FIGURE_TITLES",
    "plot_attitude",
    "plot_inputs",
    "plot_position_errors",
    "plot_trajectory_3d",
    "plot_update_times",
    "plot_velocities",
    "save_figure",
    "write_figures",
]

PathLike = Union[str, "os.PathLike[str]"]

# ------------------------------------------------------------------------ figures
def plot_trajectory_3d(
    results: Results,
    *,
    title: str | None = None,
    show_reference: bool = True,
    waypoints: Any = None,
) -> Figure:
    """3-D flight paths with the reference in black (paper Figs. 3 and 6).

    Parameters
    ----------
    results : SimResult, sequence of SimResult or mapping label -> SimResult
    title : str, optional
    show_reference : bool, default True
        Draw the reference position of the first run (black, dashed).
    waypoints : array_like, shape (n, 3), optional
        Waypoints of a CSV reference, m: marked with crosses.

    Returns
    -------
    matplotlib.figure.Figure
        One 3-D axes, positions in m. Its box is set by the reference, the
        waypoints and the runs that reached their end (when some did not).
    """
    runs = as_mapping(results)
    fig = new_figure((7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.04, top=0.9)
    paths = []
    for i, (label, res) in enumerate(runs.items()):
        p = res.p[thin_index(res.p)]
        paths.append(ax.plot(p[:, 0], p[:, 1], p[:, 2], label=label, **run_style(i))[0])
        if len(res):
            ax.scatter(p[:1, 0], p[:1, 1], p[:1, 2], color=run_color(i), marker="o", s=20)
    first = next(iter(runs.values()))
    boxes = [first.ref_p] if show_reference else []
    if show_reference:
        # Drawn last so that runs tracking it closely do not hide it.
        ref = first.ref_p[thin_index(first.ref_p)]
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], label="reference", **REFERENCE_STYLE)
    if waypoints is not None:
        wp = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        ax.scatter(wp[:, 0], wp[:, 1], wp[:, 2], color="black", marker="x", s=40, label="waypoints",
                   depthshade=False)
        boxes.append(wp)
    scaled = scale_runs(runs)
    if len(scaled) < len(runs) or boxes:
        points = [r.p for r in scaled] + boxes
        for j, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            lim = padded_limits([pts[:, j] for pts in points if len(pts)])
            if lim is not None:
                setter(*lim)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    few_ticks(ax.xaxis, ax.yaxis, ax.zaxis)
    stopped = [(i, res) for i, res in enumerate(runs.values()) if not res.status.reached_end and len(res)]
    box = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    labelled = False
    for i, res in stopped:
        # 3-D axes do not clip: the part of the path outside the box is left out, and the cross marks
        # where the run stopped (on the box's face when it stopped outside).
        p = res.p[thin_index(res.p)].copy()
        p[np.any((p < box[:, 0]) | (p > box[:, 1]), axis=1)] = np.nan
        paths[i].set_data_3d(p[:, 0], p[:, 1], p[:, 2])
        finite = res.p[np.all(np.isfinite(res.p), axis=1)]
        if not len(finite):
            continue
        end = np.clip(finite[-1], box[:, 0], box[:, 1])
        ax.scatter(end[:1], end[1:2], end[2:], color=run_color(i), marker="X", s=70, edgecolors="black",
                   depthshade=False, label=None if labelled else f"run stopped ({res.status.value})")
        labelled = True
    figure_legend(ax, title)
    return fig


def _thinned(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` of one line as drawn: a long series thinned to its extremes (:func:`thin_index`)."""
    index = thin_index(y)
    return t[index], y[index]


def _time_series(runs: Mapping[str, SimResult], values: Any) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """Per axis j, the (t, values(res)[:, j]) of the runs that set the scale."""
    scaled = scale_runs(runs)
    data = [(r.t, values(r)) for r in scaled]
    return [[(t, v[:, j]) for t, v in data] for j in range(3)]


def plot_position_errors(results: Results, *, title: str | None = None, after: float = 5.0) -> Figure:
    """Position errors ``e = p − p_r`` per axis and ``‖e‖`` on a log scale against time (Figs. 5 and 8).

    The start offset (tenths of a metre) sets the linear axes, so the
    millimetre differences after the start-up only show on the log panel;
    the RMS of ``‖e‖`` over ``t >= after`` of each run is noted under the legend.

    Parameters
    ----------
    results : SimResult, sequence or mapping label -> SimResult
    title : str, optional
    after : float, default 5
        Start of the after-start-up window, s (marked on the log panel): the
        window of the summary's ``rmse_after_5s_m``.

    Returns
    -------
    matplotlib.figure.Figure
        Four stacked axes: e_x, e_y, e_z in m and ‖e‖ in mm (log), t in s.
    """
    after = Real(lo=0.0, unit="s").check("after", after)
    runs = as_mapping(results)
    fig, axes = time_grid(4)
    for i, (label, res) in enumerate(runs.items()):
        err = res.position_error
        for j in range(3):
            axes[j, 0].plot(*_thinned(res.t, err[:, j]), label=label, **run_style(i))
        axes[3, 0].plot(*_thinned(res.t, 1e3 * np.linalg.norm(err, axis=1)), label=label, **run_style(i))
    series = _time_series(runs, lambda r: r.position_error)
    for j, name in enumerate(AXIS_NAMES):
        axes[j, 0].axhline(0.0, color="black", linewidth=0.6)
        axes[j, 0].set_ylabel(f"e_{name} [m]")
        set_ylim(axes[j, 0], series[j], extra=(0.0,))
        mark_ends(axes[j, 0], runs, lambda r: r.position_error, j, label=j == 0)
    log_ax = axes[3, 0]
    log_ax.set_yscale("log")
    log_ax.set_ylabel("‖e‖ [mm]")
    norms = [1e3 * np.linalg.norm(r.position_error, axis=1) for r in scale_runs(runs)]
    positive = [n[np.isfinite(n) & (n > 0)] for n in norms]
    positive = [n for n in positive if n.size]
    if positive:
        # Four decades below the largest error at most: exact zeros and round-off would squash the rest.
        hi = max(float(n.max()) for n in positive)
        lo = max(min(float(n.min()) for n in positive), hi * 1e-4)
        log_ax.set_ylim(lo / 1.5, hi * 1.5)
    mark_ends(log_ax, runs, lambda r: 1e3 * np.linalg.norm(r.position_error, axis=1))
    shade_gusts(axes[:, 0], runs)
    rms = {label: _rms_after(res, after) for label, res in runs.items()}
    note = None
    if any(np.isfinite(v) for v in rms.values()):
        log_ax.axvline(after, color="0.3", linestyle=":", linewidth=1.0)
        note = f"RMS of ‖e‖ over t ≥ {after:g} s (dotted line): " + ", ".join(
            f"{label} {value:.2f} mm" for label, value in rms.items() if np.isfinite(value))
    finish_time_axes(axes, title, note=note)
    return fig


def _rms_after(res: SimResult, after: float) -> float:
    """RMS of ``‖p − p_r‖`` over the finite samples at ``t >= after``, mm (as the summary's, NaN if none)."""
    norm = np.linalg.norm(res.position_error, axis=1)
    late = np.isfinite(norm) & (res.t >= after - 1e-9)
    return float(1e3 * np.sqrt(np.mean(norm[late] ** 2))) if late.any() else float("nan")


def plot_inputs(results: Results, *, title: str | None = None, settle: float | None = 2.0) -> Figure:
    """Commanded world force per axis with the input bounds dashed (Figs. 4 and 7).

    The input is drawn as a staircase (held over each control period).

    Parameters
    ----------
    results : SimResult, sequence or mapping label -> SimResult
    title : str, optional
    settle : float or None, default 2
        Time, s, after which the start-up transient is over: when the inputs
        before it span more than 3 times the range after it, each axis is
        zoomed on ``t >= settle`` (the clipped spikes are noted in the axes).
        None: always the whole range.

    Returns
    -------
    matplotlib.figure.Figure
        Three stacked axes (u_x, u_y, u_z in N, t in s).
    """
    runs = as_mapping(results)
    fig, axes = time_grid(3)
    bound_lines: dict[tuple[int, float], Any] = {}
    for i, (label, res) in enumerate(runs.items()):
        for j in range(3):
            ax = axes[j, 0]
            ax.step(*_thinned(res.t, res.u[:, j]), where="post", label=label, **run_style(i))
            for bound in (res.u_min, res.u_max):
                # Draw each distinct bound once, in grey, however many runs share it.
                if bound is not None and (j, float(bound[j])) not in bound_lines:
                    bound_lines[(j, float(bound[j]))] = ax.axhline(bound[j], color="0.4", linestyle="--",
                                                                   linewidth=1.0)
    series = _time_series(runs, lambda r: r.u)
    zoomed = []
    for j, name in enumerate(AXIS_NAMES):
        axes[j, 0].set_ylabel(f"u_{name} [N]")
        if set_ylim(axes[j, 0], series[j], settle=settle):
            zoomed.append(f"u_{name}")
        mark_ends(axes[j, 0], runs, lambda r: r.u, j, label=j == 0)
    # Only bounds inside the y range shown are named in the legend; the others are noted.
    hidden = []
    labelled = False
    for (j, level), line in bound_lines.items():
        lo, hi = sorted(axes[j, 0].get_ylim())
        if lo <= level <= hi:
            if not labelled:
                line.set_label("bounds")
                labelled = True
        else:
            hidden.append(f"u_{AXIS_NAMES[j]} {level:g}")
    notes = []
    if zoomed:
        notes.append(f"{', '.join(zoomed)}: y range of t ≥ {settle:g} s, start-up spikes clipped")
    if hidden:
        notes.append(f"bounds off the axes [N]: {', '.join(hidden)}")
    shade_gusts(axes[:, 0], runs)
    finish_time_axes(axes, title, note="; ".join(notes) or None)
    return fig


def plot_velocities(results: Results, *, title: str | None = None) -> Figure:
    """Velocities per axis against the reference velocity in black (Fig. 9).

    Returns
    -------
    matplotlib.figure.Figure
        Three stacked axes (v_x, v_y, v_z in m/s, t in s).
    """
    runs = as_mapping(results)
    fig, axes = time_grid(3)
    first = next(iter(runs.values()))
    for i, (label, res) in enumerate(runs.items()):
        for j in range(3):
            axes[j, 0].plot(*_thinned(res.t, res.v[:, j]), label=label, **run_style(i))
    for j in range(3):
        axes[j, 0].plot(*_thinned(first.t, first.ref_v[:, j]), label="reference", **REFERENCE_STYLE)
    series = _time_series(runs, lambda r: r.v)
    for j, name in enumerate(AXIS_NAMES):
        axes[j, 0].set_ylabel(f"v_{name} [m/s]")
        set_ylim(axes[j, 0], series[j] + [(first.t, first.ref_v[:, j])])
        mark_ends(axes[j, 0], runs, lambda r: r.v, j, label=j == 0)
    shade_gusts(axes[:, 0], runs)
    finish_time_axes(axes, title)
    return fig


def plot_attitude(
    results: Results, *, degrees: bool = True, title: str | None = None
) -> Figure:
    """Attitude errors ``Θ_d − Θ`` and Euler rates per axis (Figs. 10-12).

    Parameters
    ----------
    results : SimResult, sequence or mapping label -> SimResult
    degrees : bool, default True
        Plot in degrees (deg, deg/s) rather than rad, rad/s.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        A 3 × 2 grid: left column the errors of φ, θ, ψ (wrapped to ±180°),
        right column their rates.
    """
    runs = as_mapping(results)
    scale, unit = (180.0 / np.pi, "deg") if degrees else (1.0, "rad")
    fig, axes = time_grid(3, 2)
    for i, (label, res) in enumerate(runs.items()):
        err = res.attitude_error * scale
        rate = res.euler_rate * scale
        for j in range(3):
            axes[j, 0].plot(*_thinned(res.t, err[:, j]), label=label, **run_style(i))
            axes[j, 1].plot(*_thinned(res.t, rate[:, j]), label=label, **run_style(i))
    errors = _time_series(runs, lambda r: r.attitude_error * scale)
    rates = _time_series(runs, lambda r: r.euler_rate * scale)
    for j, name in enumerate(EULER_NAMES):
        axes[j, 0].set_ylabel(f"{name}_d − {name} [{unit}]")
        axes[j, 1].set_ylabel(f"d{name}/dt [{unit}/s]")
        set_ylim(axes[j, 0], errors[j], extra=(0.0,))
        set_ylim(axes[j, 1], rates[j], extra=(0.0,))
        mark_ends(axes[j, 0], runs, lambda r: r.attitude_error * scale, j, label=j == 0)
        mark_ends(axes[j, 1], runs, lambda r: r.euler_rate * scale, j)
    shade_gusts(axes.ravel(), runs)
    finish_time_axes(axes, title, note=_sampling_note(next(iter(runs.values()))))
    return fig


def _sampling_note(res: SimResult) -> str:
    """How the attitude is sampled: at the controller instants only (the inner loop's samples are not kept)."""
    dt = res.info.get("dt")
    if not isinstance(dt, (int, float)) or isinstance(dt, bool) or not dt > 0:
        steps = np.diff(res.t)
        dt = float(np.median(steps)) if steps.size else float("nan")
    plant = res.info.get("plant")
    inner = plant.get("inner_dt") if isinstance(plant, Mapping) else None
    inner_text = (f" by the inner loop at {1.0 / inner:g} Hz" if isinstance(inner, (int, float))
                  and not isinstance(inner, bool) and inner > 0 else "")
    rate = f" ({1.0 / dt:g} Hz)" if np.isfinite(dt) and dt > 0 else ""
    return (f"sampled at the controller instants, every {dt:g} s{rate}: transients damped{inner_text} "
            "within a period are not shown")


def plot_update_times(
    results: Results, *, bins: int = 50, log: bool = True, title: str | None = None
) -> Figure:
    """Histogram of the controller update wall time, µs, per controller.

    Parameters
    ----------
    results : SimResult, sequence or mapping label -> SimResult
    bins : int, default 50
        Number of bins, ``>= 1``, shared by all runs.
    log : bool, default True
        Logarithmic time axis with log-spaced bins (update times of different
        controllers differ by orders of magnitude).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        One axes; the median of each run is marked by a vertical line.
    """
    Int(lo=1).check("bins", bins)
    runs = as_mapping(results)
    fig = new_figure((7.0, 4.5))
    ax = fig.add_subplot()
    samples = {label: res.records.update_ns[res.records.update_ns > 0] / 1e3 for label, res in runs.items()}
    everything = np.concatenate([s for s in samples.values()] + [np.zeros(0)])
    if everything.size == 0:
        ax.text(0.5, 0.5, "no controller updates recorded", ha="center", va="center",
                transform=ax.transAxes)
    else:
        lo, hi = float(everything.min()), float(everything.max())
        if log:
            edges = np.geomspace(lo, hi * (1.0 + 1e-9), bins + 1) if hi > lo else np.array([lo / 1.1, lo * 1.1])
            ax.set_xscale("log")
        else:
            edges = np.linspace(lo, hi, bins + 1) if hi > lo else np.array([lo - 0.5, lo + 0.5])
        for i, (label, us) in enumerate(samples.items()):
            if us.size == 0:
                continue
            ax.hist(us, bins=edges, color=run_color(i), alpha=0.5,
                    label=f"{label} (median {np.median(us):.1f} µs)")
            ax.axvline(float(np.median(us)), color=run_color(i), linewidth=1.2)
    ax.set_xlabel("update time [µs]")
    ax.set_ylabel("updates")
    ax.grid(True, alpha=0.3)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.13)
    figure_legend(ax, title)
    return fig


# ------------------------------------------------------------------------- output
def save_figure(fig: Figure, path: PathLike, *, dpi: int = 150) -> Path:
    """Save ``fig`` atomically; the format follows the extension (default PNG).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        ``.png``, ``.pdf``, ``.svg``... (no extension: PNG). Parent
        directories are created.
    dpi : int, default 150
        Resolution of raster formats, dots per inch.

    Returns
    -------
    pathlib.Path
    """
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or "png"
    # PNG: zlib level 3 instead of 6 encodes in about half the time for ~25 % larger files.
    extra = {"pil_kwargs": {"compress_level": 3}} if fmt == "png" else {}
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi, **extra)
    return target


def write_figures(
    results: Mapping[str, SimResult],
    directory: PathLike,
    names: Sequence[str],
    prefix: str = "",
    *,
    subtitle: str | None = None,
    waypoints: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Draw and save the figures ``names`` (keys of :data:`FIGURES`) of ``results``.

    Parameters
    ----------
    results : mapping label -> SimResult
    directory : str or os.PathLike
        Folder of the PNG files ``<prefix><name>.png`` (written atomically).
    names : sequence of str
        Keys of :data:`FIGURES`.
    prefix : str
        File name prefix.
    subtitle : str, optional
        Appended to each figure's title (:data:`FIGURE_TITLES`), e.g. the scenario.
    waypoints : array_like, shape (n, 3), optional
        CSV waypoints, m, marked in the 3-D figure.
    progress : callable, optional
        ``progress(done, total)`` after each figure (a :class:`~quadmpc.engine.progress.Heartbeat`).

    Returns
    -------
    list of pathlib.Path
    """
    paths = []
    for done, name in enumerate(names, start=1):
        title = FIGURE_TITLES[name] + (f" — {subtitle}" if subtitle else "")
        extra = {"waypoints": waypoints} if name == "trajectory_3d" and waypoints is not None else {}
        fig = FIGURES[name](dict(results), title=title, **extra)
        paths.append(save_figure(fig, Path(directory) / f"{prefix}{name}.png"))
        fig.clear()
        if progress is not None:
            progress(done, len(names))
    return paths


#: Figure makers by file stem (``trajectory_3d`` -> ``trajectory_3d.png``).
FIGURES: Mapping[str, Callable[..., Figure]] = MappingProxyType({
    "trajectory_3d": plot_trajectory_3d,
    "position_errors": plot_position_errors,
    "inputs": plot_inputs,
    "velocities": plot_velocities,
    "attitude": plot_attitude,
    "update_times": plot_update_times,
})

#: Title of each figure of :data:`FIGURES` (with the paper's figure numbers).
FIGURE_TITLES: Mapping[str, str] = MappingProxyType({
    "trajectory_3d": "3-D trajectory (paper Figs. 3, 6)",
    "position_errors": "Position error p − p_r (Figs. 5, 8)",
    "inputs": "Inputs: commanded world force (Figs. 4, 7)",
    "velocities": "Velocities (Fig. 9)",
    "attitude": "Attitude error Θ_d − Θ and Euler rates (Figs. 10–12)",
    "update_times": "Time per controller update",
})
