"""Control updates at a rate of their own: the update period Δt = 1/rate apart
from the shooting interval δ (ControllerConfig.rate, Scenario.rate)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadmpc.experiments.config import SettingError, TrackSettings
from quadmpc.quadrotor.controllers import ControllerConfig, check_rate, update_period
from quadmpc.quadrotor.description import stage_parameters
from quadmpc.quadrotor.plants import PointMassPlant
from quadmpc.quadrotor.sim import simulate
from quadmpc.quadrotor.solvers.cgmres import CgmresController
from quadmpc.quadrotor.solvers.ipopt import IpoptSettings
from quadmpc.quadrotor.solvers.smc import SmcControllerSettings


@pytest.fixture(scope="module")
def point_mass_100hz():
    return PointMassPlant(outer_dt=0.01).compile()


@pytest.fixture(scope="module")
def point_mass_10hz():
    return PointMassPlant(outer_dt=0.1).compile()


def _cgmres(config: ControllerConfig, kernels) -> CgmresController:
    return CgmresController(config.settings(), libraries=kernels)


def test_rate_of_the_shooting_interval_is_todays_timing(kernels_n10, point_mass_10hz):
    """rate = 1/δ gives the same settings and bit-identical runs as no rate (reference: the default, Δt = δ)."""
    base = ControllerConfig(name="improved")
    same = ControllerConfig(name="improved", rate=10.0)
    assert same.update_period == base.update_period == 0.1
    assert same.settings() == base.settings()
    runs = [simulate(_cgmres(c, kernels_n10), c.reference, point_mass_10hz, duration=3.0) for c in (base, same)]
    for name in ("t", "x", "u"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name
    assert np.array_equal(runs[0].records.fallback, runs[1].records.fallback)


def test_rate_reaches_every_controller(kernels_n10):
    """The update period of every controller is 1/rate while δ stays the OCP's step."""
    for name in ("improved", "cgmres", "mcgmres", "ipopt"):
        s = ControllerConfig(name=name, rate=100.0).settings()
        dt = s.dt if name == "ipopt" else s.update_period
        assert dt == pytest.approx(0.01, rel=1e-15) and s.ocp.step == 0.1, name
        if name != "ipopt":
            assert s.engine.dt == dt and s.engine.zeta is None, name  # the engine's default ζ = 1/Δt
            # mcgmres (ρ = 0) is another description: its own library.
            e = CgmresController(s, libraries=None if name == "mcgmres" else kernels_n10).engine
            assert e.dt == dt and e.zeta == pytest.approx(100.0, rel=1e-12), name  # one Newton-like step per update
    assert isinstance(ControllerConfig(name="ipopt", rate=100.0).settings(), IpoptSettings)
    smc = ControllerConfig(name="smc", rate=100.0).settings()
    assert isinstance(smc, SmcControllerSettings) and smc.dt == pytest.approx(0.01, rel=1e-15)


@pytest.mark.parametrize("rate", [5.0, 9.99, 0.0, -10.0, math.nan, math.inf, True, "100", None])
def test_bad_rate_is_rejected_before_any_work(rate):
    if rate is None:
        assert ControllerConfig(rate=None).update_period == 0.1
        return
    with pytest.raises(ValueError, match="rate"):
        ControllerConfig(name="cgmres", rate=rate)
    with pytest.raises(SettingError, match="rate") as info:
        TrackSettings.from_keys(controller="cgmres", rate=rate)
    assert info.value.key == "rate"


@pytest.mark.parametrize("rate", [30.0, 300.0, 2000.0, 1500.0])
def test_rate_must_divide_the_inner_loop_rate(rate):
    with pytest.raises(SettingError, match="inner-loop rate") as info:
        TrackSettings.from_keys(controller="cgmres", rate=rate)
    assert info.value.key == "rate"
    with pytest.raises(ValueError, match="whole number"):
        check_rate(rate, 1e-3)


def test_valid_rates():
    assert check_rate(100.0, 1e-3) == 10
    assert check_rate(1000.0, 1e-3) == 1
    assert check_rate(10.0, 1e-3) == 100
    assert update_period(100.0, 0.1) == 0.01
    settings = TrackSettings.from_keys(controller="cgmres", rate=250.0)
    assert settings.flight.update_period == 0.004
    assert settings.make_plant().outer_dt == 0.004  # the plant advances one update period per call
    assert settings.controller_config("cgmres").settings().update_period == 0.004


