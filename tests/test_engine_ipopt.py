"""IPOPT on an engine OcpDescription (quadmpc.engine.ipopt): the same OCP, solved to convergence.

References: the description's own condensed cost (built here from its
per-stage functions ``qe_step``/``qe_stage_cost``/``qe_terminal_cost``) and
its gradient, which is the C/GMRES residual F; hard constraints checked
directly. Small problems (N = 8) keep every solve in milliseconds.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from quadmpc.engine.ipopt import IpoptOcpController, IpoptOcpSolver
from quadmpc.engine.ipopt_settings import IpoptOcpSettings
from quadmpc.examples import cartpole, unicycle

N = 8


def _condensed_cost(desc, eps: float):
    """J(U) of the description (the function whose gradient the C/GMRES residual is) as a CasADi Function."""
    fns = desc.functions()
    step, stage, term = fns["qe_step"], fns["qe_stage_cost"], fns["qe_terminal_cost"]
    U = ca.SX.sym("U", desc.nu, desc.horizon)
    x0 = ca.SX.sym("x0", desc.nx)
    P = ca.SX.sym("P", desc.n_ps, desc.horizon + 1)
    q = ca.SX.sym("q", desc.n_pg)
    up = ca.SX.sym("up", desc.nu)
    delta = ca.SX.sym("delta")
    J, x, u_prev = 0, x0, up
    for i in range(desc.horizon):
        J = J + stage(x, U[:, i], u_prev, P[:, i], q, eps, delta)
        x = step(x, U[:, i], P[:, i], q, delta)
        u_prev = U[:, i]
    J = J + term(x, P[:, desc.horizon], q)
    Uv = ca.vec(U)
    args = [Uv, x0, ca.vec(P), q, up, delta]
    return ca.Function("J", args, [J]), ca.Function("F", args, [ca.gradient(J, Uv)])


@pytest.fixture(scope="module")
def uni():
    s = unicycle.UnicycleSettings(horizon=N, x0=(-0.9, -0.05, 0.1), start_x=-0.6)
    desc = unicycle.description(s)
    P = unicycle.reference(s, s.step * np.arange(N + 1))
    return s, desc, P


def test_barrier_mode_solves_the_engine_problem(uni):
    """IPOPT's barrier-mode optimum is a zero of the C/GMRES residual F = ∇J (|F|∞ < 1e-6) and its objective
    equals the description's condensed cost there (1e-9 relative); the obstacle is active (h ∈ relaxed zone or
    close), so the barrier matters."""
    s, desc, P = uni
    eps = 1e-3
    solver = IpoptOcpSolver(desc, IpoptOcpSettings(bounds="barrier", eps=eps))
    up = np.array([s.speed, 0.0])
    sol, _ = solver.solve(s.x0, P, s.obstacle, up, s.step)
    assert sol.success, sol.status
    J, F = _condensed_cost(desc, eps)
    args = [sol.U.reshape(-1), s.x0, P.reshape(-1), s.obstacle, up, s.step]
    assert float(J(*args)) == pytest.approx(sol.cost, rel=1e-9)
    assert np.max(np.abs(np.array(F(*args)))) < 1e-6
    # The predicted states are those of the engine's one-step model.
    X = solver.rollout(s.x0, sol.U, P, np.array(s.obstacle), s.step)
    np.testing.assert_allclose(sol.X, X, atol=1e-9)


def test_hard_mode_is_p1(uni):
    """Hard mode: bounds and h ≤ 0 hold (1e-8) with the obstacle active, KKT ∞-norm < 1e-6; its cost is no
    larger than that of the ε = 0.1 barrier optimum, a feasible point of the same P1 (1e-9); as ε decreases
    the barrier optimum approaches it. At ε = 1e-3 the engine's relaxed log (r = 1e-3) lets the prediction
    enter h > 0 slightly — which is why the unicycle example keeps a margin."""
    s, desc, P = uni
    up = np.array([s.speed, 0.0])
    hard, _ = IpoptOcpSolver(desc).solve(s.x0, P, s.obstacle, up, s.step)
    assert hard.success and hard.kkt < 1e-6
    assert np.all(hard.U >= np.array(desc.u_min) - 1e-8) and np.all(hard.U <= np.array(desc.u_max) + 1e-8)
    hfun = desc.functions()["qe_h"]

    def h_max(sol):
        return max(float(hfun(sol.X[i], sol.U[i], P[i], s.obstacle)) for i in range(1, N))

    assert -1e-8 < h_max(hard) <= 1e-8, "the obstacle constraint should be active in this test"
    J0, _ = _condensed_cost(desc.replace(barrier=False, h=None), 0.0)
    dist = []
    for eps in (1e-1, 1e-2, 1e-3):
        bar, _ = IpoptOcpSolver(desc, IpoptOcpSettings(bounds="barrier", eps=eps)).solve(s.x0, P, s.obstacle, up,
                                                                                        s.step)
        assert bar.success
        if eps == 1e-1:
            assert h_max(bar) < 0.0
            J_bar = float(J0(bar.U.reshape(-1), s.x0, P.reshape(-1), s.obstacle, up, s.step))
            assert hard.cost <= J_bar * (1 + 1e-9)
        dist.append(np.max(np.abs(bar.U - hard.U)))
    assert dist[0] > dist[1] > dist[2]
    assert dist[2] < 1e-2


def test_warm_started_updates_equal_cold_solves():
    """In closed loop the shifted warm start changes the speed, not the answer: each update's solution equals a
    cold solve at the same state (1e-6 in the inputs)."""
    s = cartpole.CartPoleSettings(horizon=N, step=0.1, dt=0.1)
    desc = cartpole.description(s)
    ctl = IpoptOcpController(desc)
    cold = IpoptOcpSolver(desc, IpoptOcpSettings(warm_start=False))
    P = np.zeros((N + 1, 0))
    x = np.array([0.0, 2.6, 0.0, 0.0])
    ctl.reset(0.0, x, P, (0.0,))
    f = ca.Function("f", [desc.x, desc.u, desc.p_stage, desc.p_global], [desc.f])
    u_prev = np.zeros(1)
    for k in range(4):
        step = ctl.update(0.1 * k, x, P, (0.0,))
        assert step.fallback == 0 and step.status == "Solve_Succeeded"
        ref, _ = cold.solve(x, P, (0.0,), u_prev, 0.1)
        np.testing.assert_allclose(ctl.last_solution.U, ref.U, atol=1e-6)
        u_prev = step.u
        x = x + 0.1 * np.array(f(x, step.u, P[0], (0.0,))).reshape(-1)
    rec = ctl.records()
    assert len(rec) == 4 and np.all(rec.fallback == 0) and np.all(rec.iterations > 0)


def test_nonfinite_state_gives_safe_input_and_code_2():
    """A NaN state: the description's safe input (0 N for the cart-pole), fallback code 2, next solve cold."""
    s = cartpole.CartPoleSettings(horizon=N)
    ctl = IpoptOcpController(cartpole.description(s))
    P = np.zeros((N + 1, 0))
    ctl.reset(0.0, np.zeros(4), P, (0.0,))
    step = ctl.update(0.0, [math.nan, 0, 0, 0], P, (0.0,))
    assert step.fallback == 2 and np.array_equal(step.u, [0.0])
    step = ctl.update(ctl.dt, np.zeros(4), P, (0.0,))  # the next update of its grid
    assert step.fallback == 0


