"""Linear drag D in the C/GMRES prediction model (a runtime global parameter of the quadrotor engine).

The model is ``v̇ = u/m − g e3 + d − D∘v/m`` with u_r = m(a_r + g e3 − d) + D∘v_r;
ζ_aux and the Lyapunov check's V̇ use the same model. With D = d = 0 it is the
paper's model (the recorded regression of ``tests/test_engine_regression.py``
checks the bits; here: ζ_aux equals the standalone law exactly).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.description import GLOBAL_LAYOUT, N_GLOBAL, global_parameters, stage_parameters
from quadmpc.quadrotor.estimation import DisturbanceObserver, EstimatorSettings, OffsetFreeController
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings, build_kernels, controller_description
from quadmpc.quadrotor.aux_law import SmcSettings
from quadmpc.quadrotor.solvers.smc import smc_function

D_VAL = np.array([0.2495, 0.2495, 0.4864])  # rotorpy's rotor drag, N·s/m
BIAS = np.array([0.3, -0.2, 0.9])  # m/s²


@pytest.fixture(scope="module")
def drag_kernels():
    """Kernels of the default OCP (N = 10) described with the drag term."""
    return build_kernels(CgmresSettings(ocp=Ocp(horizon=10), model_drag=True))


def test_drag_term_is_described_only_on_request():
    """Without ``model_drag`` the description does not depend on the drag slots (the paper's kernel, and its
    speed); with it, f, the stage cost, ζ_aux and V̇ do."""
    drag_slots = GLOBAL_LAYOUT["drag"]
    for flag in (False, True):
        d = controller_description(CgmresSettings(ocp=Ocp(horizon=10), model_drag=flag))
        D = d.p_global[drag_slots]
        for expr in (d.f, d.stage_cost, d.lyapunov.u_aux, d.lyapunov.V_dot):
            assert ca.depends_on(expr, D) == flag


def test_global_layout_has_the_drag():
    ocp = Ocp(horizon=6)
    pg = global_parameters(ocp, bias=BIAS, drag=D_VAL)
    assert pg.shape == (N_GLOBAL,) == (24,)
    np.testing.assert_array_equal(pg[GLOBAL_LAYOUT["drag"]], D_VAL)
    np.testing.assert_array_equal(global_parameters(ocp)[GLOBAL_LAYOUT["drag"]], np.zeros(3))


@pytest.mark.parametrize("disc", ["euler", "rk4"])
def test_compiled_residual_with_drag_equals_the_symbolic_gradient(disc, biased_cost_gradient):
    """The compiled engine's F with D and d as global parameters == ∇_U J of the OCP written out
    symbolically (model v̇ = u/m − g e3 + d − D∘v/m, u_r = m(a_r + g e3 − d) + D∘v_r); tolerance 1e-10."""
    ocp = Ocp(horizon=6, discretization=disc)
    grad = biased_cost_gradient(ocp, disc, drag=True)
    c = CgmresController(CgmresSettings(ocp=ocp, model_drag=True))
    e = c.engine
    e.p_global[:] = global_parameters(ocp, bias=BIAS, drag=D_VAL)
    rng = np.random.default_rng(7)
    Uv = np.tile([0.0, 0.0, 11.0], 6) + rng.normal(size=18)
    x0v, upv = rng.normal(size=6) * 0.5, np.array([0.0, 0.0, 11.0])
    got = e.residual(2.0, Uv, x0v, stage_parameters(ocp.reference, 2.0, 6, ocp.step), upv, 1e-3)
    want = np.array(grad(Uv, x0v, 2.0, upv, 1e-3, BIAS, D_VAL)).ravel()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)
    # and the drag is not a no-op: the residual without it differs
    e.p_global[:] = global_parameters(ocp, bias=BIAS)
    assert np.max(np.abs(e.residual(2.0, Uv, x0v, stage_parameters(ocp.reference, 2.0, 6, ocp.step), upv, 1e-3)
                         - want)) > 1e-3


def _aux_reference(ctrl, t, x, z, u_star, d, D):
    """ζ_aux, V̇(u*), V̇(ζ_aux) of the model with bias d and drag D, from the standalone ζ_aux (numpy)."""
    params = ctrl.settings.ocp.params
    m, g = params.mass, np.array([0.0, 0.0, params.gravity])
    zeta0, s, u_nom, a_r, _ = (np.array(a, dtype=float).ravel()
                               for a in smc_function(SmcSettings(), ctrl.settings.ocp.reference, params)(x, t, z))
    zeta = zeta0 - m * d + D * x[3:6]
    zc = np.clip(zeta, ctrl.u_min, ctrl.u_max)

    def vdot(u):
        return float(s @ (u / m - g + d - D * x[3:6] / m - a_r - u_nom / m))

    return zc, vdot(u_star), vdot(zc)


@pytest.mark.parametrize("kernel, with_bias, with_drag", [
    ("paper", False, False), ("paper", True, False), ("drag", False, False), ("drag", True, True)])
def test_lyapunov_check_and_aux_law_use_the_prediction_model(kernel, with_bias, with_drag, kernels_n10,
                                                             drag_kernels):
    """The compiled update's ζ_aux, V̇(u*) and V̇(ζ_aux) == those of the model with d and D (written
    here from the standalone ζ_aux; 1e-12 relative); with d = D = 0, ζ_aux is the standalone law exactly,
    with either kernel."""
    ctrl = CgmresController(CgmresSettings(ocp=Ocp(horizon=10), model_drag=kernel == "drag").with_engine(dt=0.01),
                            libraries=drag_kernels if kernel == "drag" else kernels_n10)
    d = BIAS if with_bias else np.zeros(3)
    D = D_VAL if with_drag else np.zeros(3)
    ctrl.set_drag(D)
    ctrl.set_disturbance(d)
    x0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    ctrl.reset(0.0, x0)
    x = np.array([0.12, 0.0, 0.02, 0.3, -0.4, 0.1])
    for k in range(3):
        t = 0.01 * (k + 1)
        z = ctrl.engine.z.copy()
        ctrl.step(t, x)
        out = ctrl.last_output()
        zc, vs, vz = _aux_reference(ctrl, t, x, z, out["u_star"], d, D)
        if with_bias or with_drag:
            np.testing.assert_allclose(out["zeta"], zc, rtol=1e-12, atol=1e-12)
        else:
            np.testing.assert_array_equal(out["zeta"], zc)
        assert abs(out["Vdot_star"] - vs) <= 1e-12 * max(1.0, abs(vs))
        assert abs(out["Vdot_zeta"] - vz) <= 1e-12 * max(1.0, abs(vz))
        x = x + 0.01 * np.array([0.3, -0.4, 0.1, 0.0, 0.0, 0.0])


def test_set_drag_checks_and_keeps_the_library(kernels_n10, drag_kernels):
    paper = CgmresController(CgmresSettings(ocp=Ocp(horizon=10)), libraries=kernels_n10)
    paper.set_drag(np.zeros(3))
    with pytest.raises(ValueError, match="needs CgmresSettings.model_drag = True"):
        paper.set_drag(D_VAL)
    ctrl = CgmresController(CgmresSettings(ocp=Ocp(horizon=10), model_drag=True), libraries=drag_kernels)
    lib = ctrl.engine.lib
    for bad in ([0.1, 0.2], [np.nan, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.0, 0.0, 101.0], "x"):
        with pytest.raises(ValueError, match="model drag"):
            ctrl.set_drag(bad)
    ctrl.set_drag(D_VAL)
    np.testing.assert_array_equal(ctrl.drag, D_VAL)
    ctrl.reset(0.0, np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0]))
    np.testing.assert_array_equal(ctrl.drag, D_VAL)  # reset keeps it
    assert ctrl.engine.lib is lib
    assert ctrl.describe()["model_drag"] == pytest.approx(list(D_VAL), rel=0, abs=0)


@pytest.mark.parametrize("kw, match", [
    (dict(name="cgmres", model_drag=(0.1, 0.1)), "model_drag"),
    (dict(name="cgmres", model_drag=(-0.1, 0.0, 0.0)), "model_drag"),
    (dict(name="cgmres", model_drag=(0.0, float("nan"), 0.0)), "model_drag"),
    (dict(name="smc", model_drag=(0.1, 0.1, 0.1)), "model_drag is available for the C/GMRES"),
    (dict(name="ipopt", model_drag=(0.1, 0.1, 0.1)), "model_drag is available for the C/GMRES"),
])
def test_config_rejects_bad_model_drag(kw, match):
    with pytest.raises(ValueError, match=match):
        ControllerConfig(**kw)


def test_registry_sets_the_model_drag_and_the_filter_holds_only_the_rest():
    """make_controller sets D in the engine; the observer then hands the prediction d̂ − (D_filter − D_model)∘v/m
    (reference: the formula, exact to 1e-15 relative)."""
    est = EstimatorSettings(drag=tuple(D_VAL), bandwidth=2.0)
    c = make_controller(ControllerConfig(name="cgmres", rate=100.0, estimator=est, model_drag=tuple(0.5 * D_VAL)))
    assert isinstance(c, OffsetFreeController)
    assert c.controller.settings.model_drag
    np.testing.assert_array_equal(c.controller.drag, 0.5 * D_VAL)
    assert not ControllerConfig(name="cgmres").settings().model_drag
    obs = DisturbanceObserver(est, VehicleParams(), 0.01)
    obs.reset(np.zeros(6))
    x = np.array([0, 0, 0, 1.0, -2.0, 0.5])
    m = VehicleParams().mass
    np.testing.assert_allclose(obs.prediction_bias(x, 0.5 * D_VAL), -0.5 * D_VAL * x[3:6] / m, rtol=1e-15)
    np.testing.assert_array_equal(obs.prediction_bias(x, D_VAL), np.zeros(3))
    np.testing.assert_array_equal(obs.prediction_bias(x, np.zeros(3)), obs.prediction_bias(x))
