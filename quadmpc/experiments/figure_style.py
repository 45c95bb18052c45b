"""What the figures of :mod:`quadmpc.experiments.plotting` share: inputs, colours, axes and legends.

Each run gets its own colour *and* line style (the first one widest), so runs
that overlap stay visible; the y range of a time plot is set by the runs that
reached their end when some did not; gust intervals found in
``info["disturbance"]["gusts"]`` are shaded; title, legend and notes sit above
the axes, never over the data (a fixed layout from their drawn sizes:
constrained layout cost most of the rendering time); a run that stopped early
ends with a cross.
Figures are plain ``Figure`` objects on an Agg canvas, never ``pyplot``.
"""

from __future__ import annotations

import textwrap
from types import MappingProxyType
from typing import Any, Mapping, Sequence, Union

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from quadmpc.quadrotor.results import SimResult

__all__ = [
    "AXIS_NAMES",
    "EULER_NAMES",
    "MAX_LINE_POINTS",
    "REFERENCE_STYLE",
    "Results",
    "as_mapping",
    "few_ticks",
    "figure_legend",
    "finish_time_axes",
    "gust_intervals",
    "label_of",
    "mark_ends",
    "new_figure",
    "padded_limits",
    "run_color",
    "run_style",
    "scale_runs",
    "set_ylim",
    "shade_gusts",
    "thin_index",
    "time_grid",
]

#: What every figure accepts: one result, a sequence, or a mapping ``label -> result``.
Results = Union[SimResult, Sequence[SimResult], Mapping[str, SimResult]]

AXIS_NAMES = ("x", "y", "z")
EULER_NAMES = ("φ", "θ", "ψ")
REFERENCE_STYLE = MappingProxyType({"color": "black", "linestyle": "--", "linewidth": 1.0, "zorder": 3})
# Line styles and widths of successive runs: the first drawn widest, so an overlapping later run stays visible on it.
_LINESTYLES = ("-", "--", "-.", ":")
_LINEWIDTHS = (2.4, 1.7, 1.3, 1.1)
#: Inches kept above the axes of a time plot for the title and the legend.
_TOP_INCHES = 0.85
#: Most samples of one drawn line: a figure is a few thousand pixels wide, and drawing millions of
#: samples holds the interpreter (and so the progress lines) for seconds.
MAX_LINE_POINTS = 4000


def label_of(result: SimResult, index: int) -> str:
    """A legend label from ``info`` (controller name), else ``run <index>``."""
    for key in ("controller", "controller_name", "name"):
        value = result.info.get(key)
        if isinstance(value, str) and value:
            return value
    return f"run {index}"


def as_mapping(results: Results) -> dict[str, SimResult]:
    """Normalise the accepted inputs to an ordered ``{label: result}``."""
    if isinstance(results, SimResult):
        return {label_of(results, 0): results}
    if isinstance(results, Mapping):
        out = dict(results)
    else:
        out = {}
        for i, res in enumerate(results):
            label = label_of(res, i)
            if label in out:  # two runs of the same controller: keep both
                label = f"{label} ({i})"
            out[label] = res
    if not out:
        raise ValueError("plotting needs at least one SimResult, got none")
    for label, res in out.items():
        if not isinstance(res, SimResult):
            raise ValueError(f"result {label!r} is a {type(res).__name__}, not a SimResult")
    return out


def new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize)
    # An explicit Agg canvas: rendering never depends on the pyplot backend.
    FigureCanvasAgg(fig)
    return fig


def run_color(i: int) -> str:
    # "C<i>" cycles through the active colour cycle; black is kept for the reference.
    return f"C{i % 10}"


def run_style(i: int) -> dict[str, Any]:
    """Colour, line style and width of run ``i``."""
    return {"color": run_color(i), "linestyle": _LINESTYLES[i % len(_LINESTYLES)],
            "linewidth": _LINEWIDTHS[min(i, len(_LINEWIDTHS) - 1)]}


def scale_runs(runs: Mapping[str, SimResult]) -> list[SimResult]:
    """The runs whose data set the axis ranges: those that reached their end, if some did not."""
    ok = [r for r in runs.values() if r.status.reached_end]
    return ok if ok and len(ok) < len(runs) else list(runs.values())


def padded_limits(values: Sequence[np.ndarray], pad: float = 0.08) -> tuple[float, float] | None:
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


