"""The OCP residual, GMRES, the initialiser and the C/GMRES controller."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from quadmpc.quadrotor.controller import FALLBACK_DIVERGED, FALLBACK_LYAPUNOV, FALLBACK_NONE, FALLBACK_NONFINITE
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.description import global_parameters, quadrotor_description, stage_parameters
from quadmpc.engine.settings import EngineSettings
from quadmpc.quadrotor.solvers.adaptive import AdaptiveHorizon
from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings, paper_engine_settings
from quadmpc.engine.gmres import gmres
from quadmpc.quadrotor.aux_law import SmcSettings
from quadmpc.quadrotor.solvers.smc import SmcController

X0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])


def point_mass_loop(controller, n, x0=X0, disturbance=None, mass=1.12):
    """Exact zero-order-hold point mass of ``mass`` kg; returns (t, x, u) arrays over n updates."""
    dt = controller.dt
    m, g = mass, np.array([0.0, 0.0, 9.81])
    x = np.array(x0, dtype=float)
    controller.reset(0.0, x)
    ts, xs, us = np.arange(n) * dt, np.empty((n, 6)), np.empty((n, 3))
    for k in range(n):
        u = controller.step(ts[k], x)
        xs[k], us[k] = x, u
        a = u / m - g + (disturbance(ts[k]) if disturbance else 0.0)
        x = np.concatenate([x[:3] + x[3:] * dt + 0.5 * a * dt * dt, x[3:] + a * dt])
    return ts, xs, us


def rmse_after(ts, xs, reference, after=5.0):
    e = np.linalg.norm(xs[:, :3] - reference.evaluate(ts).p, axis=1)
    return float(np.sqrt(np.mean(e[ts >= after] ** 2)))


# ----------------------------------------------------------------------------- OCP


@pytest.mark.parametrize("rho, barrier, disc, mode", [
    (1.0, True, "euler", "deviation"),
    (0.0, True, "euler", "deviation"),
    (1.0, False, "euler", "absolute"),
    (2.5, True, "rk4", "deviation"),
])
def test_residual_equals_gradient_of_condensed_cost(rho, barrier, disc, mode):
    """F (Hamiltonian sweeps) vs CasADi's gradient ∇_U J of the condensed cost; tolerance 1e-10 absolute."""
    ocp = Ocp(horizon=6, rho=rho, barrier=barrier, discretization=disc, control_cost=mode)
    F = ocp.residual_function()
    U, x0, t0, up, eps = ocp.symbols()
    grad = ca.Function("g", [U, x0, t0, up, eps], [ca.gradient(ocp.cost_expr(U, x0, t0, up, eps), U)])
    rng = np.random.default_rng(1)
    for _ in range(10):
        Uv = np.tile([0.0, 0.0, 11.0], 6) + rng.uniform(-3, 3, 18)
        args = (Uv, rng.normal(size=6) * 0.3, rng.uniform(0, 20), np.array([0, 0, 11.0]) + rng.normal(size=3),
                rng.uniform(1e-3, 1.0))
        np.testing.assert_allclose(np.array(F(*args)).ravel(), np.array(grad(*args)).ravel(), rtol=0, atol=1e-10)


def test_sampled_residual_equals_time_residual():
    """F_r(U, x0, R(t0), …) == F(U, x0, t0, …): reference samples are only a re-parametrisation; 1e-12."""
    ocp = Ocp(horizon=5)
    F = ocp.residual_function()
    ref, _, F_r, _ = ocp.sampled_pieces()
    rng = np.random.default_rng(2)
    U = np.tile([0.0, 0.0, 11.0], 5) + rng.normal(size=15)
    x0, up = rng.normal(size=6), np.array([0.1, 0.2, 11.0])
    np.testing.assert_allclose(np.array(F_r(U, x0, ref(3.3), up, 1e-3)).ravel(),
                               np.array(F(U, x0, 3.3, up, 1e-3)).ravel(), rtol=0, atol=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(horizon=0), "horizon"),
    (dict(step=-0.1), "step"),
    (dict(Q=(1, 2, 3)), "Q"),
    (dict(R=(1, 0, 1)), "R"),
    (dict(rho=-1), "rho"),
    (dict(u_min=(1, -8, 2)), "hover force"),
    (dict(u_min=(-8, -8, 12), u_max=(8, 8, 22)), "hover force"),
    (dict(u_min=(8, -8, 2), u_max=(-8, 8, 22)), "u_min must be < u_max"),
    (dict(discretization="trapezoid"), "discretization"),
    (dict(control_cost="other"), "control_cost"),
])
def test_ocp_rejects_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Ocp(**kwargs)


