"""The sensor (mocap noise, delay) every controller sees, and the delay compensation of the controllers.

References and tolerances:

- noise: the sample standard deviation of n = 20000 draws is within 3 % of the set σ (its own sampling
  error is σ/√(2n) = 0.5 %), the sample mean within 4 σ/√n of zero;
- delay: a whole number of periods gives the true state L earlier exactly (==); a fractional delay the
  linear interpolation, exact for a state linear in time (1e-12);
- compensation: with noise off and the plant equal to the model (the point-mass plant, RK4 exact for a
  piecewise-constant force), the compensated state equals the true current state to 1e-9 m, 1e-9 m/s;
- bad input: a latency negative or not shorter than the horizon N·δ refused, naming the field or option
  and the range, before any numerical library is imported.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadmpc.experiments.scenario import Scenario
from quadmpc.quadrotor.controller import Controller, validate_reset
from quadmpc.quadrotor.controllers import ControllerConfig
from quadmpc.quadrotor.estimation import EstimatorSettings, OffsetFreeController
from quadmpc.quadrotor.latency import LatencyCompensator, check_latency
from quadmpc.quadrotor.measurement import Measurement, MeasurementSettings
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants import PointMassPlant
from quadmpc.quadrotor.references import Hover
from quadmpc.quadrotor.sim import simulate

DT = 0.01


class _Probe(Controller):
    """Records the states it is handed and sends a known, time-varying force (N); optional bias input."""

    name = "probe"

    def __init__(self, params: VehicleParams = VehicleParams()) -> None:
        super().__init__()
        self._configure(DT, (-30.0,) * 3, (30.0,) * 3, params.hover_force)
        self.seen: list[np.ndarray] = []
        self.drag = None

    def set_disturbance(self, d) -> None:
        self.bias = np.asarray(d, dtype=float)

    def reset(self, t0, x0) -> None:
        validate_reset(t0, x0)
        self.seen = []

    def step(self, t, x) -> np.ndarray:
        self.seen.append(np.array(x, dtype=float))
        return self.hover_input + np.array([0.6 * np.sin(3.0 * t), 0.4 * np.cos(2.0 * t), 0.5 * np.sin(5.0 * t)])


# --------------------------------------------------------------------------------------------- noise
def test_noise_has_the_stated_sigma_and_is_reproducible():
    settings = MeasurementSettings(position_noise=1e-3, velocity_noise=2e-2, seed=7)
    sensor = Measurement(settings, DT)
    x = np.array([1.0, -2.0, 3.0, 0.5, 0.0, -0.5])
    sensor.reset(x)
    n = 20000
    draws = np.array([sensor.measure(x) for _ in range(n)]) - x
    sigma = np.array([1e-3] * 3 + [2e-2] * 3)
    np.testing.assert_allclose(draws.std(axis=0, ddof=1), sigma, rtol=0.03)
    assert np.all(np.abs(draws.mean(axis=0)) < 4.0 * sigma / np.sqrt(n))
    sensor.reset(x)
    again = np.array([sensor.measure(x) for _ in range(5)]) - x
    np.testing.assert_array_equal(again, draws[:5])  # the seed restarts at reset
    other = Measurement(MeasurementSettings(position_noise=1e-3, velocity_noise=2e-2, seed=8), DT)
    other.reset(x)
    assert not np.array_equal(other.measure(x) - x, draws[0])


# --------------------------------------------------------------------------------------------- delay
def _states(k: int) -> np.ndarray:
    t = k * DT
    return np.array([t, 2.0 * t, -t, 1.0, 2.0, -1.0]) + np.array([np.sin(7 * t), 0, 0, 0, np.cos(3 * t), 0])


def test_a_whole_number_of_periods_is_the_true_state_that_long_ago():
    sensor = Measurement(MeasurementSettings(latency=0.03), DT)
    assert (sensor.periods, sensor.fraction) == (3, 0.0)
    sensor.reset(_states(0))
    for k in range(40):
        y = sensor.measure(_states(k))
        np.testing.assert_array_equal(y, _states(max(k - 3, 0)))  # before t0 + L: the start state


def test_a_fractional_delay_interpolates_linearly():
    sensor = Measurement(MeasurementSettings(latency=0.025), DT)
    assert sensor.periods == 2 and sensor.fraction == pytest.approx(0.5, abs=1e-9)
    line = lambda k: np.array([k * DT, 1.0, 0.0, 2.0, 0.0, -k * DT])  # noqa: E731 - linear in time
    sensor.reset(line(0))
    for k in range(20):
        y = sensor.measure(line(k))
        if k >= 3:  # both neighbours of t_k − L are measured instants
            np.testing.assert_allclose(y, line(k - 2.5), rtol=0, atol=1e-12)


def test_the_simulator_hands_every_controller_the_late_state_and_keeps_the_true_one():
    probe = _Probe()
    result = simulate(probe, Hover(), PointMassPlant(outer_dt=DT), duration=0.5,
                      measurement=MeasurementSettings(latency=0.02))
    seen = np.array(probe.seen)
    np.testing.assert_array_equal(seen[2:], result.x[:-2, :6])
    np.testing.assert_array_equal(seen[:2], np.repeat(result.x[:1, :6], 2, axis=0))
    assert result.info["measurement"]["latency"] == 0.02


# --------------------------------------------------------------------------------------- compensation
@pytest.mark.parametrize("latency", [0.03, 0.025])
def test_compensation_recovers_the_current_state_with_a_known_model(latency):
    probe = _Probe()
    wrapped = LatencyCompensator(probe, latency, VehicleParams())
    result = simulate(wrapped, Hover(), PointMassPlant(outer_dt=DT), duration=0.6,
                      measurement=MeasurementSettings(latency=latency))
    seen = np.array(probe.seen)
    if latency == 0.03:  # exact delay, exact model: the true state now
        np.testing.assert_allclose(seen[3:], result.x[3:, :6], rtol=0, atol=1e-9)
    else:  # the interpolated measurement's error (second order in Δt) carries over, nothing else
        assert np.max(np.abs(seen[3:] - result.x[3:, :6])) < 1e-4
    uncompensated = np.max(np.abs(result.x[:-3, :6] - result.x[3:, :6]))
    assert uncompensated > 1e-3  # the test would notice a compensation that did nothing


def test_the_filter_compensates_inside_itself():
    probe = _Probe()
    wrapped = OffsetFreeController(probe, EstimatorSettings(), VehicleParams(), latency=0.03)
    result = simulate(wrapped, Hover(), PointMassPlant(outer_dt=DT), duration=0.6,
                      measurement=MeasurementSettings(latency=0.03))
    np.testing.assert_allclose(np.array(probe.seen)[3:], result.x[3:, :6], rtol=0, atol=1e-9)
    assert result.info["latency_compensation"]["latency_s"] == 0.03


def test_the_filter_tuned_for_noise_passes_less_noise_than_the_measurement():
    """σ of the handed state about the true one (point mass, 3 s, after 1 s): the tuned filter's below half the
    sensor's σ_p = 1 mm and σ_v = 20 mm/s (measured: 0.36 mm, 5.2 mm/s), the raw measurement's at σ (±10 %)."""
    noise = MeasurementSettings(position_noise=1e-3, velocity_noise=2e-2, seed=3)
    tuned = Scenario(mocap_noise=(1e-3, 2e-2)).tuned_estimator(EstimatorSettings(bandwidth=4.0))
    assert (tuned.position_noise, tuned.velocity_noise, tuned.feedback) == (1e-3, 2e-2, "filtered")
    assert Scenario().tuned_estimator(EstimatorSettings()) == EstimatorSettings()  # no noise: unchanged
    spread = {}
    for feedback in ("filtered", "measured"):
        probe = _Probe()
        wrapped = OffsetFreeController(probe, dataclasses.replace(tuned, feedback=feedback), VehicleParams())
        result = simulate(wrapped, Hover(), PointMassPlant(outer_dt=DT), duration=3.0, measurement=noise)
        err = np.array(probe.seen)[100:] - result.x[100:, :6]
        spread[feedback] = (err[:, :3].std(), err[:, 3:].std())
    assert spread["filtered"][0] < 0.5e-3 and spread["filtered"][1] < 10e-3
    np.testing.assert_allclose(spread["measured"], (1e-3, 2e-2), rtol=0.1)


# ---------------------------------------------------------------------------------------- bad input
def test_latency_outside_the_horizon_is_refused_naming_the_field_and_range():
    with pytest.raises(ValueError, match=r"^Scenario\.latency must be .*\[0, N·δ\) = \[0, 1\)"):
        Scenario(latency=1.0)
    with pytest.raises(ValueError, match=r"^Scenario\.compensate_latency must be .*\[0, 0\.5\)"):
        Scenario(horizon=5, compensate_latency=0.6)
    with pytest.raises(ValueError, match=r"^Scenario\.latency must be .*\[0, 10\] s, got -0\.01"):
        Scenario(latency=-0.01)
    with pytest.raises(ValueError, match=r"^latency must be .*\[0, N·δ\) = \[0, 1\)"):
        ControllerConfig(name="smc", latency=1.0)
    with pytest.raises(ValueError, match=r"^lat must be"):
        check_latency("lat", float("nan"), 10, 0.1)
    assert Scenario(latency=0.99).latency == 0.99


# ------------------------------------------------------------------------------- the commands' flights
def test_track_and_sweep_fly_the_scenarios_sensor():
    """track's flight and a sweep run see the sensor (a sweep run's noise seeded by the run's seed)."""
    from quadmpc.experiments.config import TrackSettings
    from quadmpc.experiments.sweep import run_one
    from quadmpc.experiments.sweep_spec import SweepSpec, expand
    from quadmpc.experiments.track import fly

    settings = TrackSettings.from_keys(controller="smc", plant="pointmass", duration=0.5, latency=0.2,
                                       mocap_noise=(1e-3, 0.0), seed=5)
    result = fly(settings, "smc")
    assert result.info["measurement"] == {"position_noise": 1e-3, "velocity_noise": 0.0, "latency": 0.2, "seed": 5}
    assert result.info["latency_compensation"]["latency_s"] == 0.2
    flight = Scenario(plant="pointmass", duration=1.0, latency=0.2, mocap_noise=(1e-3, 0.0))
    run = expand(SweepSpec(controllers=("smc",), scenario="nominal", runs=1, flight=flight))[0]
    assert run.flight.measurement(seed=run.seed).seed == run.seed
    quiet = expand(SweepSpec(controllers=("smc",), scenario="nominal", runs=1,
                             flight=Scenario(plant="pointmass", duration=1.0)))[0]
    noisy, clean = run_one(run), run_one(quiet)
    assert (noisy["latency"], noisy["mocap_noise"], clean["latency"]) == (0.2, [1e-3, 0.0], 0.0)
    assert noisy["status"] == clean["status"] == "ok" and noisy["rmse_m"] != clean["rmse_m"]


