"""No legend or note over data in any figure of ``track``, ``compare`` or ``example``.

Every figure is rendered with small synthetic runs (three controllers as
``track --compare`` flies them, the eight runs of compare's grid with one that
diverges, and each example's two solvers) on the Agg renderer. Then, for every
legend and every text inside an axes, its drawn bounding box must not contain
any point of a plotted line (lines densified to ~1 px steps in display
coordinates, so that a long straight bound line counts along its length), and
the figure legends must lie outside every axes.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless, set before anything imports pyplot

from types import SimpleNamespace  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402

from quadmpc.examples import EXAMPLE_NAMES, load  # noqa: E402
from quadmpc.experiments.plotting import FIGURE_TITLES, FIGURES  # noqa: E402
from quadmpc.quadrotor.results import ExitStatus, SimResult, UpdateRecords  # noqa: E402


def _run(name: str, K: int = 80, *, offset: float = 0.1, seed: int = 0, diverge_at: int | None = None,
         dt: float = 0.1) -> SimResult:
    """A lissajous flight from a start offset; with ``diverge_at``, it grows away and stops there."""
    rng = np.random.default_rng(seed)
    t = np.arange(K) * dt
    ref_p = np.column_stack([0.5 * np.sin(0.3 * t), 0.3 * np.sin(0.6 * t), np.full(K, 0.4)])
    ref_v = np.column_stack([0.15 * np.cos(0.3 * t), 0.18 * np.cos(0.6 * t), np.zeros(K)])
    ref_a = np.column_stack([-0.045 * np.sin(0.3 * t), -0.108 * np.sin(0.6 * t), np.zeros(K)])
    decay = np.exp(-(1.0 + seed) * t)[:, None]
    x = np.zeros((K, 12))
    x[:, 0:3] = ref_p + [offset, 0.01, -0.4] * decay + 1e-3 * (seed + 1) * np.sin(3.0 * t)[:, None]
    x[:, 3:6] = ref_v
    x[:, 6:9] = 0.05 * decay * np.sin(5.0 * t)[:, None]
    x[:, 9:12] = 0.2 * decay * np.cos(5.0 * t)[:, None]
    u = 1.12 * (ref_a + [0.0, 0.0, 9.81]) + 3.0 * decay * np.cos(7.0 * t)[:, None]
    status = ExitStatus.OK
    if diverge_at is not None:
        x[:, 0:3] += np.expm1(0.8 * t)[:, None] * 0.05
        t, x, u, ref_p, ref_v, ref_a = (a[:diverge_at] for a in (t, x, u, ref_p, ref_v, ref_a))
        status = ExitStatus.DIVERGED
    n = len(t)
    records = UpdateRecords(
        t=t, residual_norm=np.full(n, 1e-4), iterations=np.full(n, 5), fallback=np.zeros(n, int),
        horizon=np.full(n, 10), update_ns=rng.integers(2_000, 20_000, n), solver_ns=np.full(n, 1_000),
    )  # fmt: skip
    return SimResult(
        t=t, x=x, u=u, ref_p=ref_p, ref_v=ref_v, ref_a=ref_a, euler_d=np.zeros((n, 3)), records=records,
        status=status, info={"controller": name, "dt": dt, "plant": {"inner_dt": 0.001}},
        u_min=np.array([-8.0, -8.0, 2.0]), u_max=np.array([8.0, 8.0, 22.0]),
    )


#: What ``track --compare mcgmres ipopt`` draws: three controllers, every figure.
TRACK = {"improved": _run("improved"), "mcgmres": _run("mcgmres", seed=1), "ipopt": _run("ipopt", seed=2)}
#: What compare's grid draws: eight runs with long labels, one of them diverging.
GRID = {
    **{f"improved N={n} kmax={k}": _run("improved", seed=i) for i, (n, k) in
       enumerate((n, k) for n in (5, 10) for k in (1, 5, 10))},
    "mcgmres N=5 kmax=1": _run("mcgmres", seed=6, diverge_at=50),
    "mcgmres N=5 kmax=10": _run("mcgmres", seed=7),
}


def _densified(points: np.ndarray) -> np.ndarray:
    """The polyline through ``points`` (display units), with a point at least every pixel."""
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < 2:
        return points
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        steps = max(1, int(np.ceil(np.hypot(*(b - a)))))
        out.append(a + (b - a) * (np.arange(1, steps + 1)[:, None] / steps))
    return np.concatenate(out)


def _line_points(ax) -> list[tuple[str, np.ndarray]]:
    """(label, display points inside the axes) of every line drawn in ``ax``."""
    out = []
    for line in ax.get_lines():
        xy = np.asarray(line.get_xydata(), dtype=float)
        if line.get_drawstyle().startswith("steps") and len(xy) > 1:
            # A staircase: the corners too (held value, then the jump).
            xy = np.repeat(xy, 2, axis=0)[1:]
            xy[1::2, 1] = xy[0:-1:2, 1]
        pts = _densified(line.get_transform().transform(xy))
        box = ax.bbox
        inside = (pts[:, 0] >= box.x0) & (pts[:, 0] <= box.x1) & (pts[:, 1] >= box.y0) & (pts[:, 1] <= box.y1)
        out.append((str(line.get_label()), pts[inside]))
    return out


def _covering(fig) -> list[tuple[str, object]]:
    """(what, drawn bounding box) of every legend and of every text inside an axes."""
    renderer = fig.canvas.get_renderer()
    boxes = [(f"figure legend {i}", leg.get_window_extent(renderer)) for i, leg in enumerate(fig.legends)]
    for ax in fig.axes:
        if ax.get_legend() is not None:
            boxes.append((f"legend of {ax.get_ylabel()!r}", ax.get_legend().get_window_extent(renderer)))
        for text in ax.texts:
            boxes.append((f"text {text.get_text()!r}", text.get_window_extent(renderer)))
    return boxes


def assert_nothing_over_data(fig, *, legends_outside_axes: bool = True) -> None:
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)  # the examples' figures get their canvas when saved
    fig.canvas.draw()
    covering = _covering(fig)
    assert covering, "the figure has neither legend nor text to check"
    for what, box in covering:
        for ax in fig.axes:
            for label, pts in _line_points(ax):
                over = ((pts[:, 0] >= box.x0) & (pts[:, 0] <= box.x1)
                        & (pts[:, 1] >= box.y0) & (pts[:, 1] <= box.y1))
                assert not over.any(), f"{what} covers the line {label!r} of the axes {ax.get_ylabel()!r}"
    if legends_outside_axes:
        renderer = fig.canvas.get_renderer()
        for i, legend in enumerate(fig.legends):
            box = legend.get_window_extent(renderer)
            for ax in fig.axes:
                assert not box.overlaps(ax.bbox), f"figure legend {i} overlaps the axes {ax.get_ylabel()!r}"


@pytest.mark.parametrize("runs", [TRACK, GRID], ids=["track", "compare-grid"])
@pytest.mark.parametrize("name", list(FIGURES))
def test_no_legend_over_data_in_track_and_compare_figures(name, runs):
    fig = FIGURES[name](runs, title=FIGURE_TITLES[name] + " — lissajous, rigid plant, 30 s")
    assert_nothing_over_data(fig)


def test_the_detector_sees_a_legend_over_data():
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([0, 1], [0.95, 0.95], label="a line under the legend")
    ax.legend(loc="center")
    with pytest.raises(AssertionError, match="covers the line"):
        assert_nothing_over_data(fig)


def _example_runs(name: str, settings) -> list:
    """Two runs shaped as ``run_example`` returns them (t: K + 1 instants, u: K inputs)."""
    t = np.linspace(0.0, 3.0, 151)
    grow = 1.0 - np.exp(-2.0 * t)
    if name == "cartpole":
        x = np.column_stack([np.sin(2.0 * t) * np.exp(-t), np.pi * grow, np.zeros_like(t), np.zeros_like(t)])
        u = np.clip(10.0 * np.cos(3.0 * t[:-1]), -settings.force_max, settings.force_max)[:, None]
    elif name == "quadrotor":
        x = np.zeros((len(t), 12))
        x[:, 0:3] = 0.4 * grow[:, None] * [1.0, 0.7, 1.0]
        x[:, 6:9] = 0.1 * np.exp(-3.0 * t)[:, None] * np.sin(8.0 * t)[:, None]
        u = np.clip(2.75 + 3.0 * np.exp(-5.0 * t[:-1])[:, None] * np.cos([[0.0, 1.0, 2.0, 3.0]]), 0.0,
                    settings.thrust_max)
    elif name == "double_integrator":  # speed up to past the limit, then braking
        x = np.column_stack([0.5 * t, settings.v_max * 1.1 * grow * np.exp(-0.3 * t)])
        u = np.clip(np.cos(2.0 * t[:-1]), -settings.a_max, settings.a_max)[:, None]
    else:
        x = np.zeros((len(t), 3))
        x[:, 0] = -2.0 + 4.0 * t / t[-1]
        x[:, 1] = -0.35 * np.exp(-((x[:, 0] - settings.obstacle_x) ** 2) / 0.3)
        u = np.column_stack([np.full(len(t) - 1, 0.5), np.sin(2.0 * t[:-1])])
    return [SimpleNamespace(solver=solver, t=t, x=x + 0.002 * i, u=u * (1.0 + 0.01 * i), cost=1.0 + i)
            for i, solver in enumerate(("cgmres", "ipopt"))]


@pytest.mark.parametrize("name", EXAMPLE_NAMES)
def test_no_legend_over_data_in_example_figures(name):
    module = load(name)
    settings = module.default_settings()
    fig = module.figure(_example_runs(name, settings), settings)
    assert_nothing_over_data(fig)


def test_quadrotor_example_tells_the_eight_thrust_lines_apart():
    module = load("quadrotor")
    settings = module.default_settings()
    fig = module.figure(_example_runs("quadrotor", settings), settings)
    thrust_ax = fig.axes[2]
    styles = {(ln.get_color(), ln.get_linestyle()) for ln in thrust_ax.get_lines() if "f" in ln.get_label()[-2:]}
    assert len(styles) == 8  # one colour per rotor, one line style per solver


def test_a_run_that_stopped_is_marked_where_it_stopped():
    diverged = GRID["mcgmres N=5 kmax=1"]
    fig = FIGURES["position_errors"](GRID)
    for ax in fig.axes:
        marks = [ln for ln in ax.get_lines() if ln.get_marker() == "X"]
        assert len(marks) == 1
        assert marks[0].get_xdata()[0] == diverged.t[-1]
        lo, hi = sorted(ax.get_ylim())
        assert lo <= marks[0].get_ydata()[0] <= hi  # on the axes even when the run left the y range
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "run stopped (diverged)" in legend
    fig3d = FIGURES["trajectory_3d"](GRID)
    assert "run stopped (diverged)" in [t.get_text() for t in fig3d.legends[0].get_texts()]


def test_attitude_figure_says_how_it_is_sampled():
    fig = FIGURES["attitude"](TRACK, title="Attitude")
    notes = " ".join(t.get_text() for t in fig.texts).replace("\n", " ")
    assert "every 0.1 s (10 Hz)" in notes and "1000 Hz" in notes

