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
plot_position_errors       Figs. 5 and 8: e_x, e_y, e_z
plot_velocities            Fig. 9: velocities against the reference
plot_attitude              Figs. 10-12: Θ_d − Θ and Euler rates
plot_update_times          Table 1: distribution of the update wall time
animate_trajectory         the video: an animated 3-D flight (GIF)
=========================  ================================================

Gust intervals found in ``info["disturbance"]["gusts"]`` are shaded in the
time plots. Each run gets its own colour *and* line style (the first one
widest), so runs that overlap stay visible. The y range of a time plot is
set by the runs that reached their end when some did not (a diverged run
does not squash the others), and ``plot_inputs`` zooms on the settled part
(after ``settle`` s) when the first seconds' spikes would otherwise hide it.
Figures use a fixed layout (no constrained layout: it cost most of the
rendering time) with the legend above the axes.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence, Union

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from quadmpc.engine.io import atomic_path
from quadmpc.quadrotor.results import ExitStatus, SimResult

__all__ = [
    "FIGURES",
    "FIGURE_TITLES",
    "animate_trajectory",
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
Results = Union[SimResult, Sequence[SimResult], Mapping[str, SimResult]]

_AXIS_NAMES = ("x", "y", "z")
_EULER_NAMES = ("φ", "θ", "ψ")
_REFERENCE_STYLE = MappingProxyType({"color": "black", "linestyle": "--", "linewidth": 1.0, "zorder": 3})
# Line styles and widths of successive runs: the first drawn widest, so an overlapping later run stays visible on it.
_LINESTYLES = ("-", "--", "-.", ":")
_LINEWIDTHS = (2.4, 1.7, 1.3, 1.1)
#: Inches kept above the axes of a time plot for the title and the legend.
_TOP_INCHES = 0.85


# --------------------------------------------------------------------------- helpers
def _label_of(result: SimResult, index: int) -> str:
    """A legend label from ``info`` (controller name), else ``run <index>``."""
    for key in ("controller", "controller_name", "name"):
        value = result.info.get(key)
        if isinstance(value, str) and value:
            return value
    return f"run {index}"


def _as_mapping(results: Results) -> dict[str, SimResult]:
    """Normalise the accepted inputs to an ordered ``{label: result}``."""
    if isinstance(results, SimResult):
        return {_label_of(results, 0): results}
    if isinstance(results, Mapping):
        out = dict(results)
    else:
        out = {}
        for i, res in enumerate(results):
            label = _label_of(res, i)
            if label in out:  # two runs of the same controller: keep both
                label = f"{label} ({i})"
            out[label] = res
    if not out:
        raise ValueError("plotting needs at least one SimResult, got none")
    for label, res in out.items():
        if not isinstance(res, SimResult):
            raise ValueError(f"result {label!r} is a {type(res).__name__}, not a SimResult")
    return out


def _new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize)
    # An explicit Agg canvas: rendering never depends on the pyplot backend.
    FigureCanvasAgg(fig)
    return fig


def _color(i: int) -> str:
    # "C<i>" cycles through the active colour cycle; black is kept for the reference.
    return f"C{i % 10}"


def _style(i: int) -> dict[str, Any]:
    """Colour, line style and width of run ``i``."""
    return {"color": _color(i), "linestyle": _LINESTYLES[i % len(_LINESTYLES)],
            "linewidth": _LINEWIDTHS[min(i, len(_LINEWIDTHS) - 1)]}


def _scale_runs(runs: Mapping[str, SimResult]) -> list[SimResult]:
    """The runs whose data set the axis ranges: those that reached their end, if some did not."""
    ok = [r for r in runs.values() if r.status is ExitStatus.OK]
    return ok if ok and len(ok) < len(runs) else list(runs.values())


def _limits(values: Sequence[np.ndarray], pad: float = 0.08) -> tuple[float, float] | None:
    """Padded (low, high) of the finite entries of ``values``, or None."""
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if v.size]
    if not finite:
        return None
    lo = min(float(v.min()) for v in finite)
    hi = max(float(v.max()) for v in finite)
    span = hi - lo
    margin = pad * span if span > 0 else max(abs(hi), 1e-3) * 0.1
    return lo - margin, hi + margin


def _set_ylim(ax: Axes, series: Sequence[tuple[np.ndarray, np.ndarray]], settle: float | None = None,
              extra: Sequence[float] = ()) -> bool:
    """Set the y range of ``ax`` from ``series`` = [(t, y), ...] (plus the values ``extra``).

    With ``settle``, the range comes from the samples at ``t >= settle``
    when the whole series spans more than 3 times that (start-up spikes);
    returns whether it zoomed so.
    """
    whole = _limits([y for _, y in series] + [np.asarray(extra, dtype=float)])
    if whole is None:
        return False
    zoomed = False
    if settle is not None:
        settled = _limits([y[t >= settle] for t, y in series] + [np.asarray(extra, dtype=float)], pad=0.15)
        if settled is not None and (whole[1] - whole[0]) > 3.0 * (settled[1] - settled[0]):
            whole, zoomed = settled, True
    ax.set_ylim(*whole)
    return zoomed


