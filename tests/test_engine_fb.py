"""The Fischer–Burmeister constraint formulation of the engine (``constraint_formulation="fb"``).

References and tolerances are named per test: the residual against CasADi's
own gradient of the Lagrangian and the FB formula written out here, the fused
C update against its numpy twin, and short closed loops against IPOPT on the
same OCP.
"""

import math

import casadi as ca
import numpy as np
import pytest

from quadmpc.engine import native
from quadmpc.engine.closed_loop import make_controller, run_closed_loop
from quadmpc.engine.description import OcpDescription
from quadmpc.engine.fb import FB_FLOOR, constraint_rows
from quadmpc.engine.generate import engine_source, engine_spec
from quadmpc.engine.settings import EngineSettings
from quadmpc.engine.solver import Engine
from quadmpc.examples import autogenu_cartpole, double_integrator


def _pendulum(**kw):
    """A cart-pendulum with a force box, a mixed constraint (u-dependent) and a state-only one."""
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 1)
    ps = ca.SX.sym("ref", 1)
    pg = ca.SX.sym("pg", 2)
    f = ca.vertcat(x[2], x[3], u[0], pg[0] * ca.sin(x[1]) - ca.cos(x[1]) * u[0])
    L = (x[0] - ps[0]) ** 2 + pg[1] * x[1] ** 2 + 0.1 * ca.sumsqr(x[2:4]) + 0.01 * u[0] ** 2
    args = dict(name="pendulum_fb", x=x, u=u, p_stage=ps, p_global=pg, f=f, stage_cost=L,
                terminal_cost=10 * ((x[0] - ps[0]) ** 2 + x[1] ** 2) + ca.sumsqr(x[2:4]),
                u_min=(-5.0,), u_max=(5.0,), h=ca.vertcat(x[0] - 1.0, u[0] * x[2] - 3.0), rho=0.5, horizon=8,
                max_horizon=12, step=0.05, discretization="rk4", constraint_formulation="fb",
                tracking_error=ca.fabs(x[0] - ps[0]))
    args.update(kw)
    return OcpDescription(**args)


@pytest.fixture(scope="module")
def fb_lib(tmp_path_factory):
    return native.build(engine_spec(_pendulum()), build_dir=tmp_path_factory.mktemp("fb"))


def test_sizes_and_bounds_of_the_unknowns():
    d = _pendulum()
    assert constraint_rows(d) == [("u_max", 0), ("u_min", 0), ("h", 0), ("h", 1)]
    assert (d.nu, d.n_mult, d.n_unknown) == (1, 4, 5)
    assert d.unknown_bounds == ((-5.0,) + (-math.inf,) * 4, (5.0,) + (math.inf,) * 4)
    # barrier=False with fb: the box is clipping only, h keeps its multipliers
    assert _pendulum(barrier=False).n_mult == 2
    b = _pendulum(constraint_formulation="barrier")
    assert (b.n_mult, b.n_unknown, b.unknown_bounds) == (0, 1, (b.u_min, b.u_max))


