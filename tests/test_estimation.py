"""The [p, v, d] Kalman filter and the offset-free C/GMRES built on it (quadmpc.quadrotor.estimation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.estimation import DisturbanceObserver, EstimatorSettings, OffsetFreeController
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants import PointMassPlant
from quadmpc.quadrotor.sim import simulate
from quadmpc.quadrotor.solvers.cgmres import CgmresController

P = VehicleParams()


def _fly_model(obs: DisturbanceObserver, d, c=(0.0, 0.0, 0.0), seconds=20.0, seed=0):
    """Drive the observer with the exact ZOH solution of v̇ = a − c v + d under random inputs."""
    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(seed)
    g = np.array([0.0, 0.0, P.gravity])
    c = np.asarray(c, dtype=float) / P.mass
    x = np.array([0.1, 0.0, 0.5, 0.0, 0.0, 0.0])
    obs.reset(x)
    u = np.array([0.0, 0.0, P.hover_force])
    for _ in range(int(round(seconds / obs.dt))):
        a = u / P.mass - g

        def rhs(_t, s):
            return np.concatenate([s[3:6], a - c * s[3:6] + d])

        x = solve_ivp(rhs, (0.0, obs.dt), x, rtol=1e-12, atol=1e-14).y[:, -1]
        obs.update(x, u)
        u = np.array([0.0, 0.0, P.hover_force]) + rng.normal(0.0, 0.5, 3)
    return obs.estimate


@pytest.mark.parametrize("dt", [0.1, 0.01, 0.001])
def test_defaults_give_a_stable_observer(dt):
    obs = DisturbanceObserver(EstimatorSettings(), P, dt)
    assert 0.0 < obs.spectral_radius < 1.0
    assert obs.gains.shape == (3, 3, 2)
    assert DisturbanceObserver(EstimatorSettings(lag=0.05), P, dt).gains.shape == (3, 4, 2)


@pytest.mark.parametrize("settings", [
    EstimatorSettings(),
    EstimatorSettings(drag=(0.25, 0.25, 0.49)),
    EstimatorSettings(drag=(0.25, 0.25, 0.49), bandwidth=3.0),
])
def test_constant_bias_is_estimated_exactly(settings):
    """The filter's model is the exact ZOH discretisation: a constant bias is
    recovered (reference: the bias flown, tolerance 1e-6 m/s² after 20 s at
    100 Hz, i.e. 10 time constants of the slowest pole)."""
    d = np.array([0.4, -0.3, 0.8])
    obs = DisturbanceObserver(settings, P, 0.01)
    np.testing.assert_allclose(_fly_model(obs, d, c=settings.drag), d, rtol=0, atol=1e-6)


def test_prediction_bias_removes_the_known_drag():
    obs = DisturbanceObserver(EstimatorSettings(drag=(0.5, 0.5, 1.0)), P, 0.01)
    obs.reset(np.zeros(6))
    x = np.array([0, 0, 0, 1.0, -2.0, 0.5])
    np.testing.assert_allclose(obs.prediction_bias(x), -np.array([0.5, -1.0, 0.5]) / P.mass, rtol=1e-15)


@pytest.mark.parametrize("field, value", [
    ("bandwidth", 0.0), ("bandwidth", -1.0), ("bandwidth", math.nan), ("bandwidth", True), ("bandwidth", "2"),
    ("position_noise", 0.0), ("velocity_noise", -1e-3), ("drag", (0.1, 0.1)), ("drag", (-0.1, 0.0, 0.0)),
    ("lag", -0.01), ("lag", 2.0), ("max_disturbance", 0.0),
])
def test_bad_settings_are_rejected(field, value):
    with pytest.raises(ValueError, match=field):
        EstimatorSettings(**{field: value})


def test_bandwidth_beyond_its_stable_range_is_rejected_before_any_work():
    # 0.2/Δt: 2 rad/s at 10 Hz, 20 rad/s at 100 Hz.
    with pytest.raises(ValueError, match=r"bandwidth must be in \(0, 0.2/Δt\] = \(0, 2\] rad/s"):
        DisturbanceObserver(EstimatorSettings(bandwidth=2.5), P, 0.1)
    DisturbanceObserver(EstimatorSettings(bandwidth=2.5), P, 0.01)
    with pytest.raises(ValueError, match="bandwidth"):
        ControllerConfig(name="cgmres", estimator=EstimatorSettings(bandwidth=2.5))
    ControllerConfig(name="cgmres", rate=100.0, estimator=EstimatorSettings(bandwidth=2.5))


def test_estimator_only_for_cgmres_and_not_with_offset_free():
    for name in ("ipopt", "smc"):
        with pytest.raises(ValueError, match="estimator"):
            ControllerConfig(name=name, estimator=EstimatorSettings())
    with pytest.raises(ValueError, match="offset_free"):
        ControllerConfig(name="cgmres", offset_free=True, estimator=EstimatorSettings())
    with pytest.raises(ValueError, match="set_disturbance"):
        OffsetFreeController(object(), EstimatorSettings(), P)


def test_set_disturbance_checks(kernels_n10):
    ctrl = CgmresController(ControllerConfig(name="cgmres").settings(), libraries=kernels_n10)
    for bad in ([1.0, 2.0], [math.nan, 0, 0], "abc"):
        with pytest.raises(ValueError, match="d must be"):
            ctrl.set_disturbance(bad)
    own = CgmresController(ControllerConfig(name="cgmres", offset_free=True).settings(), libraries=kernels_n10)
    with pytest.raises(ValueError, match="disturbance_gain"):
        own.set_disturbance(np.zeros(3))


def test_set_disturbance_fused_and_python_agree(kernels_n10):
    """An external d̂ shifts the prediction identically in the fused kernel and
    the numpy driver (reference: the 1e-9 agreement of the two paths)."""
    plant = PointMassPlant(params=P.scaled(1.2, 1.0)).compile()
    runs = []
    for name in ("improved", "improved-python"):
        config = ControllerConfig(name=name)
        ctrl = CgmresController(config.settings(), libraries=kernels_n10)
        wrapped = OffsetFreeController(ctrl, EstimatorSettings(bandwidth=1.0), P)
        runs.append(simulate(wrapped, config.reference, plant, duration=2.0))
        assert np.max(np.abs(wrapped.estimates()[-1])) > 0.1  # the bias is really in use
    np.testing.assert_allclose(runs[0].u, runs[1].u, rtol=1e-9, atol=1e-9)


def test_mass_mismatch_offset_is_removed(kernels_n10):
    """30 % heavier plant: without the estimator the pure NMPC settles with an
    offset (measured: up to 0.45 m); with it the offset goes (reference: the
    nominal run's RMSE after 5 s, 2.5 mm; tolerance: below 2× that)."""
    plant = PointMassPlant(params=P.scaled(1.3, 1.0)).compile()
    config = ControllerConfig(name="cgmres")
    plain = simulate(CgmresController(config.settings(), libraries=kernels_n10), config.reference, plant, duration=15.0)
    ctrl = OffsetFreeController(CgmresController(config.settings(), libraries=kernels_n10), EstimatorSettings(), P)
    est = simulate(ctrl, config.reference, plant, duration=15.0)
    assert est.status.name == "OK"
    assert plain.metrics()["rmse_after_5s_m"] > 0.1
    assert est.metrics()["rmse_after_5s_m"] < 5e-3
    # the bias of a 30 % heavier vehicle near hover: u = 1.3 m g is read as u/m − g = 0.3 g, so d̂_z ≈ −0.3 g
    np.testing.assert_allclose(ctrl.estimates()[-1][2], -0.3 * P.gravity, rtol=0.02)
    assert est.info["estimator"]["bandwidth"] == EstimatorSettings().bandwidth


def test_nominal_point_mass_is_unchanged(kernels_n10):
    """The exact model sees no bias: d̂ stays at rounding level and the run is the
    plain one (reference: the run without the estimator; tolerance 1e-7 N on u:
    a d̂ of 1e-12 m/s² moves the forward-difference products, step 1e-6, by ~1e-9 N)."""
    plant = PointMassPlant().compile()
    config = ControllerConfig(name="cgmres")
    plain = simulate(CgmresController(config.settings(), libraries=kernels_n10), config.reference, plant, duration=3.0)
    ctrl = OffsetFreeController(CgmresController(config.settings(), libraries=kernels_n10), EstimatorSettings(), P)
    est = simulate(ctrl, config.reference, plant, duration=3.0)
    assert np.max(np.abs(ctrl.estimates())) < 1e-9
    np.testing.assert_allclose(est.u, plain.u, rtol=0, atol=1e-7)


def test_registry_builds_the_wrapped_controller():
    c = make_controller(ControllerConfig(name="cgmres", rate=100.0, estimator=EstimatorSettings(bandwidth=3.0)))
    assert isinstance(c, OffsetFreeController) and c.name == "cgmres"
    assert c.dt == pytest.approx(0.01) and c.observer.dt == pytest.approx(0.01)


def test_thrust_limit_keeps_an_undeliverable_command_out_of_the_estimate():
    """Commands above max_thrust are applied at max_thrust by the (simulated) vehicle;
    with the limit in the filter d̂ is the true bias (reference: the bias flown,
    tolerance 1e-6 m/s² after 20 s at 100 Hz), without it d̂ absorbs the shortfall."""
    d = np.array([0.2, 0.0, -0.3])
    g = np.array([0.0, 0.0, P.gravity])
    out = {}
    for limit in (20.0, None):
        obs = DisturbanceObserver(EstimatorSettings(max_thrust=limit), P, 0.01)
        x = np.zeros(6)
        obs.reset(x)
        u = np.array([1.0, 0.0, 25.0])  # ‖u‖ > 20 N: the vehicle gives 20 N along u
        applied = u * 20.0 / np.linalg.norm(u)
        a = applied / P.mass - g + d
        for k in range(2000):
            t1 = 0.01 * (k + 1)
            x = np.concatenate([0.5 * a * t1 ** 2, a * t1])
            obs.update(x, u)
        out[limit] = obs.estimate
    np.testing.assert_allclose(out[20.0], d, rtol=0, atol=1e-6)
    assert np.max(np.abs(out[None] - d)) > 1.0
    with pytest.raises(ValueError, match="max_thrust"):
        EstimatorSettings(max_thrust=0.0)


def test_weights_and_smoothing_of_a_configuration():
    from quadmpc.quadrotor.params import PAPER_Q

    q = tuple(10 * v for v in PAPER_Q)
    ocp = ControllerConfig(name="cgmres", Q=q, rho=0.0).ocp()
    assert ocp.Q == q and ocp.rho == 0.0
    assert ControllerConfig(name="mcgmres").ocp().rho == 0.0 and ControllerConfig().ocp().rho == 1.0
    with pytest.raises(ValueError, match="Q"):
        ControllerConfig(Q=(1.0, 2.0))
    with pytest.raises(ValueError, match="rho"):
        ControllerConfig(rho=-1.0)


def test_track_settings_estimator():
    from quadmpc.experiments.config import SettingError, TrackSettings
    from quadmpc.quadrotor.inner import PidGains

    s = TrackSettings.from_keys(controller="cgmres", compare=("smc",), estimator=True, rate=100.0, estimator_bandwidth=4.0,
                      first_interval="update")
    est = s.controller_config("cgmres").estimator
    assert est.bandwidth == 4.0 and est.lag == pytest.approx(PidGains().kd[0] / PidGains().kp[0])
    assert s.controller_config("smc").estimator is None  # a compared smc flies without it
    assert s.controller_config("cgmres").ocp().first_step == pytest.approx(0.01)
    with pytest.raises(SettingError) as info:
        TrackSettings.from_keys(controller="cgmres", estimator=True, estimator_bandwidth=4.0).validate()  # 10 Hz: ≤ 2 rad/s
    assert info.value.key == "estimator_bandwidth"
    for bad in (dict(estimator=True, offset_free=True), dict(controller="smc", estimator=True),
                dict(estimator="yes"), dict(first_interval="half"), dict(estimator_bandwidth=0.0)):
        with pytest.raises(SettingError):
            TrackSettings.from_keys(**{"controller": "cgmres", **bad})


def test_estimator_for_rotorpy_knows_its_drag_and_thrust():
    from quadmpc.quadrotor.derive import force_lag
    from quadmpc.quadrotor.estimation import estimator_for_plant, rotor_drag_coefficients, rotor_thrust_limit

    pytest.importorskip("rotorpy")
    from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant
    from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle

    v = RotorpyVehicle()
    # the paper-hummingbird vehicle: hover at sqrt(m g / 4 k_eta) = 524.1 rad/s; ω_max = 707 rad/s
    np.testing.assert_allclose(rotor_drag_coefficients(P, v), (0.24947, 0.24947, 0.48636), rtol=1e-4)
    assert rotor_thrust_limit(v) == pytest.approx(19.994, rel=1e-4)
    est = estimator_for_plant(RotorpyPlant())
    assert est.lag == force_lag(RotorpyPlant().flown_vehicle) and est.max_thrust == pytest.approx(19.994, rel=1e-4)
    assert estimator_for_plant(RotorpyPlant(vehicle=RotorpyVehicle(aero=False))).drag == (0.0, 0.0, 0.0)
    assert estimator_for_plant(PointMassPlant()).lag == 0.0
