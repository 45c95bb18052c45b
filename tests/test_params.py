"""Tests for quadmpc.quadrotor.params (paper §4.1)."""

import dataclasses
import math

import pytest

from quadmpc.quadrotor.params import VehicleParams


def test_defaults_match_paper():
    """Defaults are the paper's §4.1 values (exact: they are literals)."""
    p = VehicleParams()
    assert p.mass == 1.12
    assert p.gravity == 9.81
    assert p.inertia == (0.01, 0.0082, 0.0148)
    assert isinstance(p.inertia, tuple)


def test_hover_force():
    """hover_force = m g; reference 1.12 * 9.81 = 10.9872 N, tolerance 1e-12 relative."""
    assert math.isclose(VehicleParams().hover_force, 10.9872, rel_tol=1e-12)
    assert math.isclose(VehicleParams(mass=2.0, gravity=10.0).hover_force, 20.0, rel_tol=1e-15)


def test_inertia_coerced_to_tuple_of_floats():
    p = VehicleParams(inertia=[1, 2, 3])
    assert p.inertia == (1.0, 2.0, 3.0)
    assert all(type(i) is float for i in p.inertia)
    hash(p)  # frozen + tuple fields: must stay hashable


def test_frozen():
    p = VehicleParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mass = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"mass": 0.0}, "mass"),
        ({"mass": -1.0}, "mass"),
        ({"mass": float("nan")}, "mass"),
        ({"mass": float("inf")}, "mass"),
        ({"mass": "heavy"}, "mass"),
        ({"mass": None}, "mass"),
        ({"mass": True}, "mass"),
        ({"gravity": 0.0}, "gravity"),
        ({"gravity": -9.81}, "gravity"),
        ({"inertia": (0.01, 0.0, 0.01)}, "inertia[1]"),
        ({"inertia": (0.01, 0.01, float("nan"))}, "inertia[2]"),
        ({"inertia": (0.01, 0.01)}, "inertia"),
        ({"inertia": 0.01}, "inertia"),
    ],
)
def test_validation_names_field(kwargs, field):
    with pytest.raises(ValueError, match=r"finite number") as info:
        VehicleParams(**kwargs)
    assert field in str(info.value)


def test_scaled():
    """scaled() multiplies mass and inertia, keeps gravity; tolerance 1e-15 relative."""
    p = VehicleParams()
    q = p.scaled(mass_scale=1.2, inertia_scale=0.5)
    assert q is not p
    assert math.isclose(q.mass, 1.12 * 1.2, rel_tol=1e-15)
    assert q.gravity == p.gravity
    for a, b in zip(q.inertia, p.inertia):
        assert math.isclose(a, 0.5 * b, rel_tol=1e-15)
    assert p.scaled() == p
    assert p == VehicleParams()  # original untouched


@pytest.mark.parametrize("kwargs, field", [
    ({"mass_scale": 0.0}, "mass_scale"),
    ({"mass_scale": -2.0}, "mass_scale"),
    ({"inertia_scale": float("nan")}, "inertia_scale"),
])
def test_scaled_rejects_bad_scales(kwargs, field):
    with pytest.raises(ValueError, match=field):
        VehicleParams().scaled(**kwargs)
