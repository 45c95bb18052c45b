"""The paper's video: an animated 3-D flight with its reference, written as a GIF (:func:`animate_trajectory`)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, Union

import numpy as np

from quadmpc.engine.io import atomic_path
from quadmpc.engine.validation import Int
from quadmpc.experiments.figure_style import REFERENCE_STYLE, label_of, new_figure, run_color
from quadmpc.quadrotor.results import SimResult

__all__ = ["animate_trajectory"]

PathLike = Union[str, "os.PathLike[str]"]

# fps, max_frames and dpi.
_AT_LEAST_ONE = Int(lo=1)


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
        _AT_LEAST_ONE.check(name, value)
    K = len(result)
    if K == 0:
        raise ValueError("animate_trajectory needs a result with at least one sample")
    frames = np.unique(np.linspace(0, K - 1, min(K, int(max_frames))).round().astype(int))
    p, ref, t = result.p, result.ref_p, result.t
    label = label_of(result, 0)

    fig = new_figure((5.5, 5.0))
    fig.set_dpi(dpi)
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.03, top=0.92)
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], label="reference", **REFERENCE_STYLE)
    (path_line,) = ax.plot([], [], [], color=run_color(0), linewidth=1.5, label=label)
    (marker,) = ax.plot([], [], [], color=run_color(0), marker="o", markersize=6, linestyle="")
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