def set_ylim(ax: Axes, series: Sequence[tuple[np.ndarray, np.ndarray]], settle: float | None = None,
              extra: Sequence[float] = ()) -> bool:
    """Set the y range of ``ax`` from ``series`` = [(t, y), ...] (plus the values ``extra``).

    With ``settle``, the range comes from the samples at ``t >= settle``
    when the whole series spans more than 3 times that (start-up spikes);
    returns whether it zoomed so.
    """
    whole = padded_limits([y for _, y in series] + [np.asarray(extra, dtype=float)])
    if whole is None:
        return False
    zoomed = False
    if settle is not None:
        settled = padded_limits([y[t >= settle] for t, y in series] + [np.asarray(extra, dtype=float)], pad=0.15)
        if settled is not None and (whole[1] - whole[0]) > 3.0 * (settled[1] - settled[0]):
            whole, zoomed = settled, True
    ax.set_ylim(*whole)
    return zoomed


def gust_intervals(result: SimResult) -> list[tuple[float, float]]:
    dist = result.info.get("disturbance")
    gusts = dist.get("gusts", []) if isinstance(dist, Mapping) else []
    out = []
    for g in gusts:
        if isinstance(g, Mapping) and "start" in g and "duration" in g:
            out.append((float(g["start"]), float(g["start"]) + float(g["duration"])))
    return out


def shade_gusts(axes: Sequence[Axes], runs: Mapping[str, SimResult]) -> None:
    intervals = sorted({iv for res in runs.values() for iv in gust_intervals(res)})
    for ax in axes:
        for i, (a, b) in enumerate(intervals):
            ax.axvspan(a, b, color="tab:red", alpha=0.15, linewidth=0,
                       label="gust" if i == 0 and ax is axes[0] else None)


def time_grid(n_rows: int, n_cols: int = 1, height: float = 2.0) -> tuple[Figure, np.ndarray]:
    total = height * n_rows + _TOP_INCHES + 0.5
    fig = new_figure((7.0 * n_cols, total))
    axes = np.asarray(fig.subplots(
        n_rows, n_cols, sharex=True, squeeze=False,
        # 1 in left of the axes: room for tick labels such as "−0.00005" and the y label.
        gridspec_kw={"left": 1.0 / (7.0 * n_cols), "right": 1.0 - 0.03 / n_cols, "bottom": 0.5 / total,
                     "top": 1.0 - _TOP_INCHES / total, "hspace": 0.12, "wspace": 0.3},
    ))
    return fig, axes


def few_ticks(*axes: Any) -> None:
    """At most ~6 major ticks per linear axis: fewer tick objects, the costliest part of drawing."""
    for axis in axes:
        axis.set_major_locator(MaxNLocator(6))


def finish_time_axes(axes: np.ndarray, title: str | None, note: str | None = None) -> None:
    """Time labels, grids, few ticks, and the title, legend and ``note`` above the axes."""
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        # A log axis keeps its decade ticks.
        few_ticks(ax.xaxis, *(() if ax.get_yscale() == "log" else (ax.yaxis,)))
    figure_legend(axes.flat[0], title, note)


