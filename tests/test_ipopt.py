"""Tests of the IPOPT baseline (quadmpc.quadrotor.solvers.ipopt), the paper's "Hamiltonian-based NMPC".

Fast: N = 5 or 10 and at most 30 updates. Each numerical assertion states
its reference and tolerance.
"""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pytest

from quadmpc.quadrotor.controller import FALLBACK_DIVERGED, FALLBACK_NONE, FALLBACK_NONFINITE
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.solvers.ipopt import IpoptController, IpoptSettings

# The paper's initial state (§4.1): p = [0.1, 0.01, 0.01] m, v = 0.
X0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])


@pytest.fixture(autouse=True)
def _quiet_casadi_numpy_notice():
    # CasADi 3.8 warns once when numpy functions meet casadi values; not ours to fix here.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        yield


def _hover(ocp: Ocp) -> np.ndarray:
    return np.array([0.0, 0.0, ocp.params.hover_force])


def _point_mass_step(x, u, dt, ocp: Ocp):
    """Exact point-mass step: a = u/m − g e3 constant over dt."""
    a = np.asarray(u) / ocp.params.mass - np.array([0.0, 0.0, ocp.params.gravity])
    return np.concatenate((x[:3] + x[3:] * dt + 0.5 * a * dt * dt, x[3:] + a * dt))


def _residual(ocp: Ocp, U, x0, t0, u_prev, eps) -> np.ndarray:
    """C/GMRES residual F(U, x0, t0, u_prev, eps) from Ocp.residual_function()."""
    return np.array(ocp.residual_function()(U, x0, t0, u_prev, eps)).reshape(-1)


# --------------------------------------------------------------------------- 1
def test_solution_zeroes_the_cgmres_residual_when_bounds_are_inactive():
    """Reference: F = ∇_U J (docs/interpretations.md, "Residual"), so at the P1 optimum with inactive bounds F(U*, ε=0) = 0.

    Tolerance ‖F‖ ≤ 1e-6 N (IPOPT tol = 1e-10 on the scaled NLP error; the
    problem is a QP, so IPOPT actually lands at ~1e-12).
    """
    ocp = Ocp(horizon=10)
    ctrl = IpoptController(IpoptSettings(ocp=ocp))
    ctrl.reset(0.0, X0)
    u = ctrl.step(0.0, X0)
    U = ctrl.last_solution
    rec = ctrl.records()
    assert ctrl.last_status == "Solve_Succeeded"
    assert rec.fallback[0] == FALLBACK_NONE
    # Bounds inactive: every input at least 1 N inside the box.
    lo, hi = np.tile(ocp.u_min, 10), np.tile(ocp.u_max, 10)
    assert np.min(np.minimum(U - lo, hi - U)) > 1.0
    np.testing.assert_allclose(u, U[:3], rtol=0, atol=0)

    up = _hover(ocp)
    F0 = _residual(ocp, U, X0, 0.0, up, 0.0)
    assert np.linalg.norm(F0) <= 1e-6
    # The recorded KKT norm ‖∇J + λ_x‖ is the same quantity here (λ_x ≈ 0 inside the box).
    assert rec.residual_norm[0] <= 1e-6
    assert np.max(np.abs(ctrl.last_multipliers)) <= 1e-6

    # With ε = ε_min = 1e-3 the barrier shifts F by exactly ε δ ∇B(U*) (F is affine in ε):
    eps = 1e-3
    F_eps = _residual(ocp, U, X0, 0.0, up, eps)
    lo3, hi3 = np.tile(ocp.u_min, 10), np.tile(ocp.u_max, 10)
    gradB = -1.0 / (U - lo3) + 1.0 / (hi3 - U)
    expected = eps * ocp.step * gradB
    np.testing.assert_allclose(F_eps - F0, expected, rtol=1e-9, atol=1e-14)
    gap = np.linalg.norm(F_eps)
    # O(ε): between 1e-3 ε and ε (the box is wide, so ‖δ ∇B‖ ≈ 0.02 here), far above ‖F(U*, 0)‖.
    assert 1e-3 * eps < gap < eps
    assert gap > 1e3 * np.linalg.norm(F0)

    # And the P2 (barrier) solution moves by O(ε): Newton on F(U, ε) = 0 from U*.
    _, _, F_U = ocp.residual_pieces()
    U_eps = U.copy()
    for _ in range(5):
        Fe = np.array(ocp.residual_function()(U_eps, X0, 0.0, up, eps)).reshape(-1)
        U_eps -= np.linalg.solve(np.array(F_U(U_eps, X0, 0.0, up, eps)), Fe)
    assert np.linalg.norm(_residual(ocp, U_eps, X0, 0.0, up, eps)) <= 1e-10
    shift = np.max(np.abs(U_eps - U))
    assert 0.0 < shift <= eps  # N; ε·(δ‖∇B‖/λ_min(∇²J)) is about 1e-5 N here


