"""TOML vehicle files: read one into a :class:`~quadmpc.quadrotor.vehicle.Vehicle`, write one back.

The top level holds the :class:`~quadmpc.quadrotor.vehicle.Vehicle` fields
(``name``, ``mass``, ``inertia``, ``gravity``, ``thrust_max``, ...), the
``[rotors]`` table the :class:`~quadmpc.quadrotor.rotorpy.vehicle.RotorpyVehicle`
fields (rotorpy's ``quad_params`` under quadmpc's names). ``mass`` and
``inertia`` are required, and ``thrust_max`` unless ``[rotors]`` is given
(then it and the drag, motor time constant and attitude gains are the
rotors'). Every error names the file and the key. docs/vehicle.md has the
format and ``quadmpc/quadrotor/vehicles/`` example files.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any

from quadmpc.engine.validation import FieldError
from quadmpc.quadrotor.rotors import RotorpyVehicle

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["read_vehicle_file", "vehicle_toml"]

#: Keys of the top level (the fields of :class:`~quadmpc.quadrotor.vehicle.Vehicle` but ``rotors``) and of
#: ``[rotors]``.
TOP_KEYS: tuple[str, ...] = ("name", "mass", "inertia", "gravity", "thrust_max", "thrust_min", "drag",
                             "motor_time_constant", "kp_att", "kd_att", "u_min", "u_max")
ROTOR_KEYS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(RotorpyVehicle) if f.name != "inertia_products")
# Top-level keys a file must state, and the [rotors] keys (rotorpy's multirotor has no default for them).
_REQUIRED = ("mass", "inertia")
_ROTOR_REQUIRED = ("k_eta", "k_m", "rotor_speed_min", "rotor_speed_max", "tau_m", "kp_att", "kd_att")
# What a [rotors] table leaves out is rotorpy's multirotor's default (no aerodynamic term), not the hummingbird's.
_ROTOR_OPTIONAL = {"c_d": (0.0, 0.0, 0.0), "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0, "rotor_radius": None}
# Keys a file with [rotors] leaves to the rotors (written only when there are no rotors).
_DERIVED = ("thrust_max", "thrust_min", "drag", "motor_time_constant", "kp_att", "kd_att")


def _key_of(field: str) -> str:
    """The file's key of a FieldError's field (``Vehicle.mass`` -> ``mass``, ``RotorpyVehicle.k_eta`` ->
    ``rotors.k_eta``)."""
    if field.startswith("Vehicle."):
        return field.removeprefix("Vehicle.")
    if field.startswith("RotorpyVehicle."):
        return "rotors." + field.removeprefix("RotorpyVehicle.")
    return field


def _error(path: Path, key: str, text: str) -> FieldError:
    return FieldError(key, f"vehicle file {path.name}, key {key!r}: {text}")


def read_vehicle_file(path: Any, vehicle_cls: type) -> Any:
    """The vehicle of the TOML file ``path`` (module docstring), an instance of ``vehicle_cls``
    (:class:`~quadmpc.quadrotor.vehicle.Vehicle`, which calls this: the file format knows no vehicle class).

    Raises
    ------
    ValueError
        ``vehicle file <name>, key '<key>': <what is wrong and the valid range>``; or the file missing,
        unreadable or not TOML.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise FieldError("vehicle", f"vehicle file {path}: cannot be read ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FieldError("vehicle", f"vehicle file {path.name}: not valid TOML ({exc})") from None
    top = {k: v for k, v in data.items() if k != "rotors"}
    for key in top:
        if key not in TOP_KEYS:
            raise _error(path, key, "unknown key; valid: " + ", ".join(TOP_KEYS) + " and a [rotors] table")
    for key in _REQUIRED:
        if key not in top:
            raise _error(path, key, "missing (a vehicle file states its mass in kg and its inertia in kg·m²)")
    rotors = None
    if "rotors" in data:
        table = data["rotors"]
        if not isinstance(table, dict):
            raise _error(path, "rotors", "must be a table ([rotors]) of " + ", ".join(ROTOR_KEYS))
        for key in table:
            if key not in ROTOR_KEYS:
                raise _error(path, f"rotors.{key}", "unknown key; valid: " + ", ".join(ROTOR_KEYS))
        for key in _ROTOR_REQUIRED:
            if key not in table:
                raise _error(path, f"rotors.{key}", "missing (rotorpy's multirotor needs it; docs/vehicle.md)")
        if "rotor_pos" not in table and "arm_length" not in table:
            raise _error(path, "rotors.arm_length", "missing: [rotors] states arm_length (m, an X frame) or "
                                                    "rotor_pos (four hub positions, m)")
        values = {**_ROTOR_OPTIONAL, **table}
        if "rotor_pos" in values and "arm_length" not in values:
            values["arm_length"] = None  # hub positions given: the arm length is theirs
        try:
            rotors = RotorpyVehicle(**values)
        except FieldError as exc:
            raise _error(path, _key_of(exc.field), str(exc)) from None
    elif "thrust_max" not in top:
        raise _error(path, "thrust_max", "missing: without a [rotors] table the file states the largest "
                                         "collective thrust, a finite number >= m g N")
    top.setdefault("name", path.stem)
    try:
        return vehicle_cls(**top, rotors=rotors)
    except FieldError as exc:
        raise _error(path, _key_of(exc.field), str(exc)) from None


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"a vehicle file holds finite numbers only, got {value!r}")
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to a vehicle file")


def _lines(pairs: dict[str, Any]) -> list[str]:
    return [f"{key} = {_value(value)}" for key, value in pairs.items() if value is not None]


def vehicle_toml(vehicle: Any, vehicle_cls: type) -> str:
    """The TOML text of ``vehicle`` (a ``vehicle_cls``): read back by :func:`read_vehicle_file`, an equal vehicle."""
    top = {f.name: getattr(vehicle, f.name) for f in dataclasses.fields(vehicle_cls)
           if f.name not in ("rotors", "scaled_from")}  # a written copy is a vehicle of its own, checked as one
    if vehicle.rotors is not None:
        for key in _DERIVED:
            top.pop(key)
    name = re.sub(r"[\r\n]", " ", vehicle.name)
    top["name"] = name
    out = ["# quadmpc vehicle file (docs/vehicle.md): SI units, world z up, body axes x forward.", *_lines(top)]
    if vehicle.rotors is not None:
        rotors = dataclasses.asdict(vehicle.rotors)
        rotors.pop("inertia_products")  # the inertia matrix's, written above
        out += ["", "[rotors]", *_lines(rotors)]
        if vehicle.rotors.rotor_radius is None:
            out.append("# rotor_radius: not stated")
    return "\n".join(out) + "\n"