def test_compensation_with_a_force_lag_matches_the_lagged_model():
    """A plant whose acceleration follows the command through ḟ = (a − f)/τ (τ = 50 ms), integrated here by RK4 at
    0.1 ms: the compensated state equals its state now to 1e-9 m, 1e-9 m/s."""
    tau, latency, params = 0.05, 0.03, VehicleParams()
    g = np.array([0.0, 0.0, params.gravity])
    probe = _Probe()
    wrapped = LatencyCompensator(probe, latency, params, lag=tau)
    wrapped.reset(0.0, np.zeros(6))

    def rhs(s, a):
        return np.concatenate([s[3:6], s[6:9], (a - s[6:9]) / tau])

    state, true, sub = np.zeros(9), [], 100  # [p, v, f]; f = 0 at hover
    for k in range(60):
        true.append(state[:6].copy())
        y = true[max(k - 3, 0)] if k >= 3 else true[0]
        u = wrapped.step(k * DT, y)
        a, h = u / params.mass - g, DT / sub
        for _ in range(sub):
            k1 = rhs(state, a)
            k2 = rhs(state + h / 2 * k1, a)
            k3 = rhs(state + h / 2 * k2, a)
            k4 = rhs(state + h * k3, a)
            state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(np.array(probe.seen)[3:], np.array(true)[3:], rtol=0, atol=1e-9)