# --------------------------------------------------------------------------- 2
def test_tight_box_is_a_hard_bound():
    """|F_x|, |F_y| ≤ 1 N and a start 2 m off the reference: the bound is active, never exceeded.

    References: the box itself (tolerance 0 on the applied input, which is
    clipped), the KKT stationarity ‖∇J + λ_x‖ ≤ 1e-6 with λ_x ≠ 0 on the
    active components.
    """
    ocp = Ocp(horizon=5, u_min=(-1.0, -1.0, 2.0), u_max=(1.0, 1.0, 22.0))
    ctrl = IpoptController(IpoptSettings(ocp=ocp))
    x = np.array([2.0, -2.0, 0.4, 0.0, 0.0, 0.0])
    ctrl.reset(0.0, x)
    us = []
    for k in range(5):
        u = ctrl.step(k * ctrl.dt, x)
        assert np.all(np.isfinite(u))
        assert np.all(u >= ctrl.u_min) and np.all(u <= ctrl.u_max)
        U = ctrl.last_solution
        # The whole plan is inside the box too (honor_original_bounds; tolerance 0).
        assert np.all(U >= np.tile(ocp.u_min, 5)) and np.all(U <= np.tile(ocp.u_max, 5))
        us.append(u)
        x = _point_mass_step(x, u, ctrl.dt, ocp)
    rec = ctrl.records()
    assert np.all(rec.fallback == FALLBACK_NONE)
    # The first input saturates: F_x = −1 N (towards x_r = 0), F_y = +1 N, to 1e-6 N.
    np.testing.assert_allclose(us[0][:2], [-1.0, 1.0], atol=1e-6)
    assert np.all(rec.residual_norm <= 1e-6)


def test_tight_box_multipliers_make_the_kkt_residual_vanish():
    """At an active bound ∇J ≠ 0 but ∇J + λ_x = 0 (tolerance 1e-6 N)."""
    ocp = Ocp(horizon=5, u_min=(-1.0, -1.0, 2.0), u_max=(1.0, 1.0, 22.0))
    ctrl = IpoptController(IpoptSettings(ocp=ocp))
    x = np.array([2.0, -2.0, 0.4, 0.0, 0.0, 0.0])
    ctrl.reset(0.0, x)
    ctrl.step(0.0, x)
    U, lam = ctrl.last_solution, ctrl.last_multipliers
    # ∇_U J of P1; barrier=False because 0·∇B = 0·∞ at an active bound.
    F = _residual(ocp.replace(barrier=False), U, x, 0.0, _hover(ocp), 0.0)
    assert np.linalg.norm(F) > 1.0  # the unconstrained gradient is far from 0
    np.testing.assert_allclose(F + lam, 0.0, atol=1e-6)
    # CasADi's sign: λ_x = −∇J < 0 at an active lower bound (x), > 0 at an upper one (y).
    assert lam[0] < -0.1 and lam[1] > 0.1


# --------------------------------------------------------------------------- 3
def test_point_mass_closed_loop_tracks_the_lissajous():
    """3 s of exact point-mass closed loop, N = 5, Δt = δ = 0.1 s.

    References: the lissajous p_r(t); the error ‖p − p_r‖ falls from 0.40 m
    to 0.040 m at t = 3 s (measured; the converged NMPC reaches ~mm after
    5 s), asserted with margin as < 0.06 m, and it decreases over
    every 0.5 s; 30 records with iterations > 0, solver time > 0 and no fallback.
    """
    ocp = Ocp(horizon=5)
    ctrl = IpoptController(IpoptSettings(ocp=ocp))
    x = X0.copy()
    ctrl.reset(0.0, x)
    n = 30
    errors = []
    for k in range(n):
        t = k * ctrl.dt
        u = ctrl.step(t, x)
        assert np.all(np.isfinite(u)) and np.all(u >= ctrl.u_min) and np.all(u <= ctrl.u_max)
        errors.append(np.linalg.norm(x[:3] - ocp.reference.evaluate(t).p))
        x = _point_mass_step(x, u, ctrl.dt, ocp)
    final_error = np.linalg.norm(x[:3] - ocp.reference.evaluate(n * ctrl.dt).p)
    assert errors[0] > 0.35
    assert final_error < 0.06
    assert np.all(np.diff(errors[::5]) < 0)
    rec = ctrl.records()
    assert len(rec) == n
    np.testing.assert_allclose(rec.t, np.arange(n) * ctrl.dt, rtol=0, atol=1e-12)
    assert np.all(rec.iterations > 0)
    assert np.all(rec.solver_ns > 0)
    assert np.all(rec.update_ns >= rec.solver_ns)
    assert np.all(rec.fallback == FALLBACK_NONE)
    assert np.all(rec.horizon == 5)
    assert np.all(rec.residual_norm <= 1e-6)


