"""Results of a sweep: :func:`aggregate` per controller, :func:`plot_rmse_distribution`, :class:`SweepResult`.

:meth:`SweepResult.write` writes ``sweep.json``, ``sweep.md`` and ``sweep_rmse.png``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quadmpc.engine.io import atomic_write_text, strict_json
from quadmpc.experiments.rotorpy_options import describe_rotorpy
from quadmpc.experiments.sweep_spec import SweepSpec

__all__ = ["SweepResult", "aggregate", "plot_rmse_distribution"]

PathLike = Union[str, "os.PathLike[str]"]


def _record_float(value: Any) -> float:
    """A record's number back to float: records store non-finite values as None (strict JSON)."""
    return float("nan") if value is None else float(value)


def aggregate(records: Sequence[Mapping[str, Any]]) -> dict:
    """Per-controller summary of run records.

    Parameters
    ----------
    records : sequence of dict
        Records of :func:`run_one` (any order).

    Returns
    -------
    dict
        ``{"controllers": {name: summary}, "runs": int, "wall_s": float}``
        with, per controller (in order of first appearance):

        ``runs``, ``successes``, ``success_rate``
            A success is ``status == "ok"``, no bound violation and not
            ``degraded`` (the error stays above the threshold of
            :func:`~quadmpc.quadrotor.results.compute_metrics` after settling). A
            non-finite input is no criterion: it never reaches the plant
            (:func:`quadmpc.quadrotor.sim.simulate` ends the run with
            ``controller_error`` before applying it, already not ``ok``).
        ``degraded``
            Number of runs flagged degraded.
        ``rmse_after_5s_m``
            ``{"median", "p90", "worst"}`` (m) over the runs with a finite
            value (``numpy.percentile``, linear; worst = max); None if none.
        ``rmse_m_median`` (m), ``fallback_rate_mean``
            Over the runs with a finite value.
        ``failures``
            ``[{"index", "seed", "status", "degraded", "message"}]`` of the runs that are
            not successes.
        ``wall_s``
            Sum of the runs' wall times, s.

        The top-level ``wall_s`` is the sum over all runs (compute time,
        not the elapsed time of the sweep).
    """
    by_controller: dict[str, list[Mapping[str, Any]]] = {}
    for rec in records:
        by_controller.setdefault(str(rec["controller"]), []).append(rec)
    out: dict[str, Any] = {}
    for name, recs in by_controller.items():
        recs = sorted(recs, key=lambda r: int(r["index"]))
        success = [
            r["status"] == "ok" and r.get("bound_violations") == 0 and not r.get("degraded", False)
            for r in recs
        ]
        late = np.array([_record_float(r.get("rmse_after_5s_m")) for r in recs])
        late = late[np.isfinite(late)]
        whole = np.array([_record_float(r.get("rmse_m")) for r in recs])
        whole = whole[np.isfinite(whole)]
        fb = np.array([_record_float(r.get("fallback_rate")) for r in recs])
        fb = fb[np.isfinite(fb)]
        out[name] = {
            "runs": len(recs),
            "successes": int(sum(success)),
            "degraded": int(sum(bool(r.get("degraded")) for r in recs)),
            "success_rate": sum(success) / len(recs),
            "rmse_after_5s_m": {
                "median": float(np.median(late)) if late.size else None,
                "p90": float(np.percentile(late, 90)) if late.size else None,
                "worst": float(np.max(late)) if late.size else None,
            },
            "rmse_m_median": float(np.median(whole)) if whole.size else None,
            "fallback_rate_mean": float(np.mean(fb)) if fb.size else None,
            "failures": [
                {"index": int(r["index"]), "seed": int(r["seed"]), "status": r["status"],
                 "degraded": bool(r.get("degraded")),
                 "message": r["message"] or ("degraded: no longer tracks" if r.get("degraded") else "")}
                for r, ok in zip(recs, success) if not ok
            ],
            "wall_s": float(sum(_record_float(r.get("wall_s")) for r in recs if r.get("wall_s") is not None)),
        }
    return {
        "controllers": out,
        "runs": len(records),
        "wall_s": float(sum(c["wall_s"] for c in out.values())),
    }



# --------------------------------------------------------------------- results
def _new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, layout="constrained")
    # An explicit Agg canvas: rendering never depends on the pyplot backend.
    FigureCanvasAgg(fig)
    return fig


