"""Figures of the paper's experiments, from :class:`~quadmpc.results.SimResult` s.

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
time plots.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence, Union

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quadmpc.io import atomic_path
from quadmpc.results import SimResult

__all__ = [
    "FIGURES",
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
_REFERENCE_STYLE = MappingProxyType({"color": "black", "linestyle": "--", "linewidth": 1.2})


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
    fig = Figure(figsize=figsize, layout="constrained")
    # An explicit Agg canvas: rendering never depends on the pyplot backend.
    FigureCanvasAgg(fig)
    return fig


def _color(i: int) -> str:
    # "C<i>" cycles through the active colour cycle; black is kept for the reference.
    return f"C{i % 10}"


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
    fig = _new_figure((7.0 * n_cols, height * n_rows + 0.6))
    axes = np.asarray(fig.subplots(n_rows, n_cols, sharex=True, squeeze=False))
    return fig, axes


def _finish_time_axes(axes: np.ndarray, title: str | None) -> None:
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(loc="best", fontsize="small")
    if title:
        axes.flat[0].figure.suptitle(title)


# ------------------------------------------------------------------------ figures
def plot_trajectory_3d(
    results: Results, *, title: str | None = None, show_reference: bool = True
) -> Figure:
    """3-D flight paths with the reference in black (paper Figs. 3 and 6).

    Parameters
    ----------
    results : SimResult, sequence of SimResult or mapping label -> SimResult
    title : str, optional
    show_reference : bool, default True
        Draw the reference position of the first run (black, dashed).

    Returns
    -------
    matplotlib.figure.Figure
        One 3-D axes, positions in m.
    """
    runs = _as_mapping(results)
    fig = _new_figure((7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    for i, (label, res) in enumerate(runs.items()):
        p = res.p
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=_color(i), linewidth=1.4, label=label)
        if len(res):
            ax.scatter(p[:1, 0], p[:1, 1], p[:1, 2], color=_color(i), marker="o", s=20)
    if show_reference:
        # Drawn last so that runs tracking it closely do not hide it.
        ref = next(iter(runs.values())).ref_p
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], label="reference", **_REFERENCE_STYLE)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize="small")
    if title:
        ax.set_title(title)
    return fig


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
            axes[j, 0].plot(res.t, err[:, j], color=_color(i), label=label)
    for j, name in enumerate(_AXIS_NAMES):
        axes[j, 0].axhline(0.0, color="black", linewidth=0.6)
        axes[j, 0].set_ylabel(f"e_{name} [m]")
    _shade_gusts(axes[:, 0], runs)
    _finish_time_axes(axes, title)
    return fig


def plot_inputs(results: Results, *, title: str | None = None) -> Figure:
    """Commanded world force per axis with the input bounds dashed (Figs. 4 and 7).

    The input is drawn as a staircase (held over each control period).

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
            ax.step(res.t, res.u[:, j], where="post", color=_color(i), label=label)
            for bound in (res.u_min, res.u_max):
                # Draw each distinct bound once, in grey, however many runs share it.
                if bound is not None and (j, float(bound[j])) not in bounds_drawn:
                    bounds_drawn.add((j, float(bound[j])))
                    ax.axhline(bound[j], color="0.4", linestyle="--", linewidth=1.0,
                               label="bounds" if j == 0 and len(bounds_drawn) == 1 else None)
    for j, name in enumerate(_AXIS_NAMES):
        axes[j, 0].set_ylabel(f"u_{name} [N]")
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
    for j in range(3):
        axes[j, 0].plot(first.t, first.ref_v[:, j], label="reference", **_REFERENCE_STYLE)
    for i, (label, res) in enumerate(runs.items()):
        for j in range(3):
            axes[j, 0].plot(res.t, res.v[:, j], color=_color(i), label=label)
    for j, name in enumerate(_AXIS_NAMES):
        axes[j, 0].set_ylabel(f"v_{name} [m/s]")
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
            axes[j, 0].plot(res.t, err[:, j], color=_color(i), label=label)
            axes[j, 1].plot(res.t, rate[:, j], color=_color(i), label=label)
    for j, name in enumerate(_EULER_NAMES):
        axes[j, 0].set_ylabel(f"{name}_d − {name} [{unit}]")
        axes[j, 1].set_ylabel(f"d{name}/dt [{unit}/s]")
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
    fig = _new_figure((7.0, 4.0))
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
        ax.legend(loc="best", fontsize="small")
    ax.set_xlabel("update time [µs]")
    ax.set_ylabel("updates")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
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
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi)
    return target


def write_figures(
    results: Mapping[str, SimResult], directory: PathLike, names: Sequence[str], prefix: str = ""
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

    Returns
    -------
    list of pathlib.Path
    """
    paths = []
    for name in names:
        fig = FIGURES[name](dict(results))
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
    ax = fig.add_subplot(projection="3d")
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

    def draw(k: int) -> tuple[Any, ...]:
        path_line.set_data_3d(p[: k + 1, 0], p[: k + 1, 1], p[: k + 1, 2])
        marker.set_data_3d(p[k : k + 1, 0], p[k : k + 1, 1], p[k : k + 1, 2])
        ax.set_title(f"{prefix}t = {t[k]:.1f} s")
        return path_line, marker

    anim = FuncAnimation(fig, draw, frames=frames, blit=False, repeat=False)
    target = Path(path)
    with atomic_path(target) as tmp:
        anim.save(str(tmp), writer=PillowWriter(fps=int(fps)), dpi=dpi,
                  progress_callback=None if progress is None else (lambda i, n: progress(i + 1, n)))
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
