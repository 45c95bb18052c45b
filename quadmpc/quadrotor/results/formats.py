"""File formats of a result: exact ``.npz`` round trip, CSV table, JSON summary.

All writes are atomic (:mod:`quadmpc.engine.io`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Union

import numpy as np

from quadmpc.engine.io import atomic_path, atomic_write_text, strict_json
from quadmpc.engine.records import RECORD_FIELDS, UpdateRecords
from quadmpc.quadrotor.results.result import SAMPLE_FIELDS, ExitStatus, SimResult

__all__ = ["CSV_COLUMNS", "load_npz", "save_csv", "save_npz", "save_summary_json"]

PathLike = Union[str, "os.PathLike[str]"]

# Version of the npz layout written by save_npz (bump on incompatible change).
_NPZ_FORMAT_VERSION = 1


def save_npz(result: SimResult, path: PathLike) -> Path:
    """Save ``result`` to a compressed ``.npz`` file, atomically.

    Every array is stored bitwise, the records as ``records_<field>``, the
    status and message as strings and ``info`` as a JSON string, so that
    :func:`load_npz` returns an identical result (``SimResult.equals``). No
    pickled objects are written.

    Parameters
    ----------
    result : SimResult
    path : str or os.PathLike
        Destination (conventionally ``*.npz``; no suffix is appended).

    Returns
    -------
    pathlib.Path
    """
    arrays: dict[str, np.ndarray] = {name: getattr(result, name) for name, _ in SAMPLE_FIELDS}
    for name in RECORD_FIELDS:
        arrays[f"records_{name}"] = getattr(result.records, name)
    arrays["status"] = np.array(result.status.value)
    arrays["message"] = np.array(result.message)
    arrays["info_json"] = np.array(json.dumps(result.info, sort_keys=True))
    arrays["sim_wall_s"] = np.array(result.sim_wall_s)
    arrays["format_version"] = np.array(_NPZ_FORMAT_VERSION)
    for name in ("u_min", "u_max"):
        if getattr(result, name) is not None:
            arrays[name] = getattr(result, name)
    target = Path(path)
    with atomic_path(target) as tmp:
        # A file object, not a name: np.savez would append ".npz" to a name.
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
    return target


def load_npz(path: PathLike) -> SimResult:
    """Load a result written by :func:`save_npz`.

    Raises
    ------
    ValueError
        If the file is not a quadmpc result or has an unknown format version.
    """
    with np.load(Path(path), allow_pickle=False) as data:
        if "format_version" not in data.files:
            raise ValueError(f"{path} is not a quadmpc result file (no format_version)")
        version = int(data["format_version"])
        if version != _NPZ_FORMAT_VERSION:
            raise ValueError(
                f"{path} has result format version {version}; this quadmpc reads "
                f"version {_NPZ_FORMAT_VERSION}"
            )
        records = UpdateRecords(**{name: data[f"records_{name}"] for name in RECORD_FIELDS})
        return SimResult(
            **{name: data[name] for name, _ in SAMPLE_FIELDS},
            records=records,
            status=ExitStatus(str(data["status"])),
            message=str(data["message"]),
            info=json.loads(str(data["info_json"])),
            sim_wall_s=float(data["sim_wall_s"]),
            u_min=data["u_min"] if "u_min" in data.files else None,
            u_max=data["u_max"] if "u_max" in data.files else None,
        )


#: Column names of :func:`save_csv`, with units in the names.
CSV_COLUMNS: tuple[str, ...] = (
    "t_s",
    "x_m", "y_m", "z_m",
    "vx_m_s", "vy_m_s", "vz_m_s",
    "phi_rad", "theta_rad", "psi_rad",
    "phi_dot_rad_s", "theta_dot_rad_s", "psi_dot_rad_s",
    "ux_N", "uy_N", "uz_N",
    "thrust_N",
    "tau_x_Nm", "tau_y_Nm", "tau_z_Nm",
    "ref_x_m", "ref_y_m", "ref_z_m",
    "ref_vx_m_s", "ref_vy_m_s", "ref_vz_m_s",
    "ref_ax_m_s2", "ref_ay_m_s2", "ref_az_m_s2",
    "ref_yaw_rad",
    "phi_d_rad", "theta_d_rad", "psi_d_rad",
    "fext_x_N", "fext_y_N", "fext_z_N",
    "residual_norm", "iterations", "fallback", "horizon", "update_ns", "solver_ns",
)  # fmt: skip


def save_csv(result: SimResult, path: PathLike) -> Path:
    """Save the per-sample table of ``result`` as CSV, atomically.

    One header line (:data:`CSV_COLUMNS`, units in the names) and one row per
    controller instant. Floats are written with ``repr`` (shortest exact
    decimal), so the table reloads bitwise. The record columns of row k are
    those of update k; they are empty where the run has fewer updates than
    samples.

    Parameters
    ----------
    result : SimResult
    path : str or os.PathLike

    Returns
    -------
    pathlib.Path
    """
    K = len(result)
    float_cols = np.column_stack(
        [
            result.t, result.x, result.u, result.thrust, result.torque,
            result.ref_p, result.ref_v, result.ref_a, result.ref_yaw,
            result.euler_d, result.f_ext,
        ]
    ) if K else np.zeros((0, 36))  # fmt: skip
    rec = result.records
    n_rec = min(len(rec), K)
    lines = [",".join(CSV_COLUMNS)]
    for k in range(K):
        fields = [repr(v) for v in float_cols[k].tolist()]
        if k < n_rec:
            fields.append(repr(float(rec.residual_norm[k])))
            fields.extend(
                str(int(getattr(rec, n)[k]))
                for n in ("iterations", "fallback", "horizon", "update_ns", "solver_ns")
            )
        else:
            fields.extend([""] * 6)
        lines.append(",".join(fields))
    return atomic_write_text(path, "\n".join(lines) + "\n")


def save_summary_json(result: SimResult, path: PathLike, **metric_kwargs: Any) -> Path:
    """Write :meth:`SimResult.summary` as strict JSON (NaN → null), atomically.

    Parameters
    ----------
    result : SimResult
    path : str or os.PathLike
    **metric_kwargs
        Passed to :func:`compute_metrics`.

    Returns
    -------
    pathlib.Path
    """
    text = json.dumps(strict_json(result.summary(**metric_kwargs)), indent=2, allow_nan=False)
    return atomic_write_text(path, text + "\n")
