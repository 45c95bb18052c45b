"""The baselines against the improved scheme, through the registry and the simulator."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.engine.settings import EngineSettings
from quadmpc.engine.solver import SETTINGS_INDEX
from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.names import CONTROLLER_NAMES
from quadmpc.quadrotor.disturbances import gust_preset
from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.results import ExitStatus
from quadmpc.quadrotor.sim import simulate
from quadmpc.quadrotor.solvers.cgmres import CgmresController


@pytest.fixture(scope="module")
def point_mass():
    return PointMassPlant().compile()


@pytest.fixture(scope="module")
def rigid_body():
    return RigidBodyPlant().compile()


def _run(name, plant, duration, **kw):
    ctrl = make_controller(ControllerConfig(name=name, **kw))
    return simulate(ctrl, Lissajous(), plant, duration=duration)


def test_cgmres_closed_loop_cost_within_one_percent_of_ipopt(point_mass):
    """Same OCP, no fallback: the closed-loop cost of `cgmres` (k_max = 5) vs `ipopt`
    (converged, tol 1e-10) over 30 s on the point mass; tolerance 1 % relative.
    (Measured: 23.253 vs 23.260, 0.03 %.)"""
    a = _run("cgmres", point_mass, 30.0)
    b = _run("ipopt", point_mass, 30.0)
    assert a.status is ExitStatus.OK and b.status is ExitStatus.OK
    ca_, cb = a.metrics()["closed_loop_cost"], b.metrics()["closed_loop_cost"]
    assert abs(ca_ - cb) <= 0.01 * cb, (ca_, cb)
    assert a.metrics()["fallbacks"] == 0


def test_mcgmres_dmax1_no_better_than_dmax10_under_strong_gusts(point_mass):
    """mC/GMRES with d_max = 1 runs, and tracks no better than with d_max = 10 under the
    strong gusts (RMSE after 5 s; measured 0.83 m vs 0.027 m at N = 5)."""
    gust = gust_preset("strong")
    res = {}
    for k in (1, 10):
        ctrl = make_controller(ControllerConfig(name="mcgmres", horizon=5, kmax=k))
        res[k] = simulate(ctrl, Lissajous(), point_mass, duration=22.0, disturbance=gust)
        assert res[k].status is ExitStatus.OK, res[k].message
    assert res[1].metrics()["rmse_after_5s_m"] >= res[10].metrics()["rmse_after_5s_m"]


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
@pytest.mark.parametrize("plant_name", ["pointmass", "rigid"])
def test_every_registered_controller_flies_without_bound_violations(name, plant_name, point_mass, rigid_body):
    """5 s lissajous at N = 5: OK, no bound violation (1e-9 N), finite inputs, whole-run RMSE below a
    0.2 m envelope (the start is 0.40 m off the reference)."""
    plant = point_mass if plant_name == "pointmass" else rigid_body
    result = _run(name, plant, 5.0, horizon=5)
    m = result.metrics()
    assert result.status is ExitStatus.OK, result.message
    assert m["bound_violations"] == 0
    assert np.all(np.isfinite(result.u))
    assert m["rmse_m"] < 0.2


def test_config_rejects_bad_combinations():
    with pytest.raises(ValueError, match="^name must be one of .improved."):
        ControllerConfig(name="lqr")
    with pytest.raises(ValueError, match="adaptive"):
        ControllerConfig(name="ipopt", adaptive=True)
    with pytest.raises(ValueError, match="horizon"):
        ControllerConfig(horizon=0)
    with pytest.raises(ValueError, match="offset_free"):
        ControllerConfig(name="ipopt", offset_free=True)
    with pytest.raises(ValueError, match="kmax"):  # checked at construction, not at make_controller
        ControllerConfig(horizon=5, kmax=16)


def test_registry_builds_one_engine_settings():
    """Each C/GMRES configuration is one EngineSettings: the quadrotor's default (strict) unless named otherwise."""
    improved = ControllerConfig(name="improved")
    assert improved.settings().engine == improved.engine_settings() == EngineSettings(dt=0.1, lyapunov="strict")
    assert ControllerConfig(name="improved-python").engine_settings() == improved.engine_settings()
    assert ControllerConfig(name="cgmres").engine_settings() == EngineSettings(dt=0.1, lyapunov="off")
    assert ControllerConfig(name="improved", lyapunov="ball", jvp="ad", kmax=3).engine_settings() == EngineSettings(
        dt=0.1, lyapunov="ball", jvp="ad", kmax=3)
    assert ControllerConfig(name="mcgmres").engine_settings() == EngineSettings(
        dt=0.1, lyapunov="off", preconditioner="none", eps0=1e-3, eps_min=1e-3)
    with pytest.raises(ValueError, match="runs no C/GMRES engine"):
        ControllerConfig(name="ipopt").engine_settings()


def test_registry_refuses_bad_solver_knobs_with_the_engine_message():
    with pytest.raises(ValueError, match=r"^EngineSettings.shift_stages must be an integer in \[0, 500\], got 501"):
        ControllerConfig(shift_stages=501)
    with pytest.raises(ValueError, match=r"^EngineSettings.precond_refresh must be an integer in \[0, 1000000\]"):
        ControllerConfig(precond_refresh=-1)
    with pytest.raises(ValueError, match="^precond_refresh must be an integer, got 1.5"):
        ControllerConfig(precond_refresh=1.5)
    for name in ("ipopt", "smc"):
        with pytest.raises(ValueError, match="available for the C/GMRES controllers"):
            ControllerConfig(name=name, shift_stages=1)


def test_precond_refresh_and_shift_stages_reach_the_native_engine(kernels_n10):
    """Set through the registry, both knobs are in the native engine's settings and change its updates;
    the fused update and the numpy twin agree on them (1e-9 relative)."""
    knobs = ControllerConfig(name="improved", precond_refresh=3, shift_stages=1)
    fused = CgmresController(knobs.settings(), libraries=kernels_n10)
    assert fused.engine.set[SETTINGS_INDEX["refresh"]] == 3 and fused.engine.set[SETTINGS_INDEX["shift"]] == 1
    twin = CgmresController(knobs.settings().replace(path="python"), libraries=kernels_n10)
    plain = CgmresController(ControllerConfig(name="improved").settings(), libraries=kernels_n10)
    x0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    runs = []
    for c in (fused, twin, plain):
        x = x0.copy()
        c.reset(0.0, x)
        us = []
        for k in range(20):
            u = c.step(0.1 * k, x)
            a = u / 1.12 - np.array([0.0, 0.0, 9.81])
            x = np.concatenate([x[:3] + 0.1 * x[3:] + 0.005 * a, x[3:] + 0.1 * a])
            us.append(u)
        runs.append(np.array(us))
    np.testing.assert_allclose(runs[1], runs[0], rtol=1e-9, atol=1e-9)
    assert not np.allclose(runs[0], runs[2], rtol=0, atol=1e-6)  # the knobs act