def test_warm_start_gives_the_same_solution_in_fewer_iterations():
    """Warm (shifted primal + duals) and cold solves agree to 1e-7 N; warm needs fewer IPOPT iterations."""
    ocp = Ocp(horizon=10)
    warm = IpoptController(IpoptSettings(ocp=ocp))
    cold = IpoptController(IpoptSettings(ocp=ocp, warm_start=False))
    x = X0.copy()
    warm.reset(0.0, x)
    cold.reset(0.0, x)
    for k in range(10):
        t = k * 0.1
        uw = warm.step(t, x)
        cold.step(t, x)
        np.testing.assert_allclose(warm.last_solution, cold.last_solution, atol=1e-7)
        x = _point_mass_step(x, uw, 0.1, ocp)
    itw, itc = warm.records().iterations, cold.records().iterations
    assert itw[0] == itc[0]  # the first update is cold in both
    assert itw[1:].mean() < itc[1:].mean()


def test_shift_rule():
    """Δt = δ shifts by one stage, Δt = 2δ by two, a non-multiple or shift=False not at all."""
    ocp = Ocp(horizon=5)
    assert IpoptSettings(ocp=ocp).shift_stages == 1
    assert IpoptSettings(ocp=ocp, dt=0.2).shift_stages == 2
    assert IpoptSettings(ocp=ocp, dt=0.15).shift_stages == 0
    assert IpoptSettings(ocp=ocp, dt=0.05).shift_stages == 0
    assert IpoptSettings(ocp=ocp, shift=False).shift_stages == 0
    ctrl = IpoptController(IpoptSettings(ocp=ocp))
    V = np.arange(15.0)
    np.testing.assert_array_equal(ctrl._shifted(V), np.r_[np.arange(3.0, 15.0), 12.0, 13.0, 14.0])


# --------------------------------------------------------------------------- 4
@pytest.mark.parametrize(
    "field, value",
    [
        ("dt", 0.0), ("dt", -0.1), ("dt", float("nan")), ("dt", 11.0),
        ("tol", 0.0), ("tol", 1.0), ("tol", float("nan")),
        ("acceptable_tol", 1e-12), ("acceptable_tol", 2.0),
        ("acceptable_iter", -1), ("acceptable_iter", 1.5),
        ("max_iter", 0), ("max_iter", 2.0), ("max_iter", True),
        ("warm_start", "yes"), ("warm_start_duals", 1), ("shift", None), ("jit", "no"),
        ("warm_mu_init", 0.0), ("warm_mu_init", 10.0),
        ("print_level", -1), ("print_level", 13),
        ("name", ""),
    ],
)
def test_bad_settings_raise_value_error_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        IpoptSettings(**{field: value})


def test_bad_ocp_and_state_are_rejected():
    with pytest.raises(ValueError, match="ocp"):
        IpoptSettings(ocp="not an ocp")
    with pytest.raises(ValueError, match="settings"):
        IpoptController(settings=object())
    ctrl = IpoptController(IpoptSettings(ocp=Ocp(horizon=5)))
    with pytest.raises(RuntimeError):
        ctrl.step(0.0, X0)
    with pytest.raises(ValueError, match="x0"):
        ctrl.reset(0.0, np.full(6, np.nan))
    with pytest.raises(ValueError, match="t0"):
        ctrl.reset(float("inf"), X0)


