"""Tests of quadmpc.engine.validation: one behaviour for every settings field.

Reference: the rules stated in the module docstring (bools and strings are not
numbers, 5.0 is not an integer, NaN never valid, messages name the field and
the range). Exact comparisons: the checks return the input converted to a
Python float/int/tuple without arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.engine.validation import (
    FieldError,
    Flag,
    Int,
    OneOf,
    OrNone,
    Real,
    Seq,
    Vector,
    check_fields,
    check_kmax,
    real_array,
)

DT = Real(lo=0.0, hi=10.0, lo_open=True, unit="s")


@pytest.mark.parametrize("value", [0.1, 10, 10.0, np.float64(2.5), np.int64(3), np.array(1.5), 5e-324])
def test_real_accepts_numbers_in_range(value):
    out = DT.check("dt", value)
    assert type(out) is float and out == float(value)


@pytest.mark.parametrize(
    "value", [0.0, -1.0, 10.000001, math.nan, math.inf, True, False, np.bool_(True), "0.1", None, [0.1], np.array([0.1])]
)
def test_real_rejects_out_of_range_bools_strings_and_sequences(value):
    with pytest.raises(FieldError) as err:
        DT.check("Plant.dt", value)
    msg = str(err.value)
    assert msg.startswith("Plant.dt must be a finite number in (0, 10] s, got ")
    assert err.value.field == "Plant.dt" and isinstance(err.value, ValueError)


def test_real_describes_every_kind_of_range():
    assert Real().describe() == "a finite number"
    assert Real(lo=0).describe() == "a finite number >= 0"
    assert Real(lo=0, lo_open=True, unit="N·s/m").describe() == "a finite number > 0 N·s/m"
    assert Real(hi=1, hi_open=True).describe() == "a finite number < 1"
    assert Real(lo=-1e6, hi=1e6).describe() == "a finite number in [-1000000, 1000000]"
    assert Real(lo=0, finite=False).check("x", math.inf) == math.inf
    with pytest.raises(FieldError):
        Real(finite=False).check("x", math.nan)


def test_bool_and_string_messages_say_their_type():
    with pytest.raises(FieldError, match=r"got True \(a bool\)"):
        Real(lo=0).check("GustEvent.start", True)
    with pytest.raises(FieldError, match=r"got '20' \(a string\)"):
        Real(lo=0).check("duration", "20")


def test_int_accepts_integral_types_only():
    spec = Int(lo=1, hi=100)
    assert spec.check("N", 5) == 5 and type(spec.check("N", np.int32(7))) is int
    for bad in (0, 101, 5.0, True, "5", None, 2.5):
        with pytest.raises(FieldError, match=r"^N must be an integer in \[1, 100\], got "):
            spec.check("N", bad)
    assert Int(lo=0).describe() == "an integer >= 0"
    assert Int().check("seed", -3) == -3


def test_flag_accepts_only_bools():
    assert Flag().check("adaptive", True) is True
    assert Flag().check("adaptive", np.bool_(False)) is False
    for bad in ("yes", 1, 0, None, "true"):
        with pytest.raises(FieldError, match=r"^CgmresSettings.predictor must be true or false \(a bool\), got "):
            Flag().check("CgmresSettings.predictor", bad)


def test_one_of_is_exact():
    spec = OneOf(("euler", "rk4"))
    assert spec.check("discretization", "rk4") == "rk4"
    for bad in ("RK4", "", None, 1):
        with pytest.raises(FieldError, match=r"^discretization must be one of 'euler', 'rk4', got "):
            spec.check("discretization", bad)
    # 1 == True in Python, but a bool is not the integer option.
    with pytest.raises(FieldError):
        OneOf((1, 2)).check("n", True)


def test_one_of_bare_shows_word_like_options_as_written():
    spec = OneOf(("rotorpy", "quadmpc"), bare=True)
    assert spec.check("inner", "quadmpc") == "quadmpc"
    assert spec.describe() == "one of rotorpy, quadmpc"
    with pytest.raises(FieldError, match=r"^inner must be one of rotorpy, quadmpc, got 'x' \(a string\)$"):
        spec.check("inner", "x")


def test_or_none():
    spec = OrNone(OneOf(("fd", "ad")))
    assert spec.check("jvp", None) is None and spec.check("jvp", "ad") == "ad"
    with pytest.raises(FieldError, match=r"^jvp must be None or one of 'fd', 'ad', got 'x'"):
        spec.check("jvp", "x")


def test_vector_and_seq():
    vec = Vector(Real(lo=0, lo_open=True, unit="kg·m²"), 3)
    assert vec.check("inertia", [1, 2.0, np.float64(3)]) == (1.0, 2.0, 3.0)
    assert vec.check("inertia", np.array([1.0, 2.0, 3.0])) == (1.0, 2.0, 3.0)
    with pytest.raises(FieldError, match=r"^inertia must be a sequence of 3 items, each a finite number > 0 kg·m², got \[1, 2\] \(2 items\)"):
        vec.check("inertia", [1, 2])
    with pytest.raises(FieldError, match=r"^inertia\[1\] must be a finite number > 0 kg·m², got 0"):
        vec.check("inertia", [1, 0, 3])
    for bad in ("abc", 3.0, None, np.zeros((3, 1))):
        with pytest.raises(FieldError, match=r"^inertia must be a sequence of 3 items"):
            vec.check("inertia", bad)
    horizons = Seq(Int(lo=1, hi=100), min_len=1, unique=True)
    assert horizons.check("BenchSettings.horizons", (5, 10)) == (5, 10)
    with pytest.raises(FieldError, match=r"^BenchSettings.horizons must be a sequence of 1 or more distinct items, each an integer in \[1, 100\], got 5$"):
        horizons.check("BenchSettings.horizons", 5)
    with pytest.raises(FieldError, match="repeated items"):
        horizons.check("BenchSettings.horizons", [5, 5])
    with pytest.raises(FieldError, match=r"^BenchSettings.horizons\[1\] must be an integer in \[1, 100\], got 0"):
        horizons.check("BenchSettings.horizons", [5, 0])
    assert Seq(Int(), min_len=2, max_len=2).describe().startswith("a sequence of 2 items")
    assert Seq(Int(), min_len=0, max_len=3).describe().startswith("a sequence of 0 to 3 items")


def test_check_fields_stores_normalised_values_on_frozen_dataclass():
    from dataclasses import FrozenInstanceError, dataclass

    @dataclass(frozen=True)
    class Demo:
        dt: float = 1
        flags: tuple = (True,)

        def __post_init__(self):
            check_fields(self, dt=DT, flags=Seq(Flag(), min_len=1))

    d = Demo(dt=np.float64(0.5), flags=[False, True])
    assert type(d.dt) is float and d.dt == 0.5 and d.flags == (False, True)
    with pytest.raises(FrozenInstanceError):
        d.dt = 1.0  # type: ignore[misc]
    with pytest.raises(FieldError, match=r"^Demo.dt must be a finite number in \(0, 10\] s, got 0"):
        Demo(dt=0)


def test_check_kmax_is_the_one_statement_of_the_rule():
    assert check_kmax("kmax", 30, 30) == 30
    for bad in (0, 31, 5.0, True):
        with pytest.raises(FieldError, match=r"^kmax must be an integer in \[1, 3N\] = \[1, 30\], got "):
            check_kmax("kmax", bad, 30)


def test_real_array_rejects_bools_strings_and_ragged_input():
    np.testing.assert_array_equal(real_array("times", (0, 1.5), "times"), [0.0, 1.5])
    np.testing.assert_array_equal(real_array("p", np.arange(6).reshape(2, 3), "p"), np.arange(6.0).reshape(2, 3))
    assert real_array("p", [[0, 1, 2], [3, 4, 5]], "p").shape == (2, 3)
    for bad in (("0", "1"), (True, 2.0), np.array([True, False]), [[0, 1], [2]], 3.0, None, [object()]):
        with pytest.raises(FieldError, match=r"^times must be 1-D numbers \(s\), got "):
            real_array("times", bad, "1-D numbers (s)")