# ----------------------------------------------------------------------------- GMRES


def test_gmres_full_dimension_equals_direct_solve():
    """GMRES with k = n vs numpy.linalg.solve; tolerance 1e-10 relative."""
    rng = np.random.default_rng(3)
    n = 24
    A = rng.normal(size=(n, n)) + n * np.eye(n)
    b = rng.normal(size=n)
    x, info = gmres(lambda v: A @ v, b, np.zeros(n), kmax=n, tol=0.0)
    ref = np.linalg.solve(A, b)
    assert np.linalg.norm(x - ref) <= 1e-10 * np.linalg.norm(ref)
    assert info.iterations <= n


def test_gmres_zero_residual_and_lucky_breakdown():
    """Reference: the exact solutions (x0 = A⁻¹b = 1 returned bitwise; identity: x = b after one step, 1e-15 absolute)."""
    A = np.diag([1.0, 2.0, 3.0])
    b = np.array([1.0, 2.0, 3.0])
    x, info = gmres(lambda v: A @ v, b, np.ones(3), kmax=3)
    assert info.iterations == 0 and np.array_equal(x, np.ones(3)), "exact warm start: no division by zero"
    x, info = gmres(lambda v: v, b, np.zeros(3), kmax=3)
    assert info.iterations == 1 and np.allclose(x, b, atol=1e-15), "identity: invariant Krylov space after 1 step"


# ----------------------------------------------------------------------------- products


def test_fd_and_ad_products_agree(kernels_n10):
    """FDGMRES product (h = 1e-6) vs the engine's exact forward-mode product; tolerance 1e-6 relative."""
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10)), libraries=kernels_n10)
    c.reset(0.0, X0)
    e = c.engine
    rng = np.random.default_rng(4)
    ps = stage_parameters(c.settings.ocp.reference, 0.7, 10, 0.1)
    x = X0 + rng.normal(size=6) * 0.05
    F0 = e.residual(0.7, e.U, x, ps, e.u_prev, 1e-3)
    for _ in range(5):
        v = rng.normal(size=e.U.size)
        fd = (e.residual(0.7, e.U + 1e-6 * v, x, ps, e.u_prev, 1e-3) - F0) / 1e-6
        ad = e.jvp(0.7, e.U, x, ps, e.u_prev, 1e-3, dU=v)
        assert np.linalg.norm(fd - ad) <= 1e-6 * np.linalg.norm(ad)


# ----------------------------------------------------------------------------- controller


def test_initialisation_solves_F(kernels_n10):
    """Newton along the ε sequence: ‖F‖ < 1e-8 (newton_tol) at t0, U strictly inside the box."""
    st = CgmresSettings(ocp=Ocp(horizon=10))
    c = CgmresController(st, libraries=kernels_n10)
    c.reset(0.0, X0)
    assert c.init_info.converged and c.init_info.residual_norm < 1e-8
    U = c.U.reshape(10, 3)
    assert np.all(U > np.array(st.ocp.u_min)) and np.all(U < np.array(st.ocp.u_max))


def test_initialisation_from_exact_solution_does_not_break_down(kernels_n10):
    """Resetting where F is already zero (a second reset) takes no Newton step and no NaN."""
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10)), libraries=kernels_n10)
    c.reset(0.0, X0)
    c.reset(0.0, X0)
    assert np.all(np.isfinite(c.U)) and np.all(np.isfinite(c.Udot))
    assert np.all(np.isfinite(c.step(0.0, X0)))


