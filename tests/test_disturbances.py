"""Tests of quadmpc.quadrotor.disturbances (gust events, schedules, presets, storms).

The schedule queries are tested through the plant forcing that uses them
(:func:`quadmpc.quadrotor.plants.forcing.disturbance_inputs`), the simulator's only path to a gust.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quadmpc.quadrotor.disturbances import Disturbance, GustEvent, gust_preset, random_gust_storm
from quadmpc.quadrotor.names import GUST_PRESET_NAMES
from quadmpc.quadrotor.plants import disturbance_inputs

STRONG = np.array([2.0, 0.1, 1.0])
SMALL = np.array([0.2, 0.1, 0.3])


def test_gust_integral_exact():
    # Reference: a gust d_s acting 0.2 s imparts ∫ F_ext/m dt = 0.2 d_s.
    # Exact integration of the piecewise-constant schedule; tolerance 1e-12.
    dist = Disturbance(gusts=(GustEvent(10.0, 0.2, STRONG),))
    np.testing.assert_allclose(dist.integrate(0.0, 30.0), 0.2 * STRONG, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dist.integrate(10.1, 30.0), 0.1 * STRONG, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(dist.integrate(0.0, 10.0), np.zeros(3))
    # Vectorised over intervals (the form the plant forcing uses): shape (n, 3).
    lo = np.array([9.9, 10.05, 10.2])
    np.testing.assert_allclose(dist.integrate(lo, lo + 0.1), [0.0 * STRONG, 0.1 * STRONG, 0.0 * STRONG],
                               rtol=0, atol=1e-12)
    # Where it runs: the plant's per-inner-step forcing over the controller periods
    # [9.9, 10.0) … [10.2, 10.3) carries the same impulse, m ∫ d dt (1 ms steps,
    # mass 1.12 kg); the periods before and after the gust get no forcing at all.
    mass, h, n = 1.12, 1e-3, 100
    periods = [disturbance_inputs(dist, 0.1 * k, n, h, mass) for k in range(99, 103)]
    assert periods[0] is None and periods[3] is None
    impulse = sum(p.f_const.sum(axis=0) * h for p in periods[1:3])
    np.testing.assert_allclose(impulse / mass, 0.2 * STRONG, rtol=0, atol=1e-12)


def test_rk4_on_aligned_grid_integrates_gust_exactly():
    # Reference: dv/dt = d(t) with the half-open gust [10, 10.25) and a binary
    # step h = 2^-10 s whose grid contains both jumps: RK4 loses 1/6 of a step
    # at the end and gains it at the start, so Δv = 0.25 d_s to 1e-12.
    dist = Disturbance(gusts=(GustEvent(10.0, 0.25, STRONG),))
    h = 2.0**-10
    v = np.zeros(3)
    for k in range(int(9.5 / h), int(10.75 / h)):
        t = k * h
        k1 = dist.vector_at(t)
        k2 = k3 = dist.vector_at(t + h / 2)
        k4 = dist.vector_at(t + h)
        v = v + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(v, 0.25 * STRONG, rtol=0, atol=1e-12)


def test_forcing_modes_and_half_open_interval():
    """Reference: F_ext = m d (acceleration) and k_d (d − v) with wind d and drag k_d (drag) on [start, end), 0 outside.

    Checked on the plant forcing itself (quadmpc.quadrotor.plants.forcing.disturbance_inputs),
    1 ms inner steps; exact comparisons (no arithmetic beyond m·d and sums of one vector).
    """
    g = GustEvent(start=10.0, duration=0.2, vector=SMALL)
    acc = Disturbance(gusts=(g,))
    assert acc.active_at(10.0) and acc.active_at(10.1)
    assert not acc.active_at(g.end) and not acc.active_at(9.999)
    np.testing.assert_array_equal(acc.active_at([9.999, 10.0, 10.1999, 10.2]), [False, True, True, False])
    # Period [10.0, 10.1): every step inside the gust → f_const = m d in every row.
    d = disturbance_inputs(acc, 10.0, 100, 1e-3, 2.0)
    np.testing.assert_allclose(d.f_const, np.tile(2.0 * SMALL, (100, 1)), rtol=1e-12, atol=0)
    np.testing.assert_array_equal(d.wind, np.zeros((100, 3)))
    np.testing.assert_array_equal(d.drag, np.zeros(100))
    # The period that starts at the gust's end sees no force at all.
    assert disturbance_inputs(acc, 10.2, 100, 1e-3, 2.0) is None
    # Drag mode: wind = d and k_d while the gust acts (step midpoints), 0 outside.
    drag = Disturbance(gusts=(g,), mode="drag", drag_coefficient=0.7)
    d = disturbance_inputs(drag, 10.15, 100, 1e-3, 2.0)  # [10.15, 10.25): gust ends after 50 steps
    np.testing.assert_array_equal(d.drag, np.r_[np.full(50, 0.7), np.zeros(50)])
    np.testing.assert_array_equal(d.wind, np.r_[np.tile(SMALL, (50, 1)), np.zeros((50, 3))])
    np.testing.assert_array_equal(d.f_const, np.zeros((100, 3)))
    # A zero-vector gust in drag mode still drags (k_d (0 − v)): not "no disturbance".
    calm = Disturbance(gusts=(GustEvent(1.0, 1.0, (0.0, 0.0, 0.0)),), mode="drag")
    assert disturbance_inputs(calm, 1.0, 10, 1e-3, 1.0).drag.tolist() == [0.5] * 10


def test_schedule_shapes_and_superposition():
    dist = Disturbance(gusts=(GustEvent(1.0, 1.0, [1, 0, 0]), GustEvent(1.5, 1.0, [0, 2, 0])))
    assert dist.vector_at(0.5).shape == (3,)
    out = dist.vector_at([0.5, 1.2, 1.7, 2.2, 3.0])
    np.testing.assert_array_equal(out, [[0, 0, 0], [1, 0, 0], [1, 2, 0], [0, 2, 0], [0, 0, 0]])
    assert dist.vector_at(np.zeros((2, 4))).shape == (2, 4, 3)
    np.testing.assert_array_equal(dist.vector_at(1.7), [1, 2, 0])
    assert dist.overlaps(2.4, 2.6) and not dist.overlaps(2.5, 3.0) and not dist.overlaps(0.0, 1.0)
    empty = Disturbance()
    assert empty.vector_at([1.0, 2.0]).shape == (2, 3) and not empty.active_at(1.0)
    np.testing.assert_array_equal(empty.integrate(0.0, 5.0), np.zeros(3))
    assert disturbance_inputs(empty, 1.0, 10, 1e-3, 1.0) is None


def test_presets():
    assert GUST_PRESET_NAMES == ("none", "small", "strong")
    strong = gust_preset("strong")
    assert [g.start for g in strong.gusts] == [10.0, 15.0, 20.0]
    assert all(g.duration == 0.2 and np.array_equal(g.vector, STRONG) for g in strong.gusts)
    small = gust_preset("small", times=(1.0,), duration=0.5, mode="drag")
    assert small.mode == "drag" and small.gusts == (GustEvent(1.0, 0.5, tuple(SMALL)),)
    assert gust_preset("none").gusts == ()
    with pytest.raises(ValueError, match="none.*small.*strong"):
        gust_preset("hurricane")
    with pytest.raises(ValueError, match="gust preset name"):
        gust_preset(None)  # not a name (was a bare KeyError-free lookup; now the shared OneOf)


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
    with pytest.raises(ValueError, match="one shape"):
        Disturbance(gusts=(g,)).integrate([0.0, 1.0], 2.0)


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