def test_residual_is_the_lagrangian_gradient_and_the_fb_condition():
    """qe_grad of fb against references built here: H_x, the u row and H_up are CasADi's gradient of
    δ(L + ½ρ‖u − u_prev‖² + μᵀg) + λᵀΦ (to 1e-12 relative); the multiplier rows are
    δ(μ − g − √(μ² + g² + 2ε + ε_0)) with g = (u − u_max, u_min − u, h_mixed(x, u), h_state(Φ(x, u)))
    (to 1e-12 relative), at random points."""
    d = _pendulum()
    fs = d.functions()
    rng = np.random.default_rng(3)
    xs, us, lams = ca.SX.sym("x", 4), ca.SX.sym("u", 1), ca.SX.sym("lam", 4)
    ps, pg = ca.SX.sym("ps", 1), ca.SX.sym("pg", 2)
    mus, ups = ca.SX.sym("mu", 4), ca.SX.sym("up", 1)
    delta, eps = 0.05, 1e-3
    xn = d.model_step(xs, us, ps, pg, delta)
    hf = ca.Function("h", [d.x, d.u, d.p_stage, d.p_global], [d.h])
    g = ca.vertcat(us[0] - 5.0, -5.0 - us[0], hf(xn, us, ps, pg)[0], hf(xs, us, ps, pg)[1])
    Lf = ca.Function("L", [d.x, d.u, d.p_stage, d.p_global], [d.stage_cost])
    lag = delta * (Lf(xs, us, ps, pg) + 0.25 * ca.sumsqr(us - ups) + ca.dot(mus, g)) + ca.dot(lams, xn)
    ref = ca.Function("ref", [xs, us, mus, ups, lams, ps, pg],
                      [ca.gradient(lag, xs), ca.gradient(lag, us),
                       delta * (mus - g - ca.sqrt(mus ** 2 + g ** 2 + 2 * eps + FB_FLOOR)), ca.gradient(lag, ups)])
    for _ in range(5):
        x, lam = rng.normal(size=4), rng.normal(size=4)
        w, wp = rng.normal(size=5) * 3, rng.normal(size=5)
        p_s, p_g = rng.normal(size=1), np.array([9.81, 2.0])
        hx, hw, hwp = (np.array(v).reshape(-1) for v in fs["qe_grad"](x, w, wp, lam, p_s, p_g, eps, delta))
        rx, ru, rmu, rup = (np.array(v).reshape(-1) for v in ref(x, w[:1], w[1:], wp[:1], lam, p_s, p_g))
        for got, want in ((hx, rx), (hw, np.concatenate([ru, rmu])), (hwp, np.concatenate([rup, np.zeros(4)]))):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("jvp, predictor", [("fd", False), ("ad", True)])
def test_fb_fused_update_equals_numpy_twin(fb_lib, jvp, predictor):
    """40 closed-loop updates of the fused C update and its numpy twin from one reset on the fb pendulum
    (the force bound active for part of the run): inputs, U and U̇ agree to 1e-9 relative (the engine's
    tolerance, tests/test_engine.py), fallback codes and iterations exactly; the applied input is nu wide."""
    desc = _pendulum()
    st = EngineSettings(kmax=4, jvp=jvp, predictor=predictor, dt=0.05, eps0=0.1, eps_min=1e-2)
    a, b = Engine(desc, st, library=fb_lib), Engine(desc, st, library=fb_lib)
    x = np.array([0.6, 0.3, 0.0, 0.0])
    pg = np.array([9.81, 5.0])
    for e in (a, b):
        e.reset(0.0, x, np.full((9, 1), -0.5), pg)
        e.p_stage_rate[:] = 0.1
    on_bound = 0
    for k in range(40):
        t = 0.05 * k
        ps = np.full((9, 1), -0.5 + 0.1 * t)
        oa = a.update(t, x, ps, pg).copy()
        ob = b.update_python(t, x, ps, pg).copy()
        oi = a.oi
        for va, vb in ((oa[oi["u"]], ob[oi["u"]]), (a.U, b.U), (a.W, b.W)):
            assert np.linalg.norm(va - vb) <= 1e-9 * max(np.linalg.norm(va), 1e-12), k
        assert oa[oi["fallback"]] == ob[oi["fallback"]] and oa[oi["iterations"]] == ob[oi["iterations"]]
        u = a.update_input(t, x) if k == 39 else oa[a._u_slice]
        assert u.shape == (1,)
        on_bound += abs(abs(u[0]) - 5.0) < 1e-6
        x = x + 0.05 * np.array([x[2], x[3], u[0], 9.81 * math.sin(x[1]) - math.cos(x[1]) * u[0]])
    assert np.all(np.isfinite(x)) and on_bound > 0


def test_barrier_default_generates_the_same_source_as_before():
    """An explicit constraint_formulation='barrier' is the default: the same C text and key (the fb field
    adds nothing to a barrier description's generated code); fb's source differs."""
    b = _pendulum(constraint_formulation="barrier")
    kw = {k: getattr(b, k) for k in ("x", "u", "p_stage", "p_global", "f", "stage_cost", "terminal_cost", "u_min",
                                     "u_max", "h", "rho", "horizon", "max_horizon", "step", "discretization",
                                     "tracking_error")}
    plain = OcpDescription(name="pendulum_fb", **kw)
    assert engine_source(b) == engine_source(plain) and b.key() == plain.key()
    assert engine_source(_pendulum()) != engine_source(b)


