"""Reading and checking a CSV of timed waypoints, with numpy only (no CasADi, no scipy).

:meth:`CsvReference.from_file <quadmpc.quadrotor.references.waypoints.CsvReference.from_file>`
builds its spline from what :func:`read_waypoints` returns; a command checks
the rows (the start against ``--x0``) with it before anything heavy loads.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from typing import Union

import numpy as np

from quadmpc.quadrotor.references.checks import MAX_MAGNITUDE, MIN_KNOT_SPACING

__all__ = ["WaypointRows", "read_waypoints"]


@dataclass(frozen=True)
class WaypointRows:
    """The parsed rows of a waypoint CSV.

    Attributes
    ----------
    times : numpy.ndarray, shape (n,)
        Waypoint times, s, strictly increasing by at least ``MIN_KNOT_SPACING``.
    positions : numpy.ndarray, shape (n, 3)
        Waypoint positions, m.
    yaws : numpy.ndarray, shape (n,), or None
        Yaw, rad, when the file has a ``yaw`` column.
    """

    times: np.ndarray
    positions: np.ndarray
    yaws: Union[np.ndarray, None] = None


def _check_file_times(name: str, times: np.ndarray, where: list[str]) -> None:
    """The rules of :class:`CsvReference` on the times of a file, naming its rows (``where``) in the message."""
    for k in range(1, times.shape[0]):
        if not times[k] - times[k - 1] >= MIN_KNOT_SPACING:
            raise ValueError(
                f"{name}: {where[k]}: t = {float(times[k]):g} follows t = {float(times[k - 1]):g} of "
                f"{where[k - 1]}; times must be strictly increasing by at least {MIN_KNOT_SPACING} s"
            )
    for k in range(times.shape[0]):
        if abs(times[k]) > MAX_MAGNITUDE:
            raise ValueError(f"{name}: {where[k]}: t = {float(times[k]):g} s is outside [-1e6, 1e6] s")


def read_waypoints(path: Union[str, os.PathLike]) -> WaypointRows:
    """Parse and check a waypoint CSV (see :meth:`CsvReference.from_file` for the format).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    WaypointRows

    Raises
    ------
    ValueError
        Naming the file and the problem: unreadable file, missing column,
        unparsable or NaN value, fewer than 2 rows, non-increasing times.
    """
    name = os.fspath(path)
    try:
        # utf-8-sig: a byte-order mark (spreadsheet exports) is not part of the first column's name.
        with open(name, newline="", encoding="utf-8-sig") as handle:
            # (file line number, text): messages name the line an editor shows.
            lines = [
                (number, line) for number, line in enumerate(handle, start=1)
                if line.strip() and not line.lstrip().startswith("#")
            ]
    except OSError as exc:
        raise ValueError(f"{name}: cannot read reference CSV ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{name}: not a text CSV file (byte {exc.start} is not UTF-8); expected a header with t,x,y,z"
        ) from None
    if not lines:
        raise ValueError(f"{name}: empty reference CSV, expected a header with t,x,y,z")
    reader = csv.reader(line for _, line in lines)
    header = [column.strip().lower() for column in next(reader)]
    missing = [column for column in ("t", "x", "y", "z") if column not in header]
    if missing:
        raise ValueError(
            f"{name}: missing column(s) {', '.join(missing)}; header must contain t,x,y,z "
            f"(optional yaw), got {','.join(header)}"
        )
    wanted = ["t", "x", "y", "z"] + (["yaw"] if "yaw" in header else [])
    index = {column: header.index(column) for column in wanted}
    rows: list[list[float]] = []
    where: list[str] = []  # "data row 2 (line 3)" of each row
    for (line_number, _), row in zip(lines[1:], reader):
        at = f"data row {len(rows) + 1} (line {line_number})"
        values = []
        for column in wanted:
            try:
                values.append(float(row[index[column]]))
            except (IndexError, ValueError):
                cell = row[index[column]] if index[column] < len(row) else "<missing>"
                raise ValueError(f"{name}: {at}: column {column} is not a number: {cell!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{name}: {at}: NaN or infinite value")
        rows.append(values)
        where.append(at)
    if len(rows) < 2:
        raise ValueError(f"{name}: need at least 2 waypoint rows, got {len(rows)}")
    data = np.asarray(rows)
    _check_file_times(name, data[:, 0], where)
    return WaypointRows(times=data[:, 0].copy(), positions=data[:, 1:4].copy(),
                        yaws=data[:, 4].copy() if "yaw" in index else None)
