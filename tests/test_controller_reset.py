"""One argument order for every reset: ``reset(t0, x0, ...)``, time first as ``step(t, x)``.

A call in the old order ``reset(x0, t0)`` would silently swap time and state;
every reset checks ``t0`` as a finite real scalar first and refuses the
swapped call with a ValueError naming ``t0`` (and ``x0`` when the state is bad).
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from quadmpc.engine.closed_loop import EngineController
from quadmpc.engine.ipopt import IpoptOcpController
from quadmpc.engine.solver import Engine
from quadmpc.engine.validation import FieldError, check_start_time
from quadmpc.examples import cartpole
from quadmpc.experiments.fault_wrappers import ActuatorSaturation, SensorFault
from quadmpc.quadrotor.controller import Controller, validate_reset
from quadmpc.quadrotor.estimation import EstimatorSettings, OffsetFreeController
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.rotorpy.adapter import RotorpyController, RotorpySE3
from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings
from quadmpc.quadrotor.solvers.ipopt import IpoptController, IpoptSettings
from quadmpc.quadrotor.solvers.smc import SmcController

X0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
SWAPPED = r"t0 must be a finite number s, got array\(.*\(reset takes \(t0, x0, \.\.\.\): the time first\)"
QUADROTOR = ("cgmres", "smc", "ipopt", "offset-free", "sensor-fault", "saturation", "rotorpy-se3", "rotorpy-adapter")


@pytest.fixture(scope="module")
def cgmres(kernels_n10):
    return CgmresController(CgmresSettings(ocp=Ocp(horizon=10)), libraries=kernels_n10)


@pytest.fixture
def quadrotor_controller(request, kernels_n10, smc_library):
    """A fresh controller-like object of the quadrotor interface, by name."""
    name = request.param
    if name in ("rotorpy-se3", "rotorpy-adapter"):
        pytest.importorskip("rotorpy")
    inner = CgmresController(CgmresSettings(ocp=Ocp(horizon=10)), libraries=kernels_n10)
    make = {
        "cgmres": lambda: inner,
        "smc": lambda: SmcController(library=smc_library),
        "ipopt": lambda: IpoptController(IpoptSettings(ocp=Ocp(horizon=5))),
        "offset-free": lambda: OffsetFreeController(inner, EstimatorSettings(), VehicleParams()),
        "sensor-fault": lambda: SensorFault(inner, "nan", start=1.0, duration=0.5),
        "saturation": lambda: ActuatorSaturation(inner, (-5.0, -5.0, 0.0), (5.0, 5.0, 20.0)),
        "rotorpy-se3": lambda: RotorpySE3(Lissajous()),
        "rotorpy-adapter": lambda: RotorpyController(inner),
    }
    return make[name]()


@pytest.mark.parametrize("quadrotor_controller", QUADROTOR, indirect=True)
def test_quadrotor_reset_refuses_the_old_order_naming_t0(quadrotor_controller):
    with pytest.raises(ValueError, match=SWAPPED):
        quadrotor_controller.reset(X0, 0.0)
    quadrotor_controller.reset(0.0, X0)  # the new order works


@pytest.mark.parametrize("quadrotor_controller", QUADROTOR, indirect=True)
@pytest.mark.parametrize("t0", [math.nan, math.inf, -math.inf, True, "0", None, [0.0]])
def test_quadrotor_reset_refuses_a_bad_start_time(quadrotor_controller, t0):
    with pytest.raises(ValueError, match="^t0 must be a finite number s"):
        quadrotor_controller.reset(t0, X0)


@pytest.mark.parametrize("quadrotor_controller", QUADROTOR, indirect=True)
@pytest.mark.parametrize("x0", [np.zeros(5), np.full(6, np.nan), np.zeros((2, 6)), 0.0])
def test_quadrotor_reset_refuses_a_bad_state_naming_x0(quadrotor_controller, x0):
    with pytest.raises(ValueError, match="^x0 must"):
        quadrotor_controller.reset(0.0, x0)


@pytest.mark.parametrize("t0", [0, 0.5, np.float64(0.5), np.float32(0.5), np.int64(1), np.array(0.25)])
def test_numpy_and_integer_start_times_are_taken(cgmres, t0):
    cgmres.reset(t0, X0)
    u = cgmres.step(float(t0), X0)
    assert u.shape == (3,) and np.all(np.isfinite(u))
    assert validate_reset(t0, X0)[0] == float(t0)
    assert isinstance(check_start_time(t0), float)


def _quadrotor_parameters(cgmres):
    """The stage and global parameters of the quadrotor OCP at t = 0 (filled by the controller's reset)."""
    cgmres.reset(0.0, X0)
    return cgmres.engine.p_stage.copy(), cgmres.engine.p_global.copy()


def test_engine_reset_refuses_the_old_order_naming_t0(cgmres):
    p_stage, p_global = _quadrotor_parameters(cgmres)
    e = Engine(cgmres.engine.description, cgmres.engine.settings, library=cgmres.engine.lib)
    with pytest.raises(ValueError, match=SWAPPED):
        e.reset(X0, 0.0)
    with pytest.raises(ValueError, match="t0 must be a finite number s, got nan"):
        e.reset(math.nan, X0)
    with pytest.raises(ValueError, match="t0"):
        e.reset(True, X0)
    with pytest.raises(ValueError, match="x0 must be 6 finite numbers"):
        e.reset(0.0, X0[:5])
    assert e.reset(np.float64(0.0), X0, p_stage, p_global).converged


def test_engine_controller_reset_refuses_the_old_order_naming_t0(cgmres):
    p_stage, p_global = _quadrotor_parameters(cgmres)
    ctl = EngineController(cgmres.engine.description, cgmres.engine.settings, library=cgmres.engine.lib)
    with pytest.raises(ValueError, match=SWAPPED):
        ctl.reset(X0, 0.0, p_stage, p_global)
    ctl.reset(0.0, X0, p_stage, p_global)
    assert ctl.reset_info.converged


def test_engine_ipopt_controller_reset_refuses_the_old_order_naming_t0():
    s = cartpole.CartPoleSettings(horizon=5)
    ctl = IpoptOcpController(cartpole.description(s))
    P, x0 = np.zeros((6, 0)), np.zeros(4)
    with pytest.raises(ValueError, match=SWAPPED):
        ctl.reset(x0, 0.0, P, (0.0,))
    with pytest.raises(ValueError, match="t0"):
        ctl.reset(math.inf, x0, P, (0.0,))
    ctl.reset(np.float64(0.0), x0, P, (0.0,))


def _controller_like_classes():
    """Every class of quadmpc with a controller's reset (the disturbance observer's ``reset(x0)`` is not one)."""
    return [Controller, CgmresController, SmcController, IpoptController, OffsetFreeController, SensorFault,
            ActuatorSaturation, RotorpySE3, RotorpyController, Engine, EngineController, IpoptOcpController]


@pytest.mark.parametrize("cls", _controller_like_classes(), ids=lambda c: c.__name__)
def test_every_reset_takes_a_required_t0_first(cls):
    params = list(inspect.signature(cls.reset).parameters.values())
    assert [p.name for p in params[:3]] == ["self", "t0", "x0"]
    assert params[1].default is inspect.Parameter.empty and params[2].default is inspect.Parameter.empty


def test_check_start_time():
    assert check_start_time(1.5) == 1.5
    with pytest.raises(FieldError, match=r"^t0 must be a finite number s, got nan$"):
        check_start_time(math.nan)
    with pytest.raises(FieldError, match=r"^t0 must be a finite number s, got True \(a bool\)$"):
        check_start_time(True)
    with pytest.raises(FieldError, match=r"^start must be .*got \[0\.0, 1\.0\] \(reset takes \(t0, x0, \.\.\.\)"):
        check_start_time([0.0, 1.0], name="start")
    with pytest.raises(FieldError, match=r"the time first"):
        check_start_time([[0.0], [1.0, 2.0]])  # ragged: still array-like, not a time


# ------------------------------------------------------------------- the update grid of step(t, x)
GRID_CONTROLLERS = tuple(n for n in QUADROTOR if n != "rotorpy-adapter")  # the adapter speaks rotorpy's update()


@pytest.mark.parametrize("quadrotor_controller", GRID_CONTROLLERS, indirect=True)
def test_step_refuses_a_time_before_the_last_update_naming_both(quadrotor_controller):
    c = quadrotor_controller
    dt = c.dt
    c.reset(1.0, X0)
    c.step(1.0 + 2 * dt, X0)
    with pytest.raises(ValueError, match=rf"step at t = {1.0 + dt:.10g} s is before its last update at t = "
                                         rf"{1.0 + 2 * dt:.10g} s: time must not run backwards"):
        c.step(1.0 + dt, X0)
    with pytest.raises(ValueError, match=r"before its reset at t0 = 1 s"):
        c.reset(1.0, X0)
        c.step(1.0 - dt, X0)


@pytest.mark.parametrize("quadrotor_controller", GRID_CONTROLLERS, indirect=True)
def test_step_refuses_a_time_off_the_grid_naming_the_grid(quadrotor_controller):
    c = quadrotor_controller
    dt = c.dt
    c.reset(0.5, X0)
    with pytest.raises(ValueError, match=rf"off its update grid t0 \+ k·Δt = 0.5 \+ k·{dt:.10g} s \(k = 1.5\)"):
        c.step(0.5 + 1.5 * dt, X0)
    assert len(c.records().fallback) == 0  # refused before anything was computed


@pytest.mark.parametrize("quadrotor_controller", GRID_CONTROLLERS, indirect=True)
def test_step_takes_repeated_skipped_and_rounded_grid_times_and_a_new_grid_after_reset(quadrotor_controller):
    c = quadrotor_controller
    dt = c.dt
    c.reset(0.0, X0)
    times = [0.0, 0.0, 3 * dt, sum([dt] * 7)]  # a repeat, a skip, and k·Δt summed in floats (rounding ~1e-16)
    for t in times:
        assert np.all(np.isfinite(c.step(t, X0)))
    c.reset(0.25 * dt, X0)  # a new run starts a new grid: earlier and off the old one
    assert np.all(np.isfinite(c.step(0.25 * dt, X0)))
    assert np.all(np.isfinite(c.step(1.25 * dt, X0)))


def test_a_non_finite_time_is_a_bad_measurement_not_a_refusal(cgmres):
    """NaN for t is answered by the fallback as before (the grid checks finite times only)."""
    from quadmpc.engine.records import FALLBACK_NONFINITE

    cgmres.reset(0.0, X0)
    cgmres.step(0.1, X0)
    cgmres.step(math.nan, X0)
    assert cgmres.records().fallback[-1] == FALLBACK_NONFINITE
    cgmres.step(0.2, X0)


def test_engine_controllers_of_the_examples_check_the_grid(cgmres):
    p_stage, p_global = _quadrotor_parameters(cgmres)
    ctl = EngineController(cgmres.engine.description, cgmres.engine.settings, library=cgmres.engine.lib)
    ctl.reset(0.0, X0, p_stage, p_global)
    ctl.update(0.1, X0, p_stage, p_global)
    with pytest.raises(ValueError, match=r"EngineController.update at t = 0.05 s is before its last update at t = 0.1"):
        ctl.update(0.05, X0, p_stage, p_global)
    with pytest.raises(ValueError, match=r"off its update grid t0 \+ k·Δt = 0 \+ k·0.1 s \(k = 2.5\)"):
        ctl.update(0.25, X0, p_stage, p_global)
    s = cartpole.CartPoleSettings(horizon=5)
    ipopt = IpoptOcpController(cartpole.description(s))
    P, x0 = np.zeros((6, 0)), np.zeros(4)
    ipopt.reset(0.0, x0, P, (0.0,))
    with pytest.raises(ValueError, match=rf"IpoptOcpController.update at t = {0.5 * ipopt.dt:.10g} s is off its update grid"):
        ipopt.update(0.5 * ipopt.dt, x0, P, (0.0,))