def test_high_rate_records_and_integral_state(kernels_n10, point_mass_100hz):
    """At 100 Hz: one record per update at t_k = kΔt, and ζ_aux's integral state
    c_{k+1} = c_k + u_nom,k/m Δt recomputed from the flown states (reference:
    the kernel's own smc function; tolerance 1e-12 m/s, the sum of 200 rounded terms)."""
    config = ControllerConfig(name="improved", rate=100.0)
    ctrl = _cgmres(config, kernels_n10)
    res = simulate(ctrl, config.reference, point_mass_100hz, duration=2.0)
    assert res.status.name == "OK"
    rec = res.records
    assert len(rec) == 200 == len(res.t)
    np.testing.assert_allclose(rec.t, 0.01 * np.arange(200), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rec.t, res.t)
    e = ctrl.engine
    aux = e.description.functions()["qe_aux"]  # (x, z, p_stage, p_global) -> (ζ_aux, ż = u_nom/m, V)
    x0 = res.x[0, :6]
    c = x0[3:6] - config.reference.evaluate(0.0).v
    for i in range(len(res.t)):
        ps0 = stage_parameters(config.reference, res.t[i], 1, config.dt)[0]
        zdot = np.array(aux(res.x[i, :6], c, ps0, e.p_global)[1]).ravel()
        c = c + zdot * 0.01
    np.testing.assert_allclose(e.z, c, rtol=0, atol=1e-12)
    # Every row's input is the applied one: u* or ζ_aux as the record says.
    assert set(np.unique(rec.fallback)) <= {0, 1}


def test_high_rate_fused_and_python_agree(kernels_n10, point_mass_100hz):
    """The fused kernel and the numpy driver at Δt = 0.01 s ≠ δ (reference: the
    1e-9 agreement of the two paths at Δt = δ, docs/engine.md "The numpy twin")."""
    runs = []
    for name in ("improved", "improved-python"):
        config = ControllerConfig(name=name, rate=100.0)
        runs.append(simulate(_cgmres(config, kernels_n10), config.reference, point_mass_100hz, duration=0.5))
    np.testing.assert_allclose(runs[0].u, runs[1].u, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(runs[0].records.fallback, runs[1].records.fallback)


def test_high_rate_tracks_at_least_as_well(kernels_n10, point_mass_10hz, point_mass_100hz):
    """Correcting the iterate ten times per shooting interval does not lose the
    lissajous (point mass, 6 s; reference: the 10 Hz run of the same controller)."""
    out = {}
    for rate, plant in ((10.0, point_mass_10hz), (100.0, point_mass_100hz)):
        config = ControllerConfig(name="cgmres", rate=rate)
        res = simulate(_cgmres(config, kernels_n10), config.reference, plant, duration=6.0)
        assert res.status.name == "OK"
        out[rate] = res.metrics()["rmse_after_5s_m"]
    assert out[100.0] <= 1.05 * out[10.0]


def test_describe_reports_the_update_period(kernels_n10):
    ctrl = _cgmres(ControllerConfig(name="cgmres", rate=100.0), kernels_n10)
    d = ctrl.describe()
    assert d["dt"] == pytest.approx(0.01) and ctrl.dt == pytest.approx(0.01)
    assert ctrl.settings.with_engine(dt=None).update_period == 0.1  # None falls back to δ


# ----------------------------------------------------------------- first interval = update period
def test_first_interval_validation():
    from quadmpc.quadrotor.ocp import Ocp

    for bad in (0.0, -0.01, 0.2, math.nan, True, "0.01"):
        with pytest.raises(ValueError, match="first_step"):
            Ocp(first_step=bad)
    with pytest.raises(ValueError, match="first_interval"):
        ControllerConfig(first_interval="half")
    ocp = ControllerConfig(name="cgmres", rate=100.0, first_interval="update").ocp()
    assert ocp.steps == (0.01,) + (0.1,) * 9
    np.testing.assert_allclose(ocp.stage_times(), [0.0] + [0.01 + 0.1 * i for i in range(10)], rtol=0, atol=1e-15)
    # With Δt = δ the "update" grid is the uniform one.
    assert ControllerConfig(first_interval="update").ocp().uniform


def test_non_uniform_grid_residual_is_the_gradient():
    """F = ∇_U J also with a first interval δ_0 ≠ δ (reference: CasADi's gradient
    of the condensed cost; tolerance 1e-10, that of tests/test_engine_description.py for the uniform grid)."""
    import casadi as ca

    ocp = ControllerConfig(name="cgmres", rate=100.0, first_interval="update", discretization="rk4").ocp()
    U, x0, t0, up, eps = ocp.symbols()
    F = ocp.residual_expr(U, x0, t0, up, eps)
    G = ca.gradient(ocp.cost_expr(U, x0, t0, up, eps), U)
    f = ca.Function("d", [U, x0, t0, up, eps], [F - G])
    rng = np.random.default_rng(3)
    for _ in range(3):
        Uv = np.tile([0.3, -0.2, 11.0], 10) + rng.normal(0, 0.5, 30)
        diff = np.asarray(f(Uv, rng.normal(0, 0.3, 6), 1.7, [0.1, 0.0, 11.0], 1e-3)).ravel()
        assert np.max(np.abs(diff)) < 1e-10


@pytest.mark.parametrize("disc", ["euler", "rk4"])
def test_non_uniform_grid_engine_residual_is_the_ocps(disc, kernels_n10, biased_cost_gradient):
    """The engine's residual on the grid (δ_0, δ, …) with an acceleration bias d equals the former
    Ocp's residual with its reference shifted by the bias's response (reference: CasADi's gradient
    of the biased condensed cost, tolerance 1e-10)."""
    from quadmpc.quadrotor.description import global_parameters

    ocp = ControllerConfig(name="cgmres", rate=100.0, first_interval="update", discretization=disc).ocp()
    d_val = np.array([0.3, -0.2, 0.9])
    grad = biased_cost_gradient(ocp, disc)
    st = ControllerConfig(name="cgmres", rate=100.0, first_interval="update", discretization=disc).settings()
    c = CgmresController(st, libraries=kernels_n10 if disc == "euler" else None)
    e = c.engine
    e.p_global[:] = global_parameters(ocp, bias=d_val)
    rng = np.random.default_rng(5)
    Uv = np.tile([0.0, 0.0, 11.0], 10) + rng.normal(size=30)
    x0v, upv = rng.normal(size=6) * 0.2, np.array([0.0, 0.0, 11.0])
    ps = stage_parameters(ocp.reference, 2.0, 10, ocp.step, first_step=ocp.first_step)
    got = e.residual(2.0, Uv, x0v, ps, upv, 1e-3)
    want = np.array(grad(Uv, x0v, 2.0, upv, 1e-3, d_val)).ravel()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)


