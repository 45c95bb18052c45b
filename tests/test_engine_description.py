"""The engine's OCP description: validation before anything is compiled, and its per-stage functions."""

import math

import casadi as ca
import numpy as np
import pytest

from quadmpc.engine import LyapunovCheck, OcpDescription
from quadmpc.quadrotor.description import global_parameters, quadrotor_description, stage_parameters
from quadmpc.quadrotor.ocp import Ocp


_X, _U, _PG = ca.SX.sym("x", 4), ca.SX.sym("u", 1), ca.SX.sym("pg", 1)


def _cartpole(**kw):
    x, u, pg = _X, _U, _PG
    f = ca.vertcat(x[2], x[3], u[0] - pg[0] * ca.sin(x[1]), ca.cos(x[1]) * u[0])
    args = dict(name="cp", x=x, u=u, p_stage=ca.SX(0, 1), p_global=pg, f=f,
                stage_cost=ca.sumsqr(x) + 0.1 * ca.sumsqr(u), terminal_cost=ca.sumsqr(x), u_min=(-5.0,), u_max=(5.0,))
    args.update(kw)
    return OcpDescription(**args)


def _residual(desc, U, x0, ps, pg, up, eps, delta, N):
    """F (N nu,) by the sweeps over the per-stage functions (CasADi evaluation)."""
    fs = desc.functions()
    nu = desc.nu
    us = [U[nu * i: nu * i + nu] for i in range(N)]
    xs = [x0]
    for i in range(N):
        xs.append(np.array(fs["qe_step"](xs[i], us[i], ps[i], pg, delta)).ravel())
    lam = np.array(fs["qe_phix"](xs[N], ps[N], pg)).ravel()
    ups = [up] + us[:-1]
    Fs = [None] * N
    hup_next = None
    for i in range(N - 1, -1, -1):
        hx, hu, hup = (np.array(a).ravel() for a in fs["qe_grad"](xs[i], us[i], ups[i], lam, ps[i], pg, eps, delta))
        Fs[i] = hu if hup_next is None else hu + hup_next
        hup_next, lam = hup, hx
    return np.concatenate(Fs)


def _cost(desc, U, x0, ps, pg, up, eps, delta, N):
    fs = desc.functions()
    nu = desc.nu
    J, x = 0, x0
    for i in range(N):
        u = U[nu * i: nu * i + nu]
        J = J + fs["qe_stage_cost"](x, u, up, ps[i], pg, eps, delta)
        x = fs["qe_step"](x, u, ps[i], pg, delta)
        up = u
    return J + fs["qe_terminal_cost"](x, ps[N], pg)


@pytest.mark.parametrize("disc", ["euler", "rk4"])
def test_residual_is_gradient_of_condensed_cost_with_h(disc):
    """F = ∇_U J (CasADi AD of the condensed cost; tolerance 1e-10 relative), state constraint included."""
    base = _cartpole()
    x = base.x
    # h active at the start (x0[0] = 0.4 > 0.35 - r): the relaxed branch of the barrier is exercised too.
    desc = _cartpole(discretization=disc, rho=0.7, h=ca.vertcat(x[0] - 0.35, -x[0] - 2.0))
    N, delta = 6, 0.05
    Us = ca.SX.sym("U", N)
    x0 = np.array([0.4, 0.3, -0.1, 0.2])
    ps = np.zeros((N + 1, 0))
    pg = np.array([9.81])
    J = _cost(desc, Us, x0, ps, pg, np.array([0.3]), 0.01, delta, N)
    gJ = ca.Function("g", [Us], [ca.gradient(J, Us)])
    U = np.linspace(-1, 1, N)
    F = _residual(desc, U, x0, ps, pg, np.array([0.3]), 0.01, delta, N)
    ref = np.array(gJ(U)).ravel()
    assert np.max(np.abs(F - ref)) <= 1e-10 * max(1.0, np.max(np.abs(ref)))