def test_bad_input_names_the_parameter(uni):
    s, desc, P = uni
    ctl = IpoptOcpController(desc)
    with pytest.raises(ValueError, match="p_stage must have shape"):
        ctl.reset(0.0, s.x0, P[:-1], s.obstacle)
    with pytest.raises(ValueError, match="p_global must have n_pg = 3"):
        ctl.reset(0.0, s.x0, P, (0.0, 0.0))
    with pytest.raises(ValueError, match="x0 must be 3 finite numbers"):
        ctl.reset(0.0, (0.0, 0.0), P, s.obstacle)
    with pytest.raises(ValueError, match="U0 must be a finite array of shape"):
        ctl.reset(0.0, s.x0, P, s.obstacle, U0=np.zeros((N, 3)))
    with pytest.raises(RuntimeError, match="reset"):
        IpoptOcpController(desc).update(0.0, s.x0, P, s.obstacle)
    with pytest.raises(ValueError, match="IpoptOcpSettings.bounds must be one of"):
        IpoptOcpSettings(bounds="soft")
    with pytest.raises(ValueError, match="IpoptOcpSettings.acceptable_tol"):
        IpoptOcpSettings(tol=1e-8, acceptable_tol=1e-9)
    with pytest.raises(ValueError, match="description must be"):
        IpoptOcpSolver("not a description")


def test_derived_globals_are_computed_inside_the_nlp():
    """The quadrotor's 1/m is a derived global: IPOPT's NLP computes it from the mass, so a wrong value in
    that entry gives the same solution (reference: the solve with p_global from global_parameters, 1e-12),
    as does the safe input of a NaN state (reference: m g e3 exactly)."""
    from quadmpc.quadrotor.description import GLOBAL_LAYOUT, global_parameters, quadrotor_description, stage_parameters
    from quadmpc.quadrotor.ocp import Ocp
    from quadmpc.quadrotor.params import VehicleParams

    ocp = Ocp(horizon=N, params=VehicleParams(mass=1.4))
    desc = quadrotor_description(ocp)
    solver = IpoptOcpSolver(desc)
    pg = global_parameters(ocp)
    junk = pg.copy()
    junk[GLOBAL_LAYOUT["inv_mass"]] = 123.0
    P = stage_parameters(ocp.reference, 0.0, N, ocp.step)
    x0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    up = np.array([0.0, 0.0, 1.4 * 9.81])
    ref, _ = solver.solve(x0, P, pg, up, ocp.step)
    got, _ = solver.solve(x0, P, junk, up, ocp.step)
    np.testing.assert_allclose(got.U, ref.U, rtol=0, atol=1e-12 * np.max(np.abs(ref.U)))
    np.testing.assert_array_equal(solver.safe_input(P[0], junk), [0.0, 0.0, 1.4 * 9.81])
