"""Array and JSON conversion helpers shared by the result containers (private)."""

from __future__ import annotations

import dataclasses
import enum
import os
from typing import Any, Mapping

import numpy as np


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _float_array(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """Read-only float64 copy of ``value`` with the exact ``shape`` (-1 = any)."""
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array, got {type(value).__name__}") from None
    if arr.ndim != len(shape) or any(s != -1 and a != s for a, s in zip(arr.shape, shape)):
        want = "(" + ", ".join("K" if s == -1 else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    return _readonly(arr)


def _int_array(value: Any, name: str) -> np.ndarray:
    """Read-only int64 1-D copy of ``value``; floats must be integral."""
    arr = np.asarray(value)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            raise ValueError(f"{name} must hold integers, got non-integral values")
    elif arr.dtype.kind not in "iub" and arr.size:
        raise ValueError(f"{name} must hold integers, got dtype {arr.dtype}")
    return _readonly(np.array(arr, dtype=np.int64, copy=True))


def _to_jsonable(obj: Any, where: str = "info") -> Any:
    """Convert ``obj`` to plain JSON types (dict/list/str/int/float/bool/None).

    numpy scalars and arrays, tuples, enums, paths and dataclasses are
    converted; mapping keys become strings. Anything else raises ValueError
    naming where it was found, so a non-serialisable ``info`` fails when the
    result is built rather than when it is saved.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, enum.Enum):
        return _to_jsonable(obj.value, where)
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return _to_jsonable(obj.tolist(), where)
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: _to_jsonable(getattr(obj, f.name), f"{where}.{f.name}")
            for f in dataclasses.fields(obj)
            if not f.name.startswith("_")
        }
    if isinstance(obj, Mapping):
        return {str(k): _to_jsonable(v, f"{where}[{k!r}]") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_jsonable(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise ValueError(f"{where} is not JSON-serialisable: {type(obj).__name__} {obj!r}")