def test_quadrotor_instance_residual_equals_former_ocp():
    """The quadrotor description's sweeps give the former Ocp's F (its own CasADi residual; 1e-12 relative)."""
    ocp = Ocp(horizon=10)
    desc = quadrotor_description(ocp)
    t = 0.3
    ps = stage_parameters(ocp.reference, t, 10, ocp.step)
    pg = global_parameters(ocp)
    rng = np.random.default_rng(0)
    U = ocp.feedforward(t) + 0.1 * rng.normal(size=30)
    x0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    up = np.array([0.0, 0.0, 11.0])
    F = _residual(desc, U, x0, ps, pg, up, 1e-3, ocp.step, 10)
    ref = np.array(ocp.residual_function()(U, x0, t, up, 1e-3)).ravel()
    assert np.max(np.abs(F - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("kw, match", [
    (dict(name="1bad"), "name"),
    (dict(u_min=(5.0,), u_max=(5.0,)), "u_min must be < u_max"),
    (dict(u_min=(-1.0, 0.0)), "u_min must have nu = 1"),
    (dict(u_min=(math.nan,)), "u_min must not contain NaN"),
    (dict(horizon=0), r"horizon \(N\) must be an integer in \[1, 500\]"),
    (dict(horizon=501), r"horizon"),
    (dict(max_horizon=3), r"max_horizon must be an integer in \[horizon, 500\]"),
    (dict(step=0.0), r"step \(δ\) must be in \(0, 10\]"),
    (dict(step=None, horizon_length=1.0), "alpha"),
    (dict(horizon_length=1.0, alpha=1.0), "not both"),
    (dict(discretization="rk45"), "discretization"),
    (dict(rho=-1.0), "rho"),
    (dict(f=ca.SX.zeros(3, 1)), r"f must have shape \(4, 1\)"),
    (dict(stage_cost=ca.SX.zeros(2, 1)), r"stage_cost must have shape \(1, 1\)"),
    (dict(terminal_cost=ca.sumsqr(ca.SX.sym("w", 2))), "terminal_cost depends on the symbol"),
    (dict(f=ca.MX.sym("a", 4)), "MX"),
    (dict(x=ca.SX.sym("x", 4) * 2), "pure symbols"),
    (dict(h=ca.SX.sym("q", 2)), "h depends on the symbol"),
    (dict(h_relaxation=0.0), "h_relaxation"),
    (dict(derived_globals=ca.vertcat(_X[0])), "derived_globals depends on the symbol x_0"),
    (dict(derived_globals=ca.vertcat(2.0 * _PG[0])), "derived_globals depends on the symbol pg"),
    (dict(derived_globals=ca.vertcat(1.0, 2.0)), "derived_globals has 2 entries, more than p_global's n_pg = 1"),
])
def test_bad_descriptions_name_the_field(kw, match):
    with pytest.raises(ValueError, match=match):
        _cartpole(**kw)


def test_non_differentiable_model_names_the_field(monkeypatch):
    """CasADi raising while differentiating becomes a ValueError naming the field (before any compile)."""
    real = ca.gradient

    def failing(expr, wrt):
        raise RuntimeError("not differentiable")

    monkeypatch.setattr(ca, "gradient", failing)
    with pytest.raises(ValueError, match="OcpDescription.f is not differentiable"):
        _cartpole()
    monkeypatch.setattr(ca, "gradient", real)


def test_terminal_cost_cannot_depend_on_u():
    d = _cartpole()
    with pytest.raises(ValueError, match="terminal_cost depends on the symbol u"):
        d.replace(terminal_cost=ca.sumsqr(d.u))


def test_lyapunov_check_validated():
    d = _cartpole()
    z = ca.SX.sym("z", 2)
    with pytest.raises(ValueError, match="lyapunov.z_dot is required"):
        d.replace(lyapunov=LyapunovCheck(V=ca.sumsqr(d.x), u_aux=-d.x[0:1], z=z))
    with pytest.raises(ValueError, match=r"lyapunov.u_aux must have shape \(1, 1\)"):
        d.replace(lyapunov=LyapunovCheck(V=ca.sumsqr(d.x), u_aux=d.x[0:2]))
    ok = d.replace(lyapunov=LyapunovCheck(V=ca.sumsqr(d.x) + ca.sumsqr(z), u_aux=-d.x[0:1], z=z, z_dot=d.x[0:2]))
    fs = ok.functions()
    # V̇ by AD: V_x f + V_z ż.
    xv, zv, uv = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0.5, -0.2]), np.array([0.7])
    vd = float(fs["qe_vdot"](xv, zv, uv, np.zeros(0), np.array([9.81])))
    f = np.array(ca.Function("f", [d.x, d.u, d.p_global], [d.f])(xv, uv, 9.81)).ravel()
    assert vd == pytest.approx(2 * xv @ f + 2 * zv @ xv[0:2], rel=1e-12)