@pytest.mark.parametrize("jvp, gain", [("fd", 0.0), ("ad", 0.0), ("fd", 0.5)])
def test_fused_and_python_paths_agree(kernels_n10, jvp, gain):
    """Fused native update vs the numpy driver over 50 closed-loop updates: U, U̇ and u to 1e-9 relative
    (with and without the offset-free bias estimate)."""
    st = CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(jvp=jvp, lyapunov="strict"), disturbance_gain=gain)
    a = CgmresController(st, libraries=kernels_n10)
    b = CgmresController(st.replace(path="python"), libraries=kernels_n10)
    x = X0.copy()
    a.reset(0.0, x)
    b.reset(0.0, x)
    m, g, dt = 1.12, np.array([0, 0, 9.81]), st.update_period
    for k in range(50):
        ua = a.step(k * dt, x)
        ub = b.step(k * dt, x)
        for va, vb in ((ua, ub), (a.U, b.U), (a.Udot, b.Udot)):
            assert np.linalg.norm(va - vb) <= 1e-9 * max(np.linalg.norm(va), 1e-12), k
        acc = ua / m - g
        x = np.concatenate([x[:3] + x[3:] * dt + 0.5 * acc * dt * dt, x[3:] + acc * dt])
    ra, rb = a.records(), b.records()
    assert np.array_equal(ra.fallback, rb.fallback) and np.array_equal(ra.iterations, rb.iterations)


def _ipopt_solution(ocp, x0, t0, up, eps, U0):
    """P2 (the barrier cost at ε) solved to convergence by IPOPT (tol 1e-12), bounds as hard limits."""
    U, x, t, u_prev, e = ocp.symbols()
    p = ca.vertcat(x, t, u_prev, e)
    nlp = {"x": U, "p": p, "f": ocp.cost_expr(U, x, t, u_prev, e)}
    solver = ca.nlpsol("s", "ipopt", nlp, {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                                          "ipopt.tol": 1e-12})
    lo, hi = np.tile(ocp.u_min, ocp.horizon), np.tile(ocp.u_max, ocp.horizon)
    sol = solver(x0=U0, p=np.concatenate([x0, [t0], up, [eps]]), lbx=lo, ubx=hi)
    assert solver.stats()["success"]
    return np.array(sol["x"]).ravel()


def test_cgmres_close_to_ipopt_converged_ocp(kernels_n10):
    """C/GMRES iterate vs the same OCP (P2 at ε_min) solved to convergence by IPOPT at the same state.

    Tolerances: 1e-6 relative after initialisation (Newton to ‖F‖ < 1e-8;
    measured 3e-16) and 5e-3 relative along a 10 s point-mass closed loop
    with k_max = 5 (measured 1.5e-3 at t = 0.9 s in the initial transient,
    at most 1.6e-4 from t = 1.9 s on, about 1e-6 after 5 s).
    """
    st = CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(lyapunov="off"))
    c = CgmresController(st, libraries=kernels_n10)
    c.reset(0.0, X0)
    up0 = np.array([0.0, 0.0, 1.12 * 9.81])
    ref = _ipopt_solution(st.ocp, X0, 0.0, up0, st.engine.eps_min, c.U)
    assert np.linalg.norm(c.U - ref) <= 1e-6 * np.linalg.norm(ref)
    x = X0.copy()
    m, g, dt = 1.12, np.array([0, 0, 9.81]), st.update_period
    worst = 0.0
    for k in range(100):
        up = c.engine.u_prev.copy()
        u = c.step(k * dt, x)
        if k % 10 == 9:
            ref = _ipopt_solution(st.ocp, x, k * dt, up, st.engine.eps_min, c.U)
            worst = max(worst, np.linalg.norm(c.U - ref) / np.linalg.norm(ref))
        acc = u / m - g
        x = np.concatenate([x[:3] + x[3:] * dt + 0.5 * acc * dt * dt, x[3:] + acc * dt])
    assert worst <= 5e-3, worst


