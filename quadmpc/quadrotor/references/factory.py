"""Named references: :data:`REFERENCE_NAMES` and :func:`make_reference`."""

from __future__ import annotations

import dataclasses
import types
from typing import Any, Mapping

from quadmpc.quadrotor.references.analytic import Circle, Figure8, Helix, Hover, Lissajous, Step
from quadmpc.quadrotor.names import REFERENCE_NAMES
from quadmpc.quadrotor.references.base import Reference

__all__ = ["make_reference"]

# Read-only view: the registry is configuration, not mutable module state.
_REFERENCE_CLASSES: Mapping[str, type] = types.MappingProxyType({
    "lissajous": Lissajous,
    "hover": Hover,
    "step": Step,
    "circle": Circle,
    "figure8": Figure8,
    "helix": Helix,
})


def make_reference(name: str, **kwargs: Any) -> Reference:
    """Build a named reference.

    Parameters
    ----------
    name : str
        One of :data:`REFERENCE_NAMES` (case-insensitive).
    **kwargs
        Parameters of the reference class (see each class).

    Returns
    -------
    Reference

    Raises
    ------
    ValueError
        For an unknown name (the message lists the valid names), an unknown
        keyword, or an invalid parameter.
    """
    key = str(name).strip().lower()
    if key not in _REFERENCE_CLASSES:
        raise ValueError(f"unknown reference {name!r}; valid names are {', '.join(REFERENCE_NAMES)}")
    cls = _REFERENCE_CLASSES[key]
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(kwargs) - set(valid))
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(unknown)} for reference {key!r}; "
            f"valid parameters are {', '.join(valid)}"
        )
    return cls(**kwargs)