def test_nan_state_gives_finite_input_and_fallback_2():
    """A NaN state or time gives exactly the hover force (0, 0, m g) (tolerance 0) and fallback code 2."""
    ocp = Ocp(horizon=5)
    ctrl = IpoptController(IpoptSettings(ocp=ocp))
    ctrl.reset(0.0, X0)
    ctrl.step(0.0, X0)
    bad = X0.copy()
    bad[2] = np.nan
    u = ctrl.step(0.1, bad)
    assert np.all(np.isfinite(u)) and np.all(u >= ctrl.u_min) and np.all(u <= ctrl.u_max)
    np.testing.assert_allclose(u, _hover(ocp), rtol=0, atol=0)  # the hover force (inside the box)
    u_inf_t = ctrl.step(float("nan"), X0)
    assert np.all(np.isfinite(u_inf_t))
    rec = ctrl.records()
    assert list(rec.fallback) == [FALLBACK_NONE, FALLBACK_NONFINITE, FALLBACK_NONFINITE]
    assert np.isnan(rec.residual_norm[1])
    # It recovers at the next finite state (cold restart).
    ctrl.step(0.3, X0)
    assert ctrl.records().fallback[-1] == FALLBACK_NONE


def test_solver_failure_applies_previous_input_and_fallback_3():
    """max_iter = 1 cannot converge from the cold start: IPOPT reports Maximum_Iterations_Exceeded."""
    ocp = Ocp(horizon=5)
    ctrl = IpoptController(IpoptSettings(ocp=ocp, max_iter=1))
    ctrl.reset(0.0, X0)
    u = ctrl.step(0.0, X0)
    assert ctrl.last_status == "Maximum_Iterations_Exceeded"
    np.testing.assert_allclose(u, _hover(ocp), rtol=0, atol=0)  # u_prev at reset is the hover force
    rec = ctrl.records()
    assert rec.fallback[0] == FALLBACK_DIVERGED
    assert rec.iterations[0] == 1
    assert np.isnan(rec.residual_norm[0])


def test_ipopt_is_silent_and_describe_is_complete(capfd):
    ocp = Ocp(horizon=5)
    ctrl = IpoptController(IpoptSettings(ocp=ocp))
    ctrl.reset(0.0, X0)
    ctrl.step(0.0, X0)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    d = ctrl.describe()
    assert d["controller"] == "ipopt" and d["N"] == 5 and d["tol"] == 1e-10
    assert d["warm_start"] is True and d["shift_stages"] == 1 and d["bounds"] == "hard"
    json.dumps(d)  # JSON-serialisable


def test_jit_gives_the_same_inputs(toolchain_missing):
    """jit=True (CasADi compiles f, ∇f, ∇²L with gcc, ~1.6 s at N = 5): same inputs to 1e-9 N."""
    if shutil.which("gcc") is None:
        toolchain_missing("CasADi's shell JIT compiler needs gcc")  # fails instead where toolchains are required
    ocp = Ocp(horizon=5)
    jit = IpoptController(IpoptSettings(ocp=ocp, jit=True))
    ref = IpoptController(IpoptSettings(ocp=ocp))
    jit.reset(0.0, X0)
    ref.reset(0.0, X0)
    x = X0.copy()
    for k in range(3):
        u = jit.step(0.1 * k, x)
        np.testing.assert_allclose(u, ref.step(0.1 * k, x), rtol=0, atol=1e-9)
        x = _point_mass_step(x, u, 0.1, ocp)
    assert np.all(jit.records().fallback == FALLBACK_NONE)


def test_settings_hold_the_engines_ipopt_settings():
    """The baseline's IPOPT settings are the engine's (composed): max_iter 200 (Table 1), numpy numbers taken."""
    from quadmpc.engine.ipopt_settings import IpoptOcpSettings

    s = IpoptSettings(ocp=Ocp(horizon=5), max_iter=np.int64(50), tol=np.float32(1e-9))
    assert isinstance(s.solver, IpoptOcpSettings) and s.solver.bounds == "hard"
    assert s.max_iter == 50 and type(s.max_iter) is int and s.solver.tol == s.tol
    assert IpoptSettings().max_iter == 200 and IpoptOcpSettings().max_iter == 500
    assert IpoptSettings().dt == 0.1 and s.replace(max_iter=7).solver.max_iter == 7
    with pytest.raises(ValueError, match="bounds"):
        IpoptSettings(solver=IpoptOcpSettings(bounds="barrier"))
    with pytest.raises(TypeError, match="eps"):
        IpoptSettings(eps=1e-3)