def test_tight_bounds_active_stay_inside_and_stable():
    """|F_x|, |F_y| ≤ 1 N, start 2.5 m away so they saturate for a while, k_max = 3: never outside, and stable.

    (C++ C/GMRES with semi-smooth bounds diverged here.) Stability: final
    position error below 5 cm after 40 s.
    """
    ocp = Ocp(horizon=10, u_min=(-1.0, -1.0, 2.0), u_max=(1.0, 1.0, 22.0))
    st = CgmresSettings(ocp=ocp, engine=EngineSettings(kmax=3, lyapunov="off"))
    c = CgmresController(st)
    ts, xs, us = point_mass_loop(c, 400, x0=(2.0, -1.5, 0.4, 0.0, 0.0, 0.0))
    lo, hi = np.array(ocp.u_min), np.array(ocp.u_max)
    assert np.all(us >= lo) and np.all(us <= hi)
    active = np.isclose(np.abs(us[:, :2]), 1.0, atol=0.02).any(axis=1)
    assert np.sum(active) >= 5, "the bound was active for a while"
    e = np.linalg.norm(xs[:, :3] - ocp.reference.evaluate(ts).p, axis=1)
    assert np.all(np.isfinite(e)) and e[-1] < 0.05
    assert not np.any(c.records().fallback == FALLBACK_DIVERGED)


def test_tracking_rmse_with_the_check_off(kernels_n10):
    """Pure C/GMRES (Euler, N = 10, k_max = 5): RMSE after 5 s ≤ 2.5 mm (issue target; converged NMPC 2.47 mm here)."""
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(lyapunov="off")),
                         libraries=kernels_n10)
    ts, xs, _ = point_mass_loop(c, 300)
    assert rmse_after(ts, xs, c.settings.ocp.reference) <= 2.5e-3


def test_step_takes_any_real_state_and_rejects_a_wrong_size(kernels_n10):
    """The plain fused path hands x to the engine unconverted: a list and a float32 array give the
    input of the float64 array of the same values (reference: that call; exact), and a state of the
    wrong size is rejected naming x."""
    st = CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(lyapunov="off"))
    x32 = X0.astype(np.float32)

    def first_input(x):
        c = CgmresController(st, libraries=kernels_n10)
        c.reset(0.0, X0)
        return c.step(0.1, x), c

    ref, _ = first_input(X0)
    assert np.array_equal(first_input(X0.tolist())[0], ref)
    ref32, c = first_input(x32.astype(float))
    assert np.array_equal(first_input(x32)[0], ref32)
    assert not np.array_equal(ref32, ref)  # the float32 state is another state: the comparison can fail
    with pytest.raises(ValueError, match="x must have nx = 6 entries, got 5"):
        c.step(0.2, X0[:5])


# ----------------------------------------------------------------------------- ζ_aux and the check


def test_smc_alone_tracks_lissajous(smc_library):
    """ζ_aux alone on the point mass: RMSE after 5 s below 0.5 mm (measured 0.07 mm; paper §3.2.4: ζ_aux must stabilise the tracking)."""
    c = SmcController(library=smc_library)
    ts, xs, us = point_mass_loop(c, 300)
    assert rmse_after(ts, xs, c.settings.reference) < 5e-4
    assert np.all(us >= c.u_min) and np.all(us <= c.u_max)


def test_lyapunov_fallback_when_u_star_would_increase_V(kernels_n10):
    """Constructed case: an iterate pushing along +s (so V̇(u*) > V̇(ζ_aux)) with a frozen
    continuation (ζ tiny, k_max = 1) must be replaced by ζ_aux; pushing along −s must not."""
    st = CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(lyapunov="strict", zeta=1e-6, kmax=1))
    for sign, expected in ((+1.0, FALLBACK_LYAPUNOV), (-1.0, FALLBACK_NONE)):
        c = CgmresController(st, libraries=kernels_n10)
        c.reset(0.0, X0)
        x = X0.copy()
        x[3:6] += np.array([0.2, -0.1, 0.1])  # velocity error → s ≠ 0
        s_dir = np.sign(x[3:6] - c.engine.z)
        c.engine.U[:] = np.tile(np.array([0.0, 0.0, 1.12 * 9.81]) + sign * 3.0 * s_dir, 10)
        c.engine.W[:] = 0.0
        u = c.step(0.0, x)
        out = c.last_output()
        assert out["fallback"] == expected, out
        if expected == FALLBACK_LYAPUNOV:
            np.testing.assert_array_equal(u, out["zeta"])
            assert out["Vdot_star"] > out["Vdot_zeta"]
        else:
            np.testing.assert_array_equal(u, out["u_star"])