def test_unbounded_entries_and_safe_input():
    d = _cartpole(u_min=(-math.inf,), u_max=(3.0,), safe_input=ca.SX(7.0))
    fs = d.functions()
    assert float(fs["qe_misc"](np.zeros(4), np.zeros(0), np.array([1.0]))[1]) == 3.0
    assert d.key() != _cartpole().key()
    assert d.key() == _cartpole(u_min=(-math.inf,), u_max=(3.0,), safe_input=ca.SX(7.0)).key()


def test_growing_horizon_delta():
    d = _cartpole(step=None, horizon_length=2.0, alpha=1.0, horizon=10)
    assert d.growing
    assert d.delta(0.0) == pytest.approx(2e-6 / 10)
    assert d.delta(1.0) == pytest.approx(2.0 * (1 - math.exp(-1.0)) / 10, rel=1e-15)
    # N and δ are runtime: they are not part of the key.
    assert d.key() == d.replace(horizon=20).key()


def test_derived_globals_follow_the_other_entries():
    """A derived global (here 1/m, the last entry of p_global) is recomputed from the others by
    complete_globals (reference: 1/m in numpy, exactly), and the per-stage functions see the value they
    are given (reference: the same description with m/… written out, to 1e-15 relative)."""
    q = ca.SX.sym("q", 2)  # mass, its reciprocal (derived)
    f_inv = ca.vertcat(_X[2], _X[3], _U[0] * q[1] - ca.sin(_X[1]), ca.cos(_X[1]) * _U[0])
    f_div = ca.vertcat(_X[2], _X[3], _U[0] / q[0] - ca.sin(_X[1]), ca.cos(_X[1]) * _U[0])
    d_inv = _cartpole(p_global=q, f=f_inv, derived_globals=1.0 / q[0])
    d_div = _cartpole(p_global=q, f=f_div)
    assert d_inv.n_derived == 1 and d_div.n_derived == 0
    pg = d_inv.complete_globals([1.7, -99.0])
    assert pg.tolist() == [1.7, 1.0 / 1.7]
    np.testing.assert_array_equal(d_div.complete_globals([1.7, -99.0]), [1.7, -99.0])
    with pytest.raises(ValueError, match="p_global must have n_pg = 2 entries, got 3"):
        d_inv.complete_globals([1.0, 2.0, 3.0])
    x, u = np.array([0.1, 0.2, -0.3, 0.4]), np.array([0.7])
    a = np.array(d_inv.functions()["qe_step"](x, u, np.zeros(0), pg, 0.05)).ravel()
    b = np.array(d_div.functions()["qe_step"](x, u, np.zeros(0), pg, 0.05)).ravel()
    np.testing.assert_allclose(a, b, rtol=1e-15, atol=0.0)
    assert np.array(d_inv.functions()["qe_derive"](pg)).ravel().tolist() == [1.0 / 1.7]
