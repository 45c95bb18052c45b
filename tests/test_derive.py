"""Controller settings derived from the vehicle (quadmpc.quadrotor.derive).

References: the paper's box and weights (quadmpc.quadrotor.params, the Ocp defaults); the scaling
argument of derive's module docstring (the OCP in accelerations is the same on every mass); the
characteristic polynomial of rotorpy's ``cmd_ctatt`` tilt loop with first-order motors.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadmpc.quadrotor import derive
from quadmpc.quadrotor.aux_law import SmcSettings
from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.estimation import EstimatorSettings, estimator_for_plant
from quadmpc.quadrotor.params import PAPER_R, VehicleParams
from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.presets import OFFSET_FREE_BANDWIDTH, derived_config, preset_config
from quadmpc.quadrotor.sim import simulate
from quadmpc.quadrotor.vehicle import force_box

#: rotorpy's crazyflie (``crazyflie_params.quad_params``): 30 g, 4 × 2.3e-8 × 2500² N, kp 310, kd 57, τ_m 72 ms.
CRAZYFLIE = derive.VehicleTerms(mass=0.03, inertia=(1.43e-5, 1.43e-5, 2.89e-5), thrust_max=4 * 2.3e-8 * 2500**2,
                                motor_time_constant=0.072, kp_att=310.0, kd_att=57.0)
#: The paper's vehicle on rotorpy (RotorpyVehicle()): 19.99 N, kp 544, kd 46.64, τ_m 5 ms.
PAPER_ROTORPY = derive.VehicleTerms(thrust_max=4 * 1.0e-5 * 707.0**2, motor_time_constant=0.005,
                                    kp_att=544.0, kd_att=46.64)


def test_the_paper_vehicle_gives_todays_box_exactly():
    # Reference: ControllerConfig's and Ocp's default box, (-8, -8, 2)-(8, 8, 22) N; exact equality.
    lo, hi = force_box(derive.VehicleTerms())
    assert lo == ControllerConfig().u_min and hi == ControllerConfig().u_max


def test_the_box_scales_with_the_hover_force():
    # Reference: the paper's box × m g / (1.12 × 9.81); relative tolerance 1e-12 (one product each).
    terms = derive.VehicleTerms(mass=0.03)
    lo, hi = force_box(terms)
    k = 0.03 / 1.12
    np.testing.assert_allclose(lo, np.array(derive.REFERENCE_BOX[0]) * k, rtol=1e-12)
    np.testing.assert_allclose(hi, np.array(derive.REFERENCE_BOX[1]) * k, rtol=1e-12)


def test_the_box_stays_within_the_thrust_limit():
    # Reference: the z bound at most thrust_max, the xy bound at most sqrt(T² − (m g)²); exact (min of two).
    for terms in (CRAZYFLIE, PAPER_ROTORPY):
        lo, hi = force_box(terms)
        hover = terms.mass * terms.gravity
        side = math.sqrt(terms.thrust_max**2 - hover**2)
        assert hi[2] == min(terms.thrust_max, derive.REFERENCE_BOX[1][2] * hover / (1.12 * 9.81))
        assert max(hi[0], hi[1], -lo[0], -lo[1]) <= side
        assert lo[2] < hover < hi[2]
    assert force_box(PAPER_ROTORPY)[1][2] == PAPER_ROTORPY.thrust_max  # 19.99 N, not 22 N


def test_the_box_options_and_bad_thrust():
    # Reference: min_thrust_fraction × m g and m g tan(tilt); relative tolerance 1e-12.
    lo, hi = force_box(derive.VehicleTerms(), min_thrust_fraction=0.3, tilt_limit=math.radians(20))
    hover = 1.12 * 9.81
    assert lo[2] == pytest.approx(0.3 * hover, rel=1e-12)
    assert hi[0] == pytest.approx(hover * math.tan(math.radians(20)), rel=1e-12) == -lo[1]
    with pytest.raises(ValueError, match="thrust_max"):
        force_box(dataclasses.replace(CRAZYFLIE, thrust_max=0.25))  # below the 0.294 N weight
    with pytest.raises(ValueError, match="min_thrust_fraction"):
        force_box(derive.VehicleTerms(), min_thrust_fraction=1.0)
    with pytest.raises(ValueError, match="tilt_limit"):
        force_box(derive.VehicleTerms(), tilt_limit=2.0)


def test_the_weights_scale_with_the_mass_squared():
    # Reference: R m² and ρ m² invariant (module docstring); the reference vehicle's bit for bit.
    assert derive.derived_weights(derive.VehicleTerms()) == {"R": PAPER_R, "rho": 1.0}
    for m in (0.03, 0.5, 5.0):
        w = derive.derived_weights(derive.VehicleTerms(mass=m))
        np.testing.assert_allclose(np.array(w["R"]) * m**2, np.array(PAPER_R) * 1.12**2, rtol=1e-12)
        assert w["rho"] * m**2 == pytest.approx(1.12**2, rel=1e-12)


def test_one_setting_flies_the_same_accelerations_on_every_mass():
    # Reference: derive's scaling argument: with the derived R, ρ and box the OCP in a = u/m is the
    # reference vehicle's, so the point-mass closed loop is the same. Tolerance 1e-6 m and 1e-5 m/s²
    # (measured 1e-8 m: the engine's finite-difference products and ε continuation are not scaled);
    # the unscaled settings on 0.5 kg differ by 4 cm.
    runs = {}
    for m in (1.12, 0.03, 5.0):
        terms = derive.VehicleTerms(mass=m)
        lo, hi = force_box(terms)
        config = ControllerConfig(name="cgmres", params=VehicleParams(mass=m), u_min=lo, u_max=hi,
                                  **derive.derived_weights(terms))
        result = simulate(make_controller(config), config.reference, PointMassPlant(params=config.params),
                          duration=2.0)
        runs[m] = (result.x[:, 0:3], result.u / m)
    for m in (0.03, 5.0):
        np.testing.assert_allclose(runs[m][0], runs[1.12][0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(runs[m][1], runs[1.12][1], rtol=0, atol=1e-5)


def test_the_smc_gains_scale_as_stated():
    # Reference: smc_gains' docstring, k1 = k1_ref (m/m_ref) r, k2 = k2_ref (m/m_ref), r = sqrt(kp/544);
    # relative tolerance 1e-12.
    assert derive.smc_gains(derive.VehicleTerms()) is derive.PRESET_SMC
    assert derive.smc_gains(PAPER_ROTORPY) is derive.PRESET_SMC  # kp 544: r = 1
    g = derive.smc_gains(derive.VehicleTerms(mass=0.027))
    assert (g.k1, g.k2) == pytest.approx((6.0 * 0.027 / 1.12, 7.0 * 0.027 / 1.12), rel=1e-12)
    slow = derive.VehicleTerms(mass=2.24, kp_att=544.0 / 4, kd_att=30.0)
    g = derive.smc_gains(slow, SmcSettings())
    assert (g.k1, g.k2) == pytest.approx((4.0 * 2.0 * 0.5, 4.0 * 2.0), rel=1e-12)
    assert (g.p1, g.gamma1, g.b) == (SmcSettings().p1, SmcSettings().gamma1, SmcSettings().b)


def test_the_force_lag_is_the_tilt_loops_slowest_real_pole():
    # Reference: τ_m s³ + s² + kd s + kp at s = −1/lag is zero (relative to kp, 1e-9); the
    # hummingbird gains' poles are −17.96, −43.8, −138.2 (lag 0.0557 s); the crazyflie's real pole
    # −5.78 (0.173 s), its complex pair −4.05 ± 27.0j (the ringing, not the lag).
    for terms, expected in ((PAPER_ROTORPY, 0.0557), (CRAZYFLIE, 0.173)):
        lag = derive.force_lag(terms)
        s = -1.0 / lag
        tm, kp, kd = terms.motor_time_constant, terms.kp_att, terms.kd_att
        assert abs(tm * s**3 + s**2 + kd * s + kp) < 1e-9 * kp
        assert lag == pytest.approx(expected, abs=5e-4)
    # Without motors, underdamped: no real pole, the mean delay kd/kp.
    assert derive.force_lag(derive.VehicleTerms(kp_att=400.0, kd_att=10.0)) == pytest.approx(10.0 / 400.0, rel=1e-12)
    assert derive.force_lag(derive.VehicleTerms(motor_time_constant=0.01)) == 0.01  # no attitude model
    with pytest.raises(ValueError, match="not stable"):
        derive.force_lag(derive.VehicleTerms(kp_att=1000.0, kd_att=10.0, motor_time_constant=0.1))


def test_vehicle_terms_refuse_bad_fields():
    with pytest.raises(ValueError, match="mass"):
        derive.VehicleTerms(mass=-1.0)
    with pytest.raises(ValueError, match="kd_att"):
        derive.VehicleTerms(kp_att=300.0)
    with pytest.raises(ValueError, match="thrust_max"):
        derive.VehicleTerms(thrust_max=0.0)


def test_derived_config_is_the_preset_on_the_paper_vehicle():
    # Reference: preset_config("offset-free", RigidBodyPlant()); the controllers' settings equal.
    plant = RigidBodyPlant()
    estimator = estimator_for_plant(plant, OFFSET_FREE_BANDWIDTH)
    for name in ("cgmres", "improved"):
        derived = derived_config(derive.VehicleTerms(), VehicleParams(), name, estimator=estimator)
        preset = preset_config("offset-free", plant, name=name)
        assert derived.settings() == preset.settings() and derived.estimator == preset.estimator


def test_derived_config_on_the_crazyflie():
    # Reference: the derivations above; the box holds the 0.294 N hover force (today's 2 N floor does not).
    params = VehicleParams(mass=0.03, inertia=CRAZYFLIE.inertia)
    config = derived_config(CRAZYFLIE, params, "improved")
    assert config.estimator.lag == derive.force_lag(CRAZYFLIE)
    assert config.estimator.max_thrust == CRAZYFLIE.thrust_max
    assert config.smc_gains == derive.smc_gains(CRAZYFLIE)
    assert (config.u_min, config.u_max) == force_box(CRAZYFLIE)
    # The plant's filter keeps its drag and thrust limit, takes the derived lag.
    given = EstimatorSettings(bandwidth=4.0, lag=0.05, drag=(0.1, 0.1, 0.2), max_thrust=0.575)
    config = derived_config(CRAZYFLIE, params, "cgmres", estimator=given)
    assert config.estimator == dataclasses.replace(given, lag=derive.force_lag(CRAZYFLIE))
    assert config.model_drag == (0.1, 0.1, 0.2)
    smc = derived_config(CRAZYFLIE, params, "smc")
    assert smc.smc_gains == derive.smc_gains(CRAZYFLIE, SmcSettings()) and smc.rate == 100.0


def test_rotorpy_terms_read_the_rotorpy_vehicle():
    # Reference: RotorpyVehicle()'s documented values: 4 × 1e-5 × 707² = 19.99 N, τ_m 5 ms, kp 544, kd 46.64.
    from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle

    terms = derive.rotorpy_terms(VehicleParams(), RotorpyVehicle(), drag=(0.25, 0.25, 0.49))
    assert terms == dataclasses.replace(PAPER_ROTORPY, drag=(0.25, 0.25, 0.49))


def test_controller_config_takes_R_and_P():
    # Reference: Ocp's R and P fields; None keeps the paper's (Ocp's defaults).
    config = ControllerConfig(name="cgmres", R=(0.5, 0.5, 0.25), P=(1.0, 2.0, 3.0, 4.0, 5.0, 6.0))
    assert config.ocp().R == (0.5, 0.5, 0.25) and config.ocp().P == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert ControllerConfig(name="cgmres").ocp() == ControllerConfig(name="cgmres", R=None, P=None).ocp()
    with pytest.raises(ValueError, match="R"):
        ControllerConfig(name="cgmres", R=(0.0, 1.0, 1.0))


def test_a_controller_for_a_vehicle_derives_every_setting_and_states_it():
    """preset_config and ControllerConfig(vehicle=) on rotorpy's crazyflie: each derived value in the configuration
    and in the controller's describe(). Reference: derive's functions and vehicle.force_box (exact equality)."""
    pytest.importorskip("rotorpy")
    from quadmpc.quadrotor.plant_factory import make_plant
    from quadmpc.quadrotor.vehicle import vehicle_from_name

    crazyflie = vehicle_from_name("crazyflie")
    plant = make_plant("rotorpy", crazyflie, 0.01)
    config = preset_config("offset-free", plant, name="improved")
    assert config.estimator.lag == derive.force_lag(crazyflie) == pytest.approx(0.173, abs=5e-4)
    assert (config.R, config.rho) == (derive.derived_weights(crazyflie)["R"], derive.derived_weights(crazyflie)["rho"])
    assert config.smc_gains == derive.smc_gains(crazyflie, derive.PRESET_SMC)
    assert (config.u_min, config.u_max) == force_box(crazyflie)
    desc = make_controller(config).describe()
    assert desc["R"] == list(config.R) and desc["u_max"] == list(config.u_max) and desc["mass"] == 0.03
    assert desc["smc_gains"]["k1"] == config.smc_gains.k1 and desc["estimator"]["lag"] == config.estimator.lag
    smc = ControllerConfig(name="smc", rate=100.0, vehicle=crazyflie)
    assert smc.smc_gains == derive.smc_gains(crazyflie, SmcSettings()) and smc.u_max == force_box(crazyflie)[1]
    # The paper vehicle: every derived value is the paper's own (the same OCP, ζ_aux and settings).
    paper = vehicle_from_name("paper")
    for name in ("improved", "cgmres", "mcgmres", "ipopt", "smc"):
        assert ControllerConfig(name=name, vehicle=paper).settings() == ControllerConfig(name=name).settings()


def test_the_crazyflie_flies_the_preset_on_rotorpy():
    """8 s of the lissajous on rotorpy's crazyflie (30 g, τ_m 72 ms) with the preset built for its plant: it
    diverged within 6 s with the paper vehicle's absolute settings. Reference: rotorpy's SE3 in the same run,
    4.94 mm RMSE after 5 s (benchmarks/bench_vehicles.py); bound: below it."""
    pytest.importorskip("rotorpy")
    from quadmpc.quadrotor.plant_factory import make_plant
    from quadmpc.quadrotor.vehicle import vehicle_from_name

    plant = make_plant("rotorpy", vehicle_from_name("crazyflie"), 0.01)
    config = preset_config("offset-free", plant)
    result = simulate(make_controller(config), config.reference, plant, duration=8.0)
    late = result.t >= 5.0
    err = np.linalg.norm(result.x[late, 0:3] - result.ref_p[late], axis=1)
    assert result.status.value == "ok" and float(np.sqrt(np.mean(err**2))) < 4.94e-3
