"""Tests of quadmpc.experiments.plotting: every figure builds headless, saves, and shows the result's data.

The content tests compare the drawn lines with the result's arrays exactly
(the figures plot the arrays themselves, scaled by a constant at most) and
check the titles, axis labels, bounds and gust shading.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless, set before anything imports pyplot

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from quadmpc.quadrotor.disturbances import gust_preset  # noqa: E402
from quadmpc.experiments.animation import animate_trajectory  # noqa: E402
from quadmpc.experiments.plotting import (  # noqa: E402
    plot_attitude,
    plot_inputs,
    plot_position_errors,
    plot_trajectory_3d,
    plot_update_times,
    plot_velocities,
    save_figure,
)
from quadmpc.quadrotor.results import ExitStatus, SimResult, UpdateRecords  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def make_result(K: int = 120, *, offset: float = 0.01, name: str = "improved", seed: int = 0) -> SimResult:
    """A small synthetic lissajous run with attitude motion, bounds, gusts and records."""
    rng = np.random.default_rng(seed)
    t = np.arange(K) * 0.1
    ref_p = np.column_stack([0.5 * np.sin(0.3 * t), 0.3 * np.sin(0.6 * t), np.full(K, 0.4)])
    ref_v = np.column_stack([0.15 * np.cos(0.3 * t), 0.18 * np.cos(0.6 * t), np.zeros(K)])
    ref_a = np.column_stack([-0.045 * np.sin(0.3 * t), -0.108 * np.sin(0.6 * t), np.zeros(K)])
    x = np.zeros((K, 12))
    x[:, 0:3] = ref_p + offset * np.exp(-t)[:, None]
    x[:, 3:6] = ref_v
    x[:, 6:9] = 0.02 * np.sin(t)[:, None]
    x[:, 9:12] = 0.02 * np.cos(t)[:, None]
    u = 1.12 * (ref_a + [0.0, 0.0, 9.81])
    records = UpdateRecords(
        t=t, residual_norm=np.full(K, 1e-4), iterations=np.full(K, 5), fallback=np.zeros(K, int),
        horizon=np.full(K, 10), update_ns=rng.integers(2_000, 20_000, K), solver_ns=np.full(K, 1_000),
    )  # fmt: skip
    return SimResult(
        t=t, x=x, u=u, ref_p=ref_p, ref_v=ref_v, ref_a=ref_a, euler_d=0.021 * np.sin(t)[:, None] * np.ones(3),
        records=records, status=ExitStatus.OK,
        info={"controller": name, "disturbance": gust_preset("small", times=(5.0,)).to_dict()},
        u_min=np.array([-8.0, -8.0, 2.0]), u_max=np.array([8.0, 8.0, 22.0]),
    )


PLOTTERS = [plot_trajectory_3d, plot_position_errors, plot_inputs, plot_velocities, plot_attitude,
            plot_update_times]  # fmt: skip


@pytest.mark.parametrize("plotter", PLOTTERS, ids=lambda f: f.__name__)
@pytest.mark.parametrize("many", [False, True], ids=["single", "comparison"])
def test_plot_returns_figure_with_data_and_saves_png(plotter, many, tmp_path):
    if many:
        results = {"improved": make_result(), "mC/GMRES": make_result(offset=0.03, seed=1)}
    else:
        results = make_result()
    fig = plotter(results, title="test")
    assert isinstance(fig, Figure)
    assert fig.axes and any(ax.has_data() for ax in fig.axes)
    path = save_figure(fig, tmp_path / "figs" / f"{plotter.__name__}.png")
    data = path.read_bytes()
    assert len(data) > 1000 and data.startswith(PNG_MAGIC)


RUNS = {"improved": make_result(), "mC/GMRES": make_result(offset=0.03, seed=1)}


def _lines(ax, label):
    return [line for line in ax.get_lines() if line.get_label() == label]


def _one_line(ax, label):
    (line,) = _lines(ax, label)
    return line


def _assert_time_figure(fig, title, ylabels, n_cols=1):
    assert fig.get_suptitle() == title
    axes = np.asarray(fig.axes).reshape(len(ylabels), n_cols)
    assert [[ax.get_ylabel() for ax in row] for row in axes] == ylabels
    assert all(ax.get_xlabel() == "t [s]" for ax in axes[-1])
    legend_labels = [t.get_text() for t in fig.legends[0].get_texts()]
    return axes, legend_labels


def _gust_spans(ax):
    """(start, end) of the shaded gust intervals of ``ax``, s."""
    return [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches]


def test_position_errors_show_each_runs_error_per_axis():
    fig = plot_position_errors(RUNS, title="Position error")
    axes, legend = _assert_time_figure(fig, "Position error",
                                       [["e_x [m]"], ["e_y [m]"], ["e_z [m]"], ["‖e‖ [mm]"]])
    assert legend[:2] == ["improved", "mC/GMRES"] and "gust" in legend
    # The norm on a log scale, mm: the millimetre differences after the start-up stay visible.
    log_ax = axes[3, 0]
    assert log_ax.get_yscale() == "log"
    for label, res in RUNS.items():
        np.testing.assert_allclose(_one_line(log_ax, label).get_ydata(),
                                   1e3 * np.linalg.norm(res.position_error, axis=1), rtol=1e-15)
    # The RMS after 5 s of each run is written above the axes, as the summary computes it.
    (note,) = [t.get_text() for t in fig.texts if "RMS" in t.get_text()]
    for label, res in RUNS.items():
        rms = 1e3 * res.metrics()["rmse_after_5s_m"]
        assert f"{label} {rms:.2f} mm" in note.replace("\n", " ")
    for j in range(3):
        for label, res in RUNS.items():
            line = _one_line(axes[j, 0], label)
            np.testing.assert_array_equal(line.get_xdata(), res.t)
            np.testing.assert_array_equal(line.get_ydata(), res.position_error[:, j])
        # The small gust at 5 s for 0.2 s (axvspan stores the width: 1e-15 s rounding).
        assert _gust_spans(axes[j, 0]) == [pytest.approx((5.0, 5.2), abs=1e-12)]
    # Two runs are told apart by style as well as colour.
    a, b = (_one_line(axes[0, 0], label) for label in RUNS)
    assert (a.get_color(), a.get_linestyle()) != (b.get_color(), b.get_linestyle())


def test_inputs_are_staircases_with_the_bounds():
    fig = plot_inputs(RUNS, title="Inputs")
    axes, legend = _assert_time_figure(fig, "Inputs", [["u_x [N]"], ["u_y [N]"], ["u_z [N]"]])
    # The bounds (±8 N, 2 and 22 N) lie outside the y ranges of these inputs: noted, not in the legend.
    assert "bounds" not in legend
    (note,) = [t.get_text() for t in fig.texts if "bounds" in t.get_text()]
    assert "u_x -8" in note and "u_z 22" in note
    res = RUNS["improved"]
    for j in range(3):
        line = _one_line(axes[j, 0], "improved")
        assert line.get_drawstyle() == "steps-post"  # u_k is held over [t_k, t_k+1)
        np.testing.assert_array_equal(line.get_xdata(), res.t)
        np.testing.assert_array_equal(line.get_ydata(), res.u[:, j])
        levels = sorted(float(ln.get_ydata()[0]) for ln in axes[j, 0].get_lines()
                        if ln.get_linestyle() == "--" and ln.get_label() not in RUNS)
        assert levels == [res.u_min[j], res.u_max[j]]


def test_velocities_against_the_reference():
    fig = plot_velocities(RUNS, title="Velocity")
    axes, legend = _assert_time_figure(fig, "Velocity", [["v_x [m/s]"], ["v_y [m/s]"], ["v_z [m/s]"]])
    assert "reference" in legend
    for j in range(3):
        for label, res in RUNS.items():
            np.testing.assert_array_equal(_one_line(axes[j, 0], label).get_ydata(), res.v[:, j])
        ref = _one_line(axes[j, 0], "reference")
        np.testing.assert_array_equal(ref.get_ydata(), RUNS["improved"].ref_v[:, j])
        assert ref.get_color() == "black"


def test_attitude_errors_and_rates_in_degrees():
    fig = plot_attitude(RUNS, title="Attitude")
    axes, _ = _assert_time_figure(
        fig, "Attitude",
        [["φ_d − φ [deg]", "dφ/dt [deg/s]"], ["θ_d − θ [deg]", "dθ/dt [deg/s]"], ["ψ_d − ψ [deg]", "dψ/dt [deg/s]"]],
        n_cols=2,
    )
    res = RUNS["mC/GMRES"]
    for j in range(3):
        np.testing.assert_array_equal(_one_line(axes[j, 0], "mC/GMRES").get_ydata(),
                                      res.attitude_error[:, j] * (180.0 / np.pi))
        np.testing.assert_array_equal(_one_line(axes[j, 1], "mC/GMRES").get_ydata(),
                                      res.euler_rate[:, j] * (180.0 / np.pi))
    rad = plot_attitude(res, degrees=False)
    assert rad.axes[0].get_ylabel() == "φ_d − φ [rad]"
    np.testing.assert_array_equal(rad.axes[0].get_lines()[0].get_ydata(), res.attitude_error[:, 0])


def test_trajectory_3d_draws_the_paths_reference_and_waypoints():
    waypoints = np.array([[0.0, 0.0, 0.4], [0.5, 0.3, 0.4]])
    fig = plot_trajectory_3d(RUNS, title="Flight", waypoints=waypoints)
    assert fig.get_suptitle() == "Flight"
    (ax,) = fig.axes
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x [m]", "y [m]", "z [m]")
    for label, res in RUNS.items():
        xs, ys, zs = _one_line(ax, label).get_data_3d()
        np.testing.assert_array_equal(np.column_stack([xs, ys, zs]), res.p)
    xs, ys, zs = _one_line(ax, "reference").get_data_3d()
    np.testing.assert_array_equal(np.column_stack([xs, ys, zs]), RUNS["improved"].ref_p)
    (marks,) = [c for c in ax.collections if c.get_label() == "waypoints"]
    np.testing.assert_array_equal(np.column_stack(marks._offsets3d), waypoints)
    # The legend sits above the axes, outside them.
    assert ax.get_legend() is None
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["improved", "mC/GMRES", "reference", "waypoints"]


def test_update_times_histogram_counts_every_update():
    fig = plot_update_times(RUNS, title="Update time", bins=20)
    (ax,) = fig.axes
    assert fig.get_suptitle() == "Update time"
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_xscale()) == ("update time [µs]", "updates", "log")
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    for i, (label, res) in enumerate(RUNS.items()):
        us = res.records.update_ns / 1e3
        bars = [p for p in ax.patches if p.get_facecolor()[:3] == matplotlib.colors.to_rgb(f"C{i}")]
        assert sum(p.get_height() for p in bars) == len(us)  # every update in some bin
        assert f"{label} (median {np.median(us):.1f} µs)" in legend
        medians = [ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_color() == f"C{i}"]
        assert medians == [np.median(us)]


def test_inputs_show_bounds_and_sequence_input(tmp_path):
    res = make_result()
    # u_z's upper bound just above the thrust: inside the y range, so drawn and named in the legend.
    near = SimResult(t=res.t, x=res.x, u=res.u, ref_p=res.ref_p, ref_v=res.ref_v, ref_a=res.ref_a,
                     u_min=res.u_min, u_max=np.array([8.0, 8.0, 11.0]), info=res.info)
    fig = plot_inputs([near, make_result(seed=2)])  # same labels: both kept
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert "improved" in labels and "improved (1)" in labels
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "bounds" in legend
    (bound,) = [ln for ln in fig.axes[2].get_lines() if ln.get_label() == "bounds"]
    assert float(bound.get_ydata()[0]) == 11.0


def test_save_figure_format_by_extension(tmp_path):
    fig = plot_position_errors(make_result())
    assert save_figure(fig, tmp_path / "e.pdf").read_bytes().startswith(b"%PDF")
    assert b"<svg" in save_figure(fig, tmp_path / "e.svg").read_bytes()[:500]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.pdf", "e.svg"]


def test_update_times_without_records_does_not_fail():
    res = make_result()
    empty = SimResult(t=res.t, x=res.x, u=res.u, ref_p=res.ref_p, ref_v=res.ref_v, ref_a=res.ref_a)
    assert isinstance(plot_update_times(empty), Figure)


def test_plotting_does_not_touch_pyplot_state():
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    plot_trajectory_3d(make_result())
    assert plt.get_fignums() == before


def test_bad_input_raises():
    with pytest.raises(ValueError, match="SimResult"):
        plot_inputs({"a": "not a result"})
    with pytest.raises(ValueError, match="at least one"):
        plot_inputs({})


def test_animation_gif(tmp_path):
    # A tiny result (6 samples -> 6 frames) keeps the test fast.
    path = animate_trajectory(make_result(K=6), tmp_path / "anim" / "flight.gif", fps=5, dpi=40)
    data = path.read_bytes()
    assert len(data) > 100 and data[:4] == b"GIF8"
    assert [p.name for p in path.parent.iterdir()] == ["flight.gif"]
    with pytest.raises(ValueError, match="fps"):
        animate_trajectory(make_result(K=6), tmp_path / "x.gif", fps=0)


def test_animation_downsamples_frames(tmp_path):
    from PIL import Image

    path = animate_trajectory(make_result(K=400), tmp_path / "long.gif", fps=30, max_frames=8, dpi=30)
    with Image.open(path) as im:
        assert im.n_frames <= 8


def test_a_long_run_is_drawn_through_its_extremes():
    # Reference: the series itself. A run of 200,000 samples with a one-sample spike is drawn with at most
    # MAX_LINE_POINTS (+ first and last) points per line, whose extremes, ends and times are the series'
    # exactly (tolerance 0: the drawn points are samples of it).
    from quadmpc.experiments.figure_style import MAX_LINE_POINTS

    base = make_result(200_000)
    x = base.x.copy()
    x[123_457, 0] += 3.0  # a spike in e_x, 3 m for one sample
    res = SimResult(t=base.t, x=x, u=base.u, ref_p=base.ref_p, ref_v=base.ref_v, ref_a=base.ref_a,
                    euler_d=base.euler_d, records=base.records, status=base.status, info=base.info,
                    u_min=base.u_min, u_max=base.u_max)
    err = res.position_error
    axes = np.asarray(plot_position_errors(res).axes)
    for j in range(3):
        line = _one_line(axes[j], "improved")
        x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
        assert len(y) <= MAX_LINE_POINTS + 2
        assert (y.max(), y.min()) == (err[:, j].max(), err[:, j].min())
        assert (x[0], x[-1]) == (res.t[0], res.t[-1]) and np.all(np.diff(x) > 0)
        np.testing.assert_array_equal(y, err[np.searchsorted(res.t, x), j])
    assert np.asarray(_one_line(axes[0], "improved").get_ydata()).max() > 2.9
    path = plot_trajectory_3d(res).axes[0].get_lines()[0]
    assert len(path.get_data_3d()[0]) <= MAX_LINE_POINTS + 2