def _gust_intervals(result: SimResult) -> list[tuple[float, float]]:
    dist = result.info.get("disturbance")
    gusts = dist.get("gusts", []) if isinstance(dist, Mapping) else []
    out = []
    for g in gusts:
        if isinstance(g, Mapping) and "start" in g and "duration" in g:
            out.append((float(g["start"]), float(g["start"]) + float(g["duration"])))
    return out


def _shade_gusts(axes: Sequence[Axes], runs: Mapping[str, SimResult]) -> None:
    intervals = sorted({iv for res in runs.values() for iv in _gust_intervals(res)})
    for ax in axes:
        for i, (a, b) in enumerate(intervals):
            ax.axvspan(a, b, color="tab:red", alpha=0.15, linewidth=0,
                       label="gust" if i == 0 and ax is axes[0] else None)


def _time_grid(n_rows: int, n_cols: int = 1, height: float = 2.0) -> tuple[Figure, np.ndarray]:
    total = height * n_rows + _TOP_INCHES + 0.5
    fig = _new_figure((7.0 * n_cols, total))
    axes = np.asarray(fig.subplots(
        n_rows, n_cols, sharex=True, squeeze=False,
        gridspec_kw={"left": 0.12 / n_cols, "right": 1.0 - 0.03 / n_cols, "bottom": 0.5 / total,
                     "top": 1.0 - _TOP_INCHES / total, "hspace": 0.12, "wspace": 0.3},
    ))
    return fig, axes


def _few_ticks(*axes: Any) -> None:
    """At most ~6 major ticks per linear axis: fewer tick objects, the costliest part of drawing."""
    for axis in axes:
        axis.set_major_locator(MaxNLocator(6))


def _finish_time_axes(axes: np.ndarray, title: str | None) -> None:
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        _few_ticks(ax.xaxis, ax.yaxis)
    _figure_legend(axes.flat[0], title)