def figure_legend(ax: Axes, title: str | None, note: str | None = None) -> None:
    """Title, legend and an optional note above the axes, the axes shrunk to their drawn height.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes whose labelled artists lead the legend (the first of a
        grid); labels found only in the figure's other axes follow, each once.
    title : str or None
        The figure's title, wrapped to the figure's width.
    note : str or None
        Small grey text under the legend, wrapped: what the axes do not
        show (zoomed ranges, bounds off the axes, the sampling). Kept above
        the axes so that it never covers data.
    """
    fig = ax.figure
    height = fig.get_figheight()
    handles, labels = ax.get_legend_handles_labels()
    # Labelled artists of the other axes too (a bound or a stop drawn only there), each label once.
    for other in fig.axes:
        if other is not ax:
            for handle, label in zip(*other.get_legend_handles_labels()):
                if label not in labels:
                    handles.append(handle)
                    labels.append(label)
    # As many columns as fit the width (small font: ~4.6 pt per character, ~35 pt handle and gap).
    longest = max((len(label) for label in labels), default=1)
    fit = int(fig.get_figwidth() * 72 * 0.95 // (4.6 * longest + 35))
    ncol = max(1, min(len(handles), 4, fit))
    renderer = fig.canvas.get_renderer()
    scale = fig.dpi * height  # display units per figure height
    top = 1.0 - 0.1 / height
    if title:
        # Large text, ~6.6 pt per character: wrapped to the figure's width, then measured.
        width = max(20, int(fig.get_figwidth() * 72 * 0.95 // 6.6))
        heading = fig.suptitle(textwrap.fill(title, width), y=1.0 - 0.08 / height, va="top")
        top = 1.0 - 0.08 / height - heading.get_window_extent(renderer).height / scale - 0.1 / height
    if handles:
        # Above the axes: never over the data, and no costly "best" placement.
        legend = fig.legend(handles, labels, loc="upper center", ncol=ncol, fontsize="small", frameon=False,
                            bbox_to_anchor=(0.5, top))
        # The drawn height, not an estimate per row: long or many labels still clear the axes.
        top -= legend.get_window_extent(renderer).height / scale
    if note:
        # x-small grey text, ~4.3 pt per character: wrapped to the figure's width.
        width = max(20, int(fig.get_figwidth() * 72 * 0.92 // 4.3))
        text = fig.text(0.5, top - 0.02 / height, textwrap.fill(note, width), ha="center", va="top",
                        fontsize="x-small", color="0.3")
        top -= text.get_window_extent(renderer).height / scale + 0.02 / height
    # The grid specs' own top (time_grid sets one, which fig.subplots_adjust would not move), then
    # every axes placed anew from it.
    placed = [a for a in fig.axes if a.get_subplotspec() is not None]
    for spec in {id(a.get_subplotspec().get_gridspec()): a.get_subplotspec().get_gridspec() for a in placed}.values():
        spec.update(top=top - 0.12 / height)
    for a in placed:
        a.set_position(a.get_subplotspec().get_position(fig))


def mark_ends(ax: Axes, runs: Mapping[str, SimResult], values: Any, column: int | None = None,
              label: bool = False) -> None:
    """Mark with a cross where each run that did not reach its end stopped (its last finite sample).

    Call it after the y range is set: a stop outside the range is marked on
    the nearer edge of the axes, so that the cross is always seen.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    runs : mapping label -> SimResult
    values : callable
        ``values(result)`` -> array, shape (K,) or (K, n): what the axes plots.
    column : int, optional
        Column of ``values(result)`` plotted in ``ax`` (None: 1-D values).
    label : bool, default False
        Give the first cross a legend label (the run's status, e.g. "diverged"); once per figure.
    """
    labelled = False
    lo, hi = sorted(ax.get_ylim())
    for i, res in enumerate(runs.values()):
        if res.status.reached_end or not len(res):
            continue
        y = np.asarray(values(res), dtype=float)
        y = y if column is None else y[:, column]
        finite = np.flatnonzero(np.isfinite(y))
        if not finite.size:
            continue
        k = int(finite[-1])
        ax.plot([res.t[k]], [min(max(y[k], lo), hi)], linestyle="none", marker="X", markersize=9, color=run_color(i),
                markeredgecolor="black", zorder=5, clip_on=False,
                label=f"run stopped ({res.status.value})" if label and not labelled else None)
        labelled = True


def thin_index(values: np.ndarray, max_points: int = MAX_LINE_POINTS) -> Union[slice, np.ndarray]:
    """The samples of ``values`` to draw: all of a short series, the extremes of each bucket of a long one.

    Parameters
    ----------
    values : numpy.ndarray, shape (K,) or (K, m)
        One series, or ``m`` series drawn together (the coordinates of a 3-D path).
    max_points : int, default :data:`MAX_LINE_POINTS`
        Series of at most this many samples are drawn whole.

    Returns
    -------
    slice or numpy.ndarray of int
        ``slice(None)`` when ``K <= max_points``; else sorted indices: the
        first and last sample and, in each of about ``max_points / (2 m)``
        consecutive buckets, the smallest and largest sample of every column
        (so spikes stay visible) and the first non-finite one (so a gap stays).
    """
    n = len(values)
    if n <= max_points:
        return slice(None)
    v = np.asarray(values, dtype=float).reshape(n, -1)
    buckets = max(1, max_points // (2 * v.shape[1]))
    size = -(-n // buckets)
    padded = np.full((buckets * size, v.shape[1]), np.nan)
    padded[:n] = v
    blocks = padded.reshape(buckets, size, v.shape[1])
    bad = ~np.isfinite(blocks)
    base = (np.arange(buckets) * size)[:, None]
    picks = [
        base + np.argmin(np.where(bad, np.inf, blocks), axis=1),
        base + np.argmax(np.where(bad, -np.inf, blocks), axis=1),
    ]
    gaps = bad.any(axis=1)
    picks.append((base + np.argmax(bad, axis=1))[gaps])
    index = np.concatenate([np.ravel(p) for p in picks] + [np.array([0, n - 1])])
    return np.unique(index[index < n])
