"""Tests of quadmpc.disturbances (gust events, schedules, presets, storms)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quadmpc.disturbances import (
    GUST_PRESET_NAMES,
    Disturbance,
    GustEvent,
    gust_preset,
    random_gust_storm,
)

STRONG = np.array([2.0, 0.1, 1.0])
SMALL = np.array([0.2, 0.1, 0.3])


def test_gust_integral_exact():
    # Reference: a gust d_s acting 0.2 s imparts ∫ F_ext/m dt = 0.2 d_s.
    # Exact integration of the piecewise-constant schedule; tolerance 1e-12.
    dist = Disturbance(gusts=(GustEvent(10.0, 0.2, STRONG),))
    np.testing.assert_allclose(dist.integrate(0.0, 30.0), 0.2 * STRONG, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dist.integrate(10.1, 30.0), 0.1 * STRONG, rtol=0, atol=1e-12)
    # Midpoint rule on a 1 ms grid: exact for a piecewise-constant integrand
    # whose jumps lie on the grid (all 200 midpoints in the gust see d_s).
    h = 1e-3
    mid = (np.arange(30_000) + 0.5) * h
    mass = 1.12
    forces = np.array([dist.force(t, np.zeros(3), mass) for t in mid[9_900:10_300]])
    np.testing.assert_allclose(forces.sum(axis=0) * h / mass, 0.2 * STRONG, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dist.accel_schedule(mid).sum(axis=0) * h, 0.2 * STRONG, rtol=0, atol=1e-12)


def test_rk4_on_aligned_grid_integrates_gust_exactly():
    # Reference: dv/dt = d(t) with the half-open gust [10, 10.25) and a binary
    # step h = 2^-10 s whose grid contains both jumps: RK4 loses 1/6 of a step
    # at the end and gains it at the start, so Δv = 0.25 d_s to 1e-12.
    dist = Disturbance(gusts=(GustEvent(10.0, 0.25, STRONG),))
    h = 2.0**-10
    v = np.zeros(3)
    for k in range(int(9.5 / h), int(10.75 / h)):
        t = k * h
        k1 = dist.accel_schedule(t)
        k2 = k3 = dist.accel_schedule(t + h / 2)
        k4 = dist.accel_schedule(t + h)
        v = v + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(v, 0.25 * STRONG, rtol=0, atol=1e-12)


def test_force_modes_and_half_open_interval():
    """Reference: F_ext = m d (acceleration, exact) and k_d (d − v) (drag, 1e-15 relative) on [start, end), 0 outside."""
    g = GustEvent(start=10.0, duration=0.2, vector=SMALL)
    acc = Disturbance(gusts=(g,))
    v = np.array([0.3, -0.2, 0.1])
    np.testing.assert_array_equal(acc.force(10.0, v, 2.0), 2.0 * SMALL)  # active at start
    np.testing.assert_array_equal(acc.force(10.1, v, 2.0), 2.0 * SMALL)
    np.testing.assert_array_equal(acc.force(g.end, v, 2.0), np.zeros(3))  # inactive at end
    np.testing.assert_array_equal(acc.force(9.999, v, 2.0), np.zeros(3))
    drag = Disturbance(gusts=(g,), mode="drag", drag_coefficient=0.7)
    np.testing.assert_allclose(drag.force(10.1, v, 2.0), 0.7 * (SMALL - v), rtol=1e-15)
    # Outside gusts the drag model exerts no force (nominal plant unchanged).
    np.testing.assert_array_equal(drag.force(5.0, v, 2.0), np.zeros(3))


def test_accel_schedule_shapes_and_superposition():
    dist = Disturbance(gusts=(GustEvent(1.0, 1.0, [1, 0, 0]), GustEvent(1.5, 1.0, [0, 2, 0])))
    assert dist.accel_schedule(0.5).shape == (3,)
    out = dist.accel_schedule([0.5, 1.2, 1.7, 2.2, 3.0])
    np.testing.assert_array_equal(out, [[0, 0, 0], [1, 0, 0], [1, 2, 0], [0, 2, 0], [0, 0, 0]])
    assert dist.accel_schedule(np.zeros((2, 4))).shape == (2, 4, 3)
    np.testing.assert_array_equal(dist.vector_at(1.7), [1, 2, 0])
    np.testing.assert_array_equal(dist.switch_times(), [1.0, 1.5, 2.0, 2.5])
    empty = Disturbance()
    assert empty.is_zero and empty.accel_schedule([1.0, 2.0]).shape == (2, 3)
    np.testing.assert_array_equal(empty.force(1.0, np.zeros(3), 1.0), np.zeros(3))


def test_presets():
    assert GUST_PRESET_NAMES == ("none", "small", "strong")
    strong = gust_preset("strong")
    assert [g.start for g in strong.gusts] == [10.0, 15.0, 20.0]
    assert all(g.duration == 0.2 and np.array_equal(g.vector, STRONG) for g in strong.gusts)
    small = gust_preset("small", times=(1.0,), duration=0.5, mode="drag")
    assert small.mode == "drag" and small.gusts == (GustEvent(1.0, 0.5, tuple(SMALL)),)
    assert gust_preset("none").gusts == () and gust_preset("none").is_zero
    with pytest.raises(ValueError, match="none.*small.*strong"):
        gust_preset("hurricane")


def test_serialisation_round_trip():
    dist = gust_preset("strong", mode="drag", drag_coefficient=0.3)
    data = json.loads(json.dumps(dist.to_dict()))
    assert Disturbance.from_dict(data) == dist


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(start=-1.0, duration=0.2, vector=STRONG), "start"),
        (dict(start=float("nan"), duration=0.2, vector=STRONG), "start"),
        (dict(start=1.0, duration=0.0, vector=STRONG), "duration"),
        (dict(start=1.0, duration=-0.2, vector=STRONG), "duration"),
        (dict(start=1.0, duration=float("inf"), vector=STRONG), "duration"),
        (dict(start=1.0, duration=0.2, vector=[1.0, 2.0]), "vector"),
        (dict(start=1.0, duration=0.2, vector=[1.0, np.nan, 2.0]), "vector"),
        (dict(start=1.0, duration=0.2, vector="abc"), "vector"),
    ],
)
def test_bad_gust_parameters(kwargs, name):
    with pytest.raises(ValueError, match=f"GustEvent.{name}"):
        GustEvent(**kwargs)


def test_bad_disturbance_parameters():
    g = GustEvent(1.0, 0.2, STRONG)
    with pytest.raises(ValueError, match="mode"):
        Disturbance(gusts=(g,), mode="tornado")
    with pytest.raises(ValueError, match="drag_coefficient"):
        Disturbance(gusts=(g,), drag_coefficient=0.0)
    with pytest.raises(ValueError, match=r"gusts\[1\]"):
        Disturbance(gusts=(g, (1.0, 0.2, STRONG)))
    with pytest.raises(ValueError, match="gusts"):
        Disturbance(gusts=g)
    assert Disturbance(gusts=[g]).gusts == (g,)  # a list is stored as a tuple
    with pytest.raises(ValueError, match="t0 <= t1"):
        Disturbance(gusts=(g,)).integrate(2.0, 1.0)


def test_random_storm_reproducible_and_bounded():
    a = random_gust_storm(seed=7, duration=60.0, rate=2.0, max_magnitude=3.0)
    b = random_gust_storm(seed=7, duration=60.0, rate=2.0, max_magnitude=3.0)
    c = random_gust_storm(seed=8, duration=60.0, rate=2.0, max_magnitude=3.0)
    assert a == b and a != c
    # Poisson count with mean 120: far from 0 (P(N < 60) is ~1e-9).
    assert len(a.gusts) > 60
    starts = np.array([g.start for g in a.gusts])
    assert np.all(np.diff(starts) >= 0) and starts.min() >= 0.0 and starts.max() < 60.0
    assert all(0.1 <= g.duration <= 0.5 for g in a.gusts)
    assert max(np.linalg.norm(g.vector) for g in a.gusts) <= 3.0 + 1e-12
    assert random_gust_storm(seed=1, duration=10.0, rate=0.0, max_magnitude=1.0).gusts == ()


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(duration=0.0), "duration"),
        (dict(rate=-1.0), "rate"),
        (dict(max_magnitude=math.inf), "max_magnitude"),
        (dict(gust_duration=(0.5, 0.1)), "gust_duration"),
        (dict(start=-2.0), "start"),
    ],
)
def test_random_storm_bad_parameters(kwargs, name):
    params = dict(seed=0, duration=10.0, rate=1.0, max_magnitude=1.0)
    params.update(kwargs)
    with pytest.raises(ValueError, match=name):
        random_gust_storm(**params)