def plot_rmse_distribution(records: Union["SweepResult", Sequence[Mapping[str, Any]]], *,
                           title: Optional[str] = None) -> Figure:
    """Box plot of the position RMSE after 5 s per controller, runs overlaid.

    Parameters
    ----------
    records : SweepResult or sequence of run records
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        One box per controller (mm; log scale when the values are > 0 and
        span more than a decade), the
        individual runs as points; runs without a finite value are counted
        in the tick label.
    """
    recs = records.records if isinstance(records, SweepResult) else list(records)
    names: list[str] = []
    for r in recs:
        if r["controller"] not in names:
            names.append(r["controller"])
    fig = _new_figure((1.8 + 1.4 * max(len(names), 1), 4.0))
    ax = fig.subplots()
    data, labels = [], []
    for name in names:
        vals = np.array([_record_float(r.get("rmse_after_5s_m")) for r in recs if r["controller"] == name]) * 1e3
        finite = vals[np.isfinite(vals)]
        missing = vals.size - finite.size
        data.append(finite)
        labels.append(f"{name}\n(n={finite.size}" + (f", {missing} n/a)" if missing else ")"))
    positions = np.arange(1, len(names) + 1)
    nonempty = [i for i, d in enumerate(data) if d.size]
    if nonempty:
        ax.boxplot([data[i] for i in nonempty], positions=positions[nonempty], widths=0.5, showfliers=False)
        # Deterministic jitter: the figure is the same for the same records.
        rng = np.random.default_rng(0)
        for i in nonempty:
            ax.scatter(positions[i] + rng.uniform(-0.12, 0.12, data[i].size), data[i], s=12, alpha=0.6,
                       color=f"C{i % 10}", zorder=3)
        values = np.concatenate([data[i] for i in nonempty])
        # Log scale only where the values span more than a decade (a
        # linear axis reads better for tight distributions).
        if np.all(values > 0) and values.max() > 10.0 * values.min():
            ax.set_yscale("log")
    ax.set_xticks(positions, labels)
    ax.set_xlim(0.4, len(names) + 0.6)
    ax.set_ylabel("position RMSE after 5 s [mm]")
    ax.grid(True, axis="y", alpha=0.3)
    if title:
        ax.set_title(title)
    return fig


def _mm(value: Any) -> str:
    return "n/a" if value is None else f"{1e3 * float(value):.3f}"


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Outcome of :func:`run_sweep`.

    Parameters
    ----------
    spec : SweepSpec
    records : tuple of dict
        One record per run, ordered as :func:`expand`.
    aggregate : dict
        :func:`aggregate` of the records.
    wall_s : float
        Elapsed wall time of the sweep (including cluster start-up), s.
    resumed : int
        Runs whose record was read from ``out_dir`` instead of being run.
    """

    spec: SweepSpec
    records: tuple
    aggregate: dict
    wall_s: float
    resumed: int = 0

    def to_dict(self) -> dict:
        """JSON-serialisable content of ``sweep.json``."""
        return strict_json({"spec": self.spec.to_dict(), "wall_s": self.wall_s, "resumed": self.resumed,
                        "aggregate": self.aggregate, "records": list(self.records)})

    def markdown(self) -> str:
        """The per-controller summary as a Markdown table."""
        from quadmpc.quadrotor.results.metrics import DEFAULT_DEGRADED_THRESHOLD_M

        s, flight = self.spec, self.spec.flight
        plant = f"Plant `{flight.plant}`" + (f" ({describe_rotorpy(flight.rotorpy, seed='per run')})"
                                        if flight.plant == "rotorpy" else "")
        timing = ", ".join(
            [f"updates at {1.0 / s.update_period:g} Hz"]
            + ([f"preset {flight.preset} for the C/GMRES controllers"] if flight.preset is not None
               else [f"{flight.discretization} prediction"])
            + (["first interval = update period"] if flight.first_interval == "update" else [])
            + (["offset-free"] if flight.offset_free else [])
            + ([f"Kalman estimator at {flight.estimator_bandwidth:g} rad/s (C/GMRES controllers)"] if flight.estimator else [])
        )
        lines = [
            f"# Sweep: {s.scenario}, {s.runs} runs per controller",
            "",
            f"{plant}, N = {flight.horizon}, kmax = {flight.kmax}, {timing}, duration "
            f"{'default' if flight.duration is None else f'{flight.duration:g} s'}, master seed {s.seed}; "
            f"wall time {self.wall_s:.1f} s ({self.resumed} runs resumed from files).",
            "",
            "A success is status ok, no bound violation and not degraded "
            f"(median error after 5 s above {DEFAULT_DEGRADED_THRESHOLD_M:g} m).",
            "",
            "| controller | runs | successes | success rate | degraded | RMSE after 5 s median [mm] | p90 [mm] "
            "| worst [mm] | mean fallback rate | failures |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
        ]
        for name, a in self.aggregate["controllers"].items():
            fails = ", ".join(f"#{f['index']} {'degraded' if f.get('degraded') else f['status']}"
                              for f in a["failures"][:5])
            if len(a["failures"]) > 5:
                fails += f", … ({len(a['failures'])} in all)"
            fb = a["fallback_rate_mean"]
            r = a["rmse_after_5s_m"]
            lines.append(
                f"| {name} | {a['runs']} | {a['successes']} | {a['success_rate']:.2f} | {a.get('degraded', 0)} "
                f"| {_mm(r['median'])} "
                f"| {_mm(r['p90'])} | {_mm(r['worst'])} | {'n/a' if fb is None else f'{fb:.3f}'} "
                f"| {fails or '—'} |"
            )
        return "\n".join(lines) + "\n"

    def write(self, out_dir: PathLike) -> dict:
        """Write ``sweep.json`` (atomic), ``sweep.md`` and ``sweep_rmse.png`` into ``out_dir``.

        Returns
        -------
        dict
            ``{"json", "markdown", "plot"}`` paths.
        """
        from quadmpc.experiments.plotting import save_figure

        out = Path(out_dir)
        paths = {
            "json": atomic_write_text(out / "sweep.json",
                                      json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n"),
            "markdown": atomic_write_text(out / "sweep.md", self.markdown()),
        }
        fig = plot_rmse_distribution(self, title=f"{self.spec.scenario}: {self.spec.runs} runs per controller")
        paths["plot"] = save_figure(fig, out / "sweep_rmse.png")
        return paths