def test_fallback_rule_consistent_along_a_run(kernels_n10):
    """Along a strict-rule run every update applies ζ_aux exactly when V̇(u*) > V̇(ζ_aux)."""
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(lyapunov="strict")),
                         libraries=kernels_n10)
    c.reset(0.0, X0)
    x = X0.copy()
    m, g, dt = 1.12, np.array([0, 0, 9.81]), 0.1
    for k in range(60):
        u = c.step(k * dt, x)
        out = c.last_output()
        assert (out["fallback"] == FALLBACK_LYAPUNOV) == (out["Vdot_star"] > out["Vdot_zeta"])
        acc = u / m - g
        x = np.concatenate([x[:3] + x[3:] * dt + 0.5 * acc * dt * dt, x[3:] + acc * dt])


def test_ball_rule_skips_check_inside_ball(kernels_n10):
    st = CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(lyapunov="ball", v_min=1.0, zeta=1e-6, kmax=1))
    c = CgmresController(st, libraries=kernels_n10)
    c.reset(0.0, X0)
    x = X0.copy()
    x[3:6] += np.array([0.2, -0.1, 0.1])
    s_dir = np.sign(x[3:6] - c.engine.z)
    c.engine.U[:] = np.tile(np.array([0.0, 0.0, 1.12 * 9.81]) + 3.0 * s_dir, 10)
    c.step(0.0, x)
    assert c.last_output()["fallback"] == FALLBACK_NONE and c.last_output()["V"] <= 1.0


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("path", ["fused", "python"])
def test_non_finite_state_gives_hover_and_flag(kernels_n10, path):
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10), path=path), libraries=kernels_n10)
    c.reset(0.0, X0)
    for bad in (np.array([np.nan, 0, 0, 0, 0, 0]), np.array([0, 0, np.inf, 0, 0, 0.0])):
        u = c.step(0.1, bad)
        assert np.all(np.isfinite(u)) and np.allclose(u, [0, 0, 1.12 * 9.81])
        assert c.records().fallback[-1] == FALLBACK_NONFINITE
    u = c.step(float("nan"), X0)
    assert np.all(np.isfinite(u)) and c.records().fallback[-1] == FALLBACK_NONFINITE
    u = c.step(0.2, X0)  # recovers on the next good measurement
    assert np.all(np.isfinite(u)) and c.records().fallback[-1] != FALLBACK_NONFINITE


@pytest.mark.parametrize("path", ["fused", "python"])
def test_diverging_residual_applies_zeta_aux(kernels_n10, path):
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10), path=path).with_engine(diverge_norm=1e-30),
                         libraries=kernels_n10)
    c.reset(0.0, X0)
    u = c.step(0.0, X0 + 0.01)
    out = c.last_output()
    assert out["fallback"] == FALLBACK_DIVERGED
    assert np.all(np.isfinite(u)) and np.array_equal(u, out["zeta"])
    assert np.all(u >= c.u_min) and np.all(u <= c.u_max)