def _figure_legend(ax: Axes, title: str | None) -> None:
    """Title and legend (of ``ax``'s lines) above the axes, the axes shrunk to make room."""
    fig = ax.figure
    height = fig.get_figheight()
    handles, labels = ax.get_legend_handles_labels()
    # As many columns as fit the width (small font: ~4.6 pt per character, ~35 pt handle and gap).
    longest = max((len(label) for label in labels), default=1)
    fit = int(fig.get_figwidth() * 72 * 0.95 // (4.6 * longest + 35))
    ncol = max(1, min(len(handles), 4, fit))
    rows = -(-len(handles) // ncol)
    title_in = 0.4 if title else 0.1
    if handles:
        # Above the axes: never over the data, and no costly "best" placement.
        fig.legend(handles, labels, loc="upper center", ncol=ncol, fontsize="small", frameon=False,
                   bbox_to_anchor=(0.5, 1.0 - title_in / height))
    if title:
        fig.suptitle(title, y=1.0 - 0.08 / height, va="top")
    fig.subplots_adjust(top=1.0 - (title_in + 0.22 * rows + 0.12) / height)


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
    runs = _as_mapping(results)
    fig = _new_figure((7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.04, top=0.9)
    for i, (label, res) in enumerate(runs.items()):
        p = res.p
        ax.plot(p[:, 0], p[:, 1], p[:, 2], label=label, **_style(i))
        if len(res):
            ax.scatter(p[:1, 0], p[:1, 1], p[:1, 2], color=_color(i), marker="o", s=20)
    first = next(iter(runs.values()))
    boxes = [first.ref_p] if show_reference else []
    if show_reference:
        # Drawn last so that runs tracking it closely do not hide it.
        ref = first.ref_p
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], label="reference", **_REFERENCE_STYLE)
    if waypoints is not None:
        wp = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        ax.scatter(wp[:, 0], wp[:, 1], wp[:, 2], color="black", marker="x", s=40, label="waypoints",
                   depthshade=False)
        boxes.append(wp)
    scaled = _scale_runs(runs)
    if len(scaled) < len(runs) or boxes:
        points = [r.p for r in scaled] + boxes
        for j, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            lim = _limits([pts[:, j] for pts in points if len(pts)])
            if lim is not None:
                setter(*lim)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    _few_ticks(ax.xaxis, ax.yaxis, ax.zaxis)
    ax.legend(loc="upper left", fontsize="small")
    if title:
        fig.suptitle(title)
    return fig


def _time_series(runs: Mapping[str, SimResult], values: Any) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """Per axis j, the (t, values(res)[:, j]) of the runs that set the scale."""
    scaled = _scale_runs(runs)
    data = [(r.t, values(r)) for r in scaled]
    return [[(t, v[:, j]) for t, v in data] for j in range(3)]


def plot_position_errors(results: Results, *, title: str | None = None) -> Figure:
    """Position errors ``e = p − p_r`` per axis against time (paper Figs. 5 and 8).

    Returns
    -------
    matplotlib.figure.Figure
        Three stacked axes (e_x, e_y, e_z in m, t in s).
    """
    runs = _as_mapping(results)
    fig, axes = _time_grid(3)
    for i, (label, res) in enumerate(runs.items()):
        err = res.position_error
        for j in range(3):
            axes[j, 0].plot(res.t, err[:, j], label=label, **_style(i))
    series = _time_series(runs, lambda r: r.position_error)
    for j, name in enumerate(_AXIS_NAMES):
        axes[j, 0].axhline(0.0, color="black", linewidth=0.6)
        axes[j, 0].set_ylabel(f"e_{name} [m]")
        _set_ylim(axes[j, 0], series[j], extra=(0.0,))
    _shade_gusts(axes[:, 0], runs)
    _finish_time_axes(axes, title)
    return fig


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
    runs = _as_mapping(results)
    fig, axes = _time_grid(3)
    bounds_drawn: set[tuple[int, float]] = set()
    for i, (label, res) in enumerate(runs.items()):
        for j in range(3):
            ax = axes[j, 0]
            ax.step(res.t, res.u[:, j], where="post", label=label, **_style(i))
            for bound in (res.u_min, res.u_max):
                # Draw each distinct bound once, in grey, however many runs share it.
                if bound is not None and (j, float(bound[j])) not in bounds_drawn:
                    bounds_drawn.add((j, float(bound[j])))
                    ax.axhline(bound[j], color="0.4", linestyle="--", linewidth=1.0,
                               label="bounds" if j == 0 and len(bounds_drawn) == 1 else None)
    series = _time_series(runs, lambda r: r.u)
    for j, name in enumerate(_AXIS_NAMES):
        axes[j, 0].set_ylabel(f"u_{name} [N]")
        if _set_ylim(axes[j, 0], series[j], settle=settle):
            axes[j, 0].text(0.01, 0.96, f"y range of t ≥ {settle:g} s; start-up spikes clipped",
                            transform=axes[j, 0].transAxes, fontsize="x-small", va="top", color="0.3")
    _shade_gusts(axes[:, 0], runs)
    _finish_time_axes(axes, title)
    return fig


def plot_velocities(results: Results, *, title: str | None = None) -> Figure:
    """Velocities per axis against the reference velocity in black (Fig. 9).

    Returns
    -------
    matplotlib.figure.Figure
        Three stacked axes (v_x, v_y, v_z in m/s, t in s).
    """
    runs = _as_mapping(results)
    fig, axes = _time_grid(3)
    first = next(iter(runs.values()))
    for i, (label, res) in enumerate(runs.items()):
        for j in range(3):
            axes[j, 0].plot(res.t, res.v[:, j], label=label, **_style(i))
    for j in range(3):
        axes[j, 0].plot(first.t, first.ref_v[:, j], label="reference", **_REFERENCE_STYLE)
    series = _time_series(runs, lambda r: r.v)
    for j, name in enumerate(_AXIS_NAMES):
        axes[j, 0].set_ylabel(f"v_{name} [m/s]")
        _set_ylim(axes[j, 0], series[j] + [(first.t, first.ref_v[:, j])])
    _shade_gusts(axes[:, 0], runs)
    _finish_time_axes(axes, title)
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
    runs = _as_mapping(results)
    scale, unit = (180.0 / np.pi, "deg") if degrees else (1.0, "rad")
    fig, axes = _time_grid(3, 2)
    for i, (label, res) in enumerate(runs.items()):
        err = res.attitude_error * scale
        rate = res.euler_rate * scale
        for j in range(3):
            axes[j, 0].plot(res.t, err[:, j], label=label, **_style(i))
            axes[j, 1].plot(res.t, rate[:, j], label=label, **_style(i))
    errors = _time_series(runs, lambda r: r.attitude_error * scale)
    rates = _time_series(runs, lambda r: r.euler_rate * scale)
    for j, name in enumerate(_EULER_NAMES):
        axes[j, 0].set_ylabel(f"{name}_d − {name} [{unit}]")
        axes[j, 1].set_ylabel(f"d{name}/dt [{unit}/s]")
        _set_ylim(axes[j, 0], errors[j], extra=(0.0,))
        _set_ylim(axes[j, 1], rates[j], extra=(0.0,))
    _shade_gusts(axes.ravel(), runs)
    _finish_time_axes(axes, title)
    return fig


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
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins must be an integer >= 1, got {bins!r}")
    runs = _as_mapping(results)
    fig = _new_figure((7.0, 4.5))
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
            ax.hist(us, bins=edges, color=_color(i), alpha=0.5,
                    label=f"{label} (median {np.median(us):.1f} µs)")
            ax.axvline(float(np.median(us)), color=_color(i), linewidth=1.2)
    ax.set_xlabel("update time [µs]")
    ax.set_ylabel("updates")
    ax.grid(True, alpha=0.3)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.13)
    _figure_legend(ax, title)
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

    Returns
    -------
    list of pathlib.Path
    """
    paths = []
    for name in names:
        title = FIGURE_TITLES[name] + (f" — {subtitle}" if subtitle else "")
        extra = {"waypoints": waypoints} if name == "trajectory_3d" and waypoints is not None else {}
        fig = FIGURES[name](dict(results), title=title, **extra)
        paths.append(save_figure(fig, Path(directory) / f"{prefix}{name}.png"))
        fig.clear()
    return paths


def animate_trajectory(
    result: SimResult,
    path: PathLike,
    fps: int = 20,
    *,
    max_frames: int = 150,
    dpi: int = 80,
    title: str | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> Path:
    """Write an animated GIF of the 3-D flight with the reference (the paper's video).

    Parameters
    ----------
    result : SimResult
    path : str or os.PathLike
        Destination ``.gif``; written atomically.
    fps : int, default 20
        Frames per second of the GIF, ``>= 1``.
    max_frames : int, default 150
        The samples are downsampled evenly to at most this many frames (the
        first and last sample always included) to keep the file light.
    dpi : int, default 80
        Resolution, dots per inch.
    title : str, optional
        Prefix of the per-frame title (which shows the time).
    progress : callable, optional
        ``progress(k, K)`` after frame k = 1..K is drawn (e.g. a progress bar).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        For an empty result or invalid ``fps`` / ``max_frames``.
    """
    for name, value in (("fps", fps), ("max_frames", max_frames), ("dpi", dpi)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    K = len(result)
    if K == 0:
        raise ValueError("animate_trajectory needs a result with at least one sample")
    frames = np.unique(np.linspace(0, K - 1, min(K, int(max_frames))).round().astype(int))
    p, ref, t = result.p, result.ref_p, result.t
    label = _label_of(result, 0)

    fig = _new_figure((5.5, 5.0))
    fig.set_dpi(dpi)
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.03, top=0.92)
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], label="reference", **_REFERENCE_STYLE)
    (path_line,) = ax.plot([], [], [], color=_color(0), linewidth=1.5, label=label)
    (marker,) = ax.plot([], [], [], color=_color(0), marker="o", markersize=6, linestyle="")
    # Fix the limits over the whole flight so the view does not jump.
    both = np.vstack([p[np.all(np.isfinite(p), axis=1)], ref])
    lo, hi = both.min(axis=0), both.max(axis=0)
    pad = np.maximum(0.05 * (hi - lo), 0.02)
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    ax.set_zlim(lo[2] - pad[2], hi[2] + pad[2])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize="small")
    prefix = f"{title}  " if title else ""
    stamp = fig.text(0.5, 0.975, "", ha="center", va="top")
    for artist in (path_line, marker, stamp):
        artist.set_animated(True)

    # The static part (axes, panes, reference, legend) is rendered once; each
    # frame restores it and draws only the path, the marker and the time
    # (blitting), instead of redrawing the whole 3-D scene.
    from PIL import Image

    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for n, k in enumerate(frames, start=1):
        canvas.restore_region(background)
        path_line.set_data_3d(p[: k + 1, 0], p[: k + 1, 1], p[: k + 1, 2])
        marker.set_data_3d(p[k : k + 1, 0], p[k : k + 1, 1], p[k : k + 1, 2])
        stamp.set_text(f"{prefix}t = {t[k]:.1f} s")
        for artist in (path_line, marker):
            ax.draw_artist(artist)
        fig.draw_artist(stamp)
        rgba = np.asarray(canvas.buffer_rgba())
        images.append(Image.fromarray(rgba[..., :3].copy()).quantize(colors=64, method=Image.Quantize.MEDIANCUT))
        if progress is not None:
            progress(n, len(frames))
    target = Path(path)
    with atomic_path(target) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(round(1000 / int(fps))), loop=0)
    return target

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