def test_non_uniform_grid_fused_and_python_agree():
    """Fused kernel and numpy driver on the grid (Δt, δ, …) with an external bias
    (reference: the 1e-9 agreement of the two paths)."""
    from quadmpc.quadrotor.estimation import EstimatorSettings, OffsetFreeController
    from quadmpc.quadrotor.solvers.cgmres import build_kernels

    plant = PointMassPlant(params=ControllerConfig().params.scaled(1.2, 1.0), outer_dt=0.01).compile()
    base = ControllerConfig(name="improved", rate=100.0, first_interval="update", discretization="rk4")
    libs = build_kernels(base.settings())
    runs = []
    for name in ("improved", "improved-python"):
        config = dataclasses.replace(base, name=name)
        ctrl = OffsetFreeController(CgmresController(config.settings(), libraries=libs),
                                    EstimatorSettings(bandwidth=2.0), config.params)
        runs.append(simulate(ctrl, config.reference, plant, duration=0.5))
    np.testing.assert_allclose(runs[0].u, runs[1].u, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(runs[0].records.fallback, runs[1].records.fallback)


def test_ipopt_runs_at_the_same_rate(kernels_n10, point_mass_100hz):
    """IPOPT re-solves every Δt = 0.01 s like C/GMRES; the closed-loop costs of the
    two over 1 s agree (reference: IPOPT, the converged OCP; tolerance 1 %, as at Δt = δ)."""
    from quadmpc.quadrotor.solvers.ipopt import IpoptController

    costs = {}
    for name in ("ipopt", "cgmres"):
        config = ControllerConfig(name=name, rate=100.0)
        ctrl = IpoptController(config.settings()) if name == "ipopt" else _cgmres(config, kernels_n10)
        res = simulate(ctrl, config.reference, point_mass_100hz, duration=1.0)
        assert res.status.name == "OK" and len(res.records) == 100
        costs[name] = res.metrics()["closed_loop_cost"]
    assert abs(costs["cgmres"] - costs["ipopt"]) <= 0.01 * costs["ipopt"]