@pytest.mark.parametrize("kwargs, engine, match", [
    ({}, dict(kmax=0), r"^EngineSettings.kmax must be an integer in \[1, 100000\]"),
    ({}, dict(kmax=31), r"^CgmresSettings.engine.kmax must be an integer in \[1, 3N\] = \[1, 30\], got 31"),
    ({}, dict(jvp="cd"), "^EngineSettings.jvp must be one of 'fd', 'ad'"),
    ({}, dict(lyapunov="maybe"), "^EngineSettings.lyapunov must be one of"),
    ({}, dict(dt=0.0), r"^EngineSettings.dt must be None or a finite number in \(0, 10\] s"),
    ({}, dict(zeta=-1.0), "^EngineSettings.zeta must be"),
    ({}, dict(omega=1.0), r"^EngineSettings.omega must be a finite number in \(0, 1\)"),
    ({}, dict(eps_min=2.0), r"^EngineSettings.eps_min must be in \(0, eps0\]"),
    # Refused here with the engine's range (it used to pass the controller's own check, then fail in the engine).
    ({}, dict(newton_max_iter=5000), r"^EngineSettings.newton_max_iter must be an integer in \[1, 1000\]"),
    (dict(path="gpu"), {}, "^CgmresSettings.path must be one of 'fused', 'python'"),
    (dict(disturbance_gain=1.5), {}, r"^CgmresSettings.disturbance_gain must be a finite number in \[0, 1\]"),
    (dict(name=""), {}, "^CgmresSettings.name must be a non-empty string"),
    (dict(engine="strict"), None, "^CgmresSettings.engine must be a EngineSettings"),
    (dict(adaptive=AdaptiveHorizon(n_min=5, n_max=15, delta=5), ocp=Ocp(horizon=7)), {}, "adaptive horizons"),
    (dict(adaptive=AdaptiveHorizon(n_min=5, n_max=15, delta=5), ocp=Ocp(horizon=15)), dict(kmax=16),
     r"^CgmresSettings.engine.kmax must be an integer in \[1, 3N\] = \[1, 15\]"),
])
def test_settings_rejected_at_construction(kwargs, engine, match):
    with pytest.raises(ValueError, match=match):
        CgmresSettings(**kwargs, **({} if engine is None else {"engine": paper_engine_settings(**engine)}))


