"""One number rule for every settings class of the package (quadmpc.engine.validation's specs).

Reference: the rule of :mod:`quadmpc.engine.validation` — a numeric field takes
Python and numpy numbers alike (``np.float32``, ``np.int64``), refuses NaN,
strings and bools with a ``ValueError`` that names the field. Every frozen
dataclass of the package whose name ends in ``Settings``, ``Spec`` or
``Config`` and that has defaults for all its fields is checked, field by field.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil

import numpy as np
import pytest

import quadmpc


def _settings_classes() -> dict:
    found = {}
    for info in pkgutil.walk_packages(quadmpc.__path__, "quadmpc."):
        if info.name == "quadmpc.__main__":
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if (inspect.isclass(obj) and dataclasses.is_dataclass(obj) and obj.__module__ == module.__name__
                    and name.endswith(("Settings", "Spec", "Config"))):
                found[f"{obj.__module__}.{name}"] = obj
    return found


def _default_constructible() -> list:
    out = []
    for qual, cls in sorted(_settings_classes().items()):
        try:
            base = cls()
        except TypeError:  # required fields: not a settings object with defaults (e.g. KernelSpec, RunSpec)
            continue
        for f in dataclasses.fields(base):
            value = getattr(base, f.name)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                out.append(pytest.param(cls, f.name, id=f"{qual.rsplit('.', 1)[1]}.{f.name}"))
    return out


CASES = _default_constructible()


def test_the_rule_covers_the_main_settings_classes():
    names = {p.id.split(".")[0] for p in CASES}
    assert {"EngineSettings", "CgmresSettings", "SmcSettings", "ControllerConfig"} <= names


@pytest.mark.parametrize("cls, name", CASES)
def test_numeric_field_takes_numpy_numbers_and_refuses_nan_and_strings(cls, name):
    base = cls()
    value = getattr(base, name)
    as_numpy = np.int64(value) if isinstance(value, int) else np.float32(value)
    if isinstance(value, float) and float(np.float32(value)) != value:
        as_numpy = np.float64(value)  # a float32 rounding of the default may leave its range
    dataclasses.replace(base, **{name: as_numpy})
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(base, **{name: float("nan")})
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(base, **{name: "1"})
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(base, **{name: True})