def test_bad_formulation_and_unsupported_combinations_are_refused():
    """A formulation that does not exist, fb with a Lyapunov check, a model that does not exist: named errors."""
    with pytest.raises(ValueError, match="OcpDescription.constraint_formulation must be one of"):
        _pendulum(constraint_formulation="penalty")
    from quadmpc.engine.description import LyapunovCheck

    x = _pendulum().x
    with pytest.raises(ValueError, match="OcpDescription.lyapunov is not supported with constraint_formulation"):
        _pendulum(lyapunov=LyapunovCheck(V=x[1] ** 2, u_aux=ca.vertcat(-x[1])))
    with pytest.raises(ValueError, match="AutogenuCartPoleSettings.model must be one of"):
        autogenu_cartpole.AutogenuCartPoleSettings(model="typo")



def test_export_refuses_fb_before_writing(tmp_path):
    from quadmpc.engine.export import ExportError, export_problem

    out = tmp_path / "exp"
    with pytest.raises(ExportError, match="constraint_formulation='barrier' only"):
        fb = double_integrator.DoubleIntegratorSettings(constraint_formulation="fb")
        export_problem(double_integrator.problem(fb), EngineSettings(), out)
    assert not out.exists()


def test_double_integrator_speed_limit_holds_and_matches_ipopt():
    """The double integrator (|a| ≤ 1, v ≤ 0.6) at k_max = 20: fb's largest speed excess over the plant's
    substeps ≤ 1e-3 m/s (the target) and its closed-loop cost within 1 % of IPOPT's on the same OCP; the
    barrier at ε = 1e-5 passes the limit by more than 0.1 m/s (soft by design) on the same run."""
    # The transfer of the fb benchmark: a goal 2 m off, weights that make the fastest transfer the cheapest.
    s = double_integrator.DoubleIntegratorSettings(p_goal=2.0, Q=(1.0, 0.1), R=0.1, P=(5.0, 0.5), step=0.05,
                                                   discretization="euler", duration=4.0, constraint_formulation="fb")
    pr = double_integrator.problem(s)
    eng = double_integrator.engine_settings(s).replace(kmax=20)
    fb = run_closed_loop(pr, make_controller(pr, "cgmres", engine=eng), "di", "cgmres")
    ip = run_closed_loop(pr, make_controller(pr, "ipopt"), "di", "ipopt")
    assert fb.ok and ip.ok
    assert double_integrator.metrics(fb, s)["speed_excess_m_s"] <= 1e-3
    assert fb.cost <= 1.01 * ip.cost
    sb = s.replace(constraint_formulation="barrier")
    pb = double_integrator.problem(sb)
    bar = run_closed_loop(pb, make_controller(pb, "cgmres", engine=eng.replace(eps_min=1e-5)), "di", "cgmres")
    assert double_integrator.metrics(bar, sb)["speed_excess_m_s"] > 0.1


def test_autogenu_cartpole_text_model_passes_the_bound_and_swings_up():
    """autogenu's cart-pole with the model as its text states (l θ̇²), fb, 3.2 s of the 10 s run: the force
    sits on the 15 N bound during the swing (reference: the bound) and the pole is within 0.3 rad of
    upright at the end, every input finite. (The barrier formulation loses this swing-up; the 10 s runs
    against IPOPT are benchmarks/bench_constraints.py.)"""
    s = autogenu_cartpole.AutogenuCartPoleSettings(model="text", duration=3.2)
    r = autogenu_cartpole.simulate(s, "cgmres")
    assert r.ok and np.all(np.isfinite(r.u))
    assert np.max(np.abs(r.u)) >= 15.0 - 1e-9 and np.max(np.abs(r.u)) <= 15.0
    assert abs(r.x[-1, 1] - math.pi) <= 0.3