def test_settings_hold_one_engine_settings():
    """CgmresSettings holds the engine's settings (its one quadrotor default: the paper's strict check)."""
    s = CgmresSettings(ocp=Ocp(horizon=10))
    assert s.engine == EngineSettings(lyapunov="strict") == paper_engine_settings()
    assert s.update_period == 0.1 and s.engine.dt is None  # Δt = δ by default, as the engine reads it
    t = s.with_engine(kmax=3, shift_stages=2)
    assert (t.engine.kmax, t.engine.shift_stages, t.engine.lyapunov, t.ocp) == (3, 2, "strict", s.ocp)
    assert CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(dt=0.01)).update_period == 0.01
    assert not any(f.name in {g.name for g in dataclasses.fields(EngineSettings)}
                   for f in dataclasses.fields(CgmresSettings))  # no engine field repeated
    with pytest.raises(ValueError, match=r"^EngineSettings.precond_refresh must be an integer in \[0, 1000000\]"):
        s.with_engine(precond_refresh=-1)


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_min=0), r"^AdaptiveHorizon.n_min must be an integer in \[1, 100\], got 0"),
    (dict(n_min=5, n_max=105, delta=5), r"^AdaptiveHorizon.n_max must be an integer in \[1, 100\], got 105"),
    (dict(n_min=10, n_max=5), r"^AdaptiveHorizon.n_max must be an integer in \[10, 100\], got 5"),
    (dict(n_min=5.0), r"^AdaptiveHorizon.n_min must be an integer"),
    (dict(delta=0), r"^AdaptiveHorizon.delta must be an integer >= 1"),
    (dict(delta=4), "^AdaptiveHorizon.delta must divide n_max - n_min = 10, got 4"),
    (dict(grow_error=0.0), "^AdaptiveHorizon.grow_error must be a finite number > 0 m"),
    (dict(grow_residual=True), "^AdaptiveHorizon.grow_residual must be a finite number > 0, got True"),
    (dict(shrink_error=0.06), r"^AdaptiveHorizon.shrink_error must be a finite number in \(0, 0.05\] m"),
    (dict(calm_updates=0), "^AdaptiveHorizon.calm_updates must be an integer >= 1"),
    (dict(newton_iterations=51), r"^AdaptiveHorizon.newton_iterations must be an integer in \[0, 50\]"),
])
def test_adaptive_horizon_rejected_at_construction(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AdaptiveHorizon(**kwargs)


def test_adaptive_horizon_accepts_numpy_numbers_and_decides():
    a = AdaptiveHorizon(n_min=np.int64(5), n_max=np.int32(15), delta=np.int64(5), grow_error=np.float64(0.05))
    assert a == AdaptiveHorizon() and type(a.n_min) is int and a.horizons() == (5, 10, 15)
    assert a.next_horizon(10, 0.1, 0.0, 7) == (15, 0)  # large error: grow, calm count reset
    assert a.next_horizon(15, 0.0, 2.0, 7) == (15, 0)  # large residual at n_max: stay
    assert a.next_horizon(10, 0.001, 0.0, 18) == (10, 19)  # calm, not yet long enough
    assert a.next_horizon(10, 0.001, 0.0, 19) == (5, 0)  # the 20th calm update: shrink
    assert a.next_horizon(10, 0.01, 0.0, 19) == (10, 0)  # neither: the calm count restarts
    assert a.next_horizon(10, float("nan"), float("nan"), 3) == (10, 0)


def test_smc_settings_reject_paper_exponents():
    """The paper's b/c = 3/2 violates its Theorem 1 (b < c): rejected with the reason."""
    with pytest.raises(ValueError, match="b < c"):
        SmcSettings(b=3, c=1)
    with pytest.raises(ValueError, match="odd"):
        SmcSettings(c=2)


def test_step_before_reset_is_an_error(kernels_n10):
    with pytest.raises(RuntimeError, match="reset"):
        CgmresController(CgmresSettings(ocp=Ocp(horizon=10)), libraries=kernels_n10).step(0.0, X0)


# ----------------------------------------------------------------------------- adaptive horizon


def test_adaptive_horizon_grows_then_shrinks(adaptive_kernels):
    """Far start (error > grow_error) grows N to N_max; calm tracking shrinks it back; tracking stays good."""
    st = CgmresSettings(ocp=Ocp(horizon=5), adaptive=AdaptiveHorizon(), engine=EngineSettings(lyapunov="off"))
    c = CgmresController(st, libraries=adaptive_kernels)
    ts, xs, us = point_mass_loop(c, 300, x0=(0.6, -0.3, 0.0, 0.0, 0.0, 0.0))
    N = c.records().horizon
    assert N.max() == 15 and N[-1] == 5
    assert set(np.unique(N)) <= {5, 10, 15}
    e = np.linalg.norm(xs[:, :3] - st.ocp.reference.evaluate(ts).p, axis=1)
    assert e[ts >= 15.0].max() < 5e-3, "converged from 0.8 m and kept tracking across the switches"


# ----------------------------------------------------------------------------- offset-free prediction


@pytest.mark.parametrize("disc", ["euler", "rk4"])
def test_bias_parameter_equals_biased_model(disc, kernels_n10, biased_cost_gradient):
    """The engine's residual with the acceleration bias d as a global parameter == ∇_U J of the OCP
    whose model is v̇ = u/m − g e3 + d and whose feed-forward is m(a_r + g e3 − d); tolerance 1e-10."""
    ocp = Ocp(horizon=6, discretization=disc)
    d_val = np.array([0.3, -0.2, 0.9])
    grad = biased_cost_gradient(ocp, disc)
    c = CgmresController(CgmresSettings(ocp=ocp), libraries=kernels_n10 if disc == "euler" else None)
    e = c.engine
    e.p_global[:] = global_parameters(ocp, bias=d_val)
    rng = np.random.default_rng(5)
    Uv = np.tile([0.0, 0.0, 11.0], 6) + rng.normal(size=18)
    x0v, upv = rng.normal(size=6) * 0.2, np.array([0.0, 0.0, 11.0])
    got = e.residual(2.0, Uv, x0v, stage_parameters(ocp.reference, 2.0, 6, ocp.step), upv, 1e-3)
    want = np.array(grad(Uv, x0v, 2.0, upv, 1e-3, d_val)).ravel()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)


def test_offset_free_removes_the_mass_mismatch_offset(kernels_n10):
    """Plant 30 % heavier than the model: the pure NMPC settles with a large offset
    (measured 0.46 m RMSE after 5 s), the offset-free one tracks (measured 2.4 mm); bounds: > 0.1 m, < 5 mm."""
    for gain, check in ((0.0, lambda r: r > 0.1), (0.5, lambda r: r < 5e-3)):
        st = CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(lyapunov="off"), disturbance_gain=gain)
        c = CgmresController(st, libraries=kernels_n10)
        ts, xs, _ = point_mass_loop(c, 300, mass=1.12 * 1.3)
        assert check(rmse_after(ts, xs, c.settings.ocp.reference)), gain
