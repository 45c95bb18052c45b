"""Simulation results: data containers, metrics and file formats.

This package is data only (numpy, the standard library and the data-only
:mod:`quadmpc.quadrotor.params`); it imports no solver and no CasADi, so results can be loaded, analysed and plotted anywhere.

Modules
-------
:mod:`quadmpc.engine.records`
    :class:`UpdateRecords`: per-controller-update diagnostics (residual norm,
    iterations, fallback code, horizon, wall time) and :data:`FALLBACK_CODES`.
    The control loop builds them with :class:`quadmpc.engine.recording.RecordBuffer`.
:mod:`quadmpc.quadrotor.results.result`
    :class:`SimResult`, one closed-loop run sampled at the controller
    instants, and :class:`ExitStatus`, why it stopped.
:mod:`quadmpc.quadrotor.results.metrics`
    :func:`compute_metrics`, the metrics of a run, defined once and used
    everywhere.
:mod:`quadmpc.quadrotor.results.formats`
    :func:`save_npz` / :func:`load_npz` (exact binary round trip),
    :func:`save_csv` (spreadsheet table) and :func:`save_summary_json`. All
    writes are atomic (:mod:`quadmpc.engine.io`).

The public names of these modules are importable from ``quadmpc.quadrotor.results``.
"""

from quadmpc.quadrotor.results.formats import CSV_COLUMNS, load_npz, save_csv, save_npz, save_summary_json
from quadmpc.quadrotor.results.metrics import compute_metrics
from quadmpc.engine.records import FALLBACK_CODES, UpdateRecords
from quadmpc.quadrotor.results.result import ExitStatus, SimResult

__all__ = [
    "CSV_COLUMNS",
    "FALLBACK_CODES",
    "ExitStatus",
    "SimResult",
    "UpdateRecords",
    "compute_metrics",
    "load_npz",
    "save_csv",
    "save_npz",
    "save_summary_json",
]
