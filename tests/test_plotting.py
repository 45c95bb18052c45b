"""Tests of quadmpc.plotting: every figure builds headless and saves."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless, set before anything imports pyplot

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from quadmpc.disturbances import gust_preset  # noqa: E402
from quadmpc.plotting import (  # noqa: E402
    animate_trajectory,
    plot_attitude,
    plot_inputs,
    plot_position_errors,
    plot_trajectory_3d,
    plot_update_times,
    plot_velocities,
    save_figure,
)
from quadmpc.results import ExitStatus, SimResult, UpdateRecords  # noqa: E402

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


def test_inputs_show_bounds_and_sequence_input(tmp_path):
    fig = plot_inputs([make_result(), make_result(seed=2)])  # same labels: both kept
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert "bounds" in labels
    assert "improved" in labels and "improved (1)" in labels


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
