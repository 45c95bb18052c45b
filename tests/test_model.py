"""Tests for quadmpc.quadrotor.model (paper eqs. 1-2 and 11)."""

import casadi as ca
import numpy as np
import pytest

from quadmpc.quadrotor.model import (
    coriolis_matrix,
    discretize,
    euler_rate_matrix,
    inertia_matrix,
    point_mass_function,
    point_mass_rhs,
    rigid_body_function,
    rigid_body_rhs,
    rk4_step,
    rotation_matrix,
)
from quadmpc.quadrotor.params import VehicleParams

PARAMS = VehicleParams()


def _random_angles(rng, n):
    # Stay away from the θ = ±π/2 singularity of the Euler-angle model.
    return np.column_stack([
        rng.uniform(-np.pi, np.pi, n),
        rng.uniform(-1.3, 1.3, n),
        rng.uniform(-np.pi, np.pi, n),
    ])


def _dm(x):
    return np.asarray(ca.DM(x), dtype=float)


def _rx(a):
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _ry(a):
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _rz(a):
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def test_rotation_matrix_is_zyx_product_and_orthonormal():
    """R = Rz(ψ) Ry(θ) Rx(φ) (numpy product as reference) and RᵀR = I, det R = 1; tolerance 1e-12."""
    rng = np.random.default_rng(0)
    for phi, theta, psi in _random_angles(rng, 20):
        r = _dm(rotation_matrix([phi, theta, psi]))
        np.testing.assert_allclose(r, _rz(psi) @ _ry(theta) @ _rx(phi), atol=1e-12)
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert abs(np.linalg.det(r) - 1.0) < 1e-12


def test_euler_rate_matrix_maps_rates_to_body_rates():
    """Body rates from W Θ̇ equal the vee of Rᵀ Ṙ (Ṙ by central differences, h = 1e-6); tolerance 1e-7."""
    rng = np.random.default_rng(1)
    h = 1e-6
    for angles in _random_angles(rng, 10):
        rates = rng.normal(size=3)
        r_dot = (_dm(rotation_matrix(angles + h * rates)) - _dm(rotation_matrix(angles - h * rates))) / (2 * h)
        omega_hat = _dm(rotation_matrix(angles)).T @ r_dot
        omega = np.array([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]])
        np.testing.assert_allclose(_dm(euler_rate_matrix(angles)) @ rates, omega, atol=1e-7)


def test_inertia_matrix_matches_paper_closed_form():
    """J entries equal the paper's closed form (as printed in the paper) at random angles; tolerance 1e-12 absolute."""
    i11, i22, i33 = PARAMS.inertia
    rng = np.random.default_rng(2)
    for phi, theta, psi in _random_angles(rng, 50):
        j = _dm(inertia_matrix([phi, theta, psi], PARAMS))
        sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
        expected = np.empty((3, 3))
        expected[0, 0] = i11
        expected[0, 1] = 0.0
        expected[0, 2] = -i11 * st
        expected[1, 1] = i22 * cf**2 + i33 * sf**2
        expected[1, 2] = (i22 - i33) * cf * sf * ct
        expected[2, 2] = i11 * st**2 + i22 * sf**2 * ct**2 + i33 * cf**2 * ct**2
        expected[1, 0], expected[2, 0], expected[2, 1] = expected[0, 1], expected[0, 2], expected[1, 2]
        np.testing.assert_allclose(j, expected, rtol=0, atol=1e-12)


def test_jdot_minus_2c_is_skew_symmetric():
    """J̇ − 2C is skew-symmetric, J̇ by AD along Θ̇ (jtimes); tolerance 1e-10 absolute on (N + Nᵀ)."""
    theta = ca.SX.sym("theta", 3)
    rate = ca.SX.sym("rate", 3)
    j = inertia_matrix(theta, PARAMS)
    j_dot = ca.reshape(ca.jtimes(ca.vec(j), theta, rate), 3, 3)
    n = j_dot - 2 * coriolis_matrix(theta, rate, PARAMS)
    f = ca.Function("n", [theta, rate], [n + n.T])
    rng = np.random.default_rng(3)
    for angles in _random_angles(rng, 50):
        sym = _dm(f(angles, rng.normal(scale=3.0, size=3)))
        assert np.max(np.abs(sym)) < 1e-10, f"N + Nᵀ max {np.max(np.abs(sym)):.3e} > 1e-10"


def test_coriolis_term_is_lagrangian():
    """C Θ̇ = J̇ Θ̇ − ½ ∂(Θ̇ᵀJΘ̇)/∂Θ (Euler-Lagrange with AD as reference); tolerance 1e-12 absolute."""
    theta = ca.SX.sym("theta", 3)
    rate = ca.SX.sym("rate", 3)
    j = inertia_matrix(theta, PARAMS)
    kinetic = 0.5 * ca.mtimes([rate.T, j, rate])
    j_dot = ca.reshape(ca.jtimes(ca.vec(j), theta, rate), 3, 3)
    reference = ca.mtimes(j_dot, rate) - ca.gradient(kinetic, theta)
    residual = ca.mtimes(coriolis_matrix(theta, rate, PARAMS), rate) - reference
    f = ca.Function("r", [theta, rate], [residual])
    rng = np.random.default_rng(4)
    for angles in _random_angles(rng, 20):
        assert np.max(np.abs(_dm(f(angles, rng.normal(scale=3.0, size=3))))) < 1e-12


def test_functions_accept_sx_mx_and_numbers():
    """SX, MX and numeric inputs give the same C and ẋ; tolerance 1e-14 absolute."""
    angles = np.array([0.3, -0.4, 1.1])
    rates = np.array([0.5, -1.2, 0.7])
    numeric = _dm(coriolis_matrix(angles, rates, PARAMS))
    for sym_type in (ca.SX, ca.MX):
        a, r = sym_type.sym("a", 3), sym_type.sym("r", 3)
        c = coriolis_matrix(a, r, PARAMS)
        assert isinstance(c, sym_type)
        np.testing.assert_allclose(_dm(ca.Function("c", [a, r], [c])(angles, rates)), numeric, atol=1e-14)
        x, f, tau = sym_type.sym("x", 12), sym_type.sym("f"), sym_type.sym("tau", 3)
        xdot = rigid_body_rhs(x, f, tau, PARAMS)
        assert isinstance(xdot, sym_type) and xdot.shape == (12, 1)
        x0 = np.r_[0.1, 0.2, 0.3, 0.0, 0.1, -0.1, angles, rates]
        np.testing.assert_allclose(
            _dm(ca.Function("f", [x, f, tau], [xdot])(x0, 10.0, [0.01, -0.02, 0.0])),
            _dm(rigid_body_function(PARAMS)(x0, 10.0, [0.01, -0.02, 0.0], np.zeros(3))),
            atol=1e-14,
        )


def test_hover_is_equilibrium():
    """Level attitude, zero rates, thrust = m g, τ = 0, no external force: ẋ = 0 to 1e-12."""
    f = rigid_body_function(PARAMS)
    x = np.r_[0.3, -0.2, 1.0, np.zeros(9)]
    xdot = _dm(f(x, PARAMS.hover_force, np.zeros(3), np.zeros(3)))
    assert np.max(np.abs(xdot)) < 1e-12
    assert np.max(np.abs(_dm(point_mass_function(PARAMS)(x[:6], [0, 0, PARAMS.hover_force])))) < 1e-12


def test_translational_dynamics():
    """m p̈ = −m g e3 + R e3 f + F_ext (numpy reference); tolerance 1e-12 absolute."""
    rng = np.random.default_rng(5)
    f = rigid_body_function(PARAMS)
    for angles in _random_angles(rng, 10):
        x = np.r_[rng.normal(size=6), angles, rng.normal(size=3)]
        thrust, f_ext = 12.0, rng.normal(size=3)
        xdot = _dm(f(x, thrust, rng.normal(size=3) * 0.01, f_ext)).ravel()
        r = _rz(angles[2]) @ _ry(angles[1]) @ _rx(angles[0])
        expected = (r[:, 2] * thrust + f_ext) / PARAMS.mass - np.array([0, 0, PARAMS.gravity])
        np.testing.assert_allclose(xdot[0:3], x[3:6], atol=1e-12)
        np.testing.assert_allclose(xdot[3:6], expected, atol=1e-12)
        np.testing.assert_allclose(xdot[6:9], x[9:12], atol=1e-12)


def test_rotational_kinetic_energy_conserved():
    """τ = 0, thrust = 0: RK4 with h = 1e-4 s over 1 s keeps ½Θ̇ᵀJΘ̇ constant to 1e-8 relative."""
    h, steps = 1e-4, 10_000
    x = ca.SX.sym("x", 12)
    rhs = rigid_body_function(PARAMS)
    step = ca.Function("step", [x], [rk4_step(lambda s: rhs(s, 0.0, ca.DM.zeros(3), ca.DM.zeros(3)), x, h)])
    trajectory = step.mapaccum("traj", steps)
    angles, rates = np.array([0.4, -0.3, 0.2]), np.array([1.5, -0.8, 2.0])
    x0 = np.r_[np.zeros(6), angles, rates]
    xs = _dm(trajectory(x0))
    x_end = xs[:, -1]

    def energy(state):
        j = _dm(inertia_matrix(state[6:9], PARAMS))
        return 0.5 * state[9:12] @ j @ state[9:12]

    e0, e1 = energy(x0), energy(x_end)
    assert np.max(np.abs(x_end[6:9] - angles)) > 0.1, "attitude must actually move for the test to mean anything"
    assert abs(e1 - e0) / e0 < 1e-8, f"relative energy drift {abs(e1 - e0) / e0:.3e} > 1e-8"
    # Energy only sees the symmetric part of C (Θ̇ᵀCΘ̇), so C transposed would pass
    # it too; the body angular-momentum magnitude ‖I ω‖, also a first integral of
    # the torque-free body, catches that (drift 4e-2 with Cᵀ). Tolerance 1e-8 relative.
    def momentum(state):
        omega = _dm(euler_rate_matrix(state[6:9])) @ state[9:12]
        return np.linalg.norm(np.asarray(PARAMS.inertia) * omega)

    assert abs(momentum(x_end) - momentum(x0)) / momentum(x0) < 1e-8


def _central_jacobian(fun, x, h=1e-6):
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((fun(x + e) - fun(x - e)) / (2 * h))
    return np.column_stack(cols)


def test_rigid_body_jacobian_matches_finite_differences():
    """AD Jacobians of ẋ wrt (x, thrust, torque, f_ext) vs central differences, h = 1e-6; tolerance 1e-6 absolute."""
    x, f, tau, fe = ca.SX.sym("x", 12), ca.SX.sym("f"), ca.SX.sym("tau", 3), ca.SX.sym("fe", 3)
    z = ca.vertcat(x, f, tau, fe)
    xdot = rigid_body_rhs(x, f, tau, PARAMS, fe)
    fun = ca.Function("f", [z], [xdot])
    jac = ca.Function("j", [z], [ca.jacobian(xdot, z)])
    rng = np.random.default_rng(6)
    for angles in _random_angles(rng, 5):
        z0 = np.r_[rng.normal(size=6), angles, rng.normal(size=3), 11.0, rng.normal(size=3) * 0.01, rng.normal(size=3)]
        fd = _central_jacobian(lambda zz: _dm(fun(zz)).ravel(), z0)
        np.testing.assert_allclose(_dm(jac(z0)), fd, rtol=0, atol=1e-6)


def test_point_mass_jacobian_matches_finite_differences():
    """Point-mass Jacobian (constant: [[0, I], [0, 0]], [0; I/m]) vs central differences; tolerance 1e-9 absolute."""
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    xdot = point_mass_rhs(x, u, PARAMS)
    jac = _dm(ca.Function("j", [x, u], [ca.jacobian(xdot, ca.vertcat(x, u))])(np.ones(6), np.ones(3)))
    fun = point_mass_function(PARAMS)
    fd = _central_jacobian(lambda z: _dm(fun(z[:6], z[6:])).ravel(), np.r_[np.ones(6), np.ones(3)])
    np.testing.assert_allclose(jac, fd, atol=1e-9)
    expected = np.zeros((6, 9))
    expected[0:3, 3:6] = np.eye(3)
    expected[3:6, 6:9] = np.eye(3) / PARAMS.mass
    np.testing.assert_allclose(jac, expected, atol=1e-15)


def test_discretize_point_mass_euler_and_rk4():
    """Constant u: rk4 equals the exact solution p + vδ + ½aδ², v + aδ to 1e-12; euler equals x + δ f(x) to 1e-12."""
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 3)
    rhs = lambda xx, uu: point_mass_rhs(xx, uu, PARAMS)  # noqa: E731
    rng = np.random.default_rng(7)
    for dt in (0.01, 0.1, 0.5):
        f_rk4 = ca.Function("rk4", [x, u], [discretize(rhs, x, u, dt, "rk4")])
        f_euler = ca.Function("euler", [x, u], [discretize(rhs, x, u, dt, "euler")])
        x0, u0 = rng.normal(size=6), rng.normal(size=3) * 5 + np.array([0, 0, 11.0])
        a = u0 / PARAMS.mass - np.array([0, 0, PARAMS.gravity])
        exact = np.r_[x0[:3] + x0[3:] * dt + 0.5 * a * dt**2, x0[3:] + a * dt]
        np.testing.assert_allclose(_dm(f_rk4(x0, u0)).ravel(), exact, atol=1e-12)
        euler = np.r_[x0[:3] + x0[3:] * dt, x0[3:] + a * dt]
        np.testing.assert_allclose(_dm(f_euler(x0, u0)).ravel(), euler, atol=1e-12)


def test_discretize_works_with_mx_and_symbolic_dt():
    """MX state and symbolic step give the same result as numbers; tolerance 1e-14."""
    x, u, dt = ca.MX.sym("x", 6), ca.MX.sym("u", 3), ca.MX.sym("dt")
    rhs = point_mass_function(PARAMS)
    out = discretize(rhs, x, u, dt, "rk4")
    assert isinstance(out, ca.MX)
    value = _dm(ca.Function("d", [x, u, dt], [out])(np.ones(6), [0, 0, 11.0], 0.1))
    ref = _dm(discretize(rhs, ca.DM.ones(6), ca.DM([0, 0, 11.0]), 0.1, "rk4"))
    np.testing.assert_allclose(value, ref, atol=1e-14)


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), float("inf"), "fast", None])
def test_discretize_rejects_bad_dt(dt):
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    with pytest.raises(ValueError, match="dt"):
        discretize(lambda a, b: point_mass_rhs(a, b, PARAMS), x, u, dt, "euler")


def test_discretize_rejects_unknown_method():
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    with pytest.raises(ValueError, match="euler.*rk4"):
        discretize(lambda a, b: point_mass_rhs(a, b, PARAMS), x, u, 0.1, "rk45")


def test_shape_errors():
    with pytest.raises(ValueError, match="x must have 6"):
        point_mass_rhs(ca.SX.sym("x", 5), ca.SX.sym("u", 3), PARAMS)
    with pytest.raises(ValueError, match="torque must have 3"):
        rigid_body_rhs(ca.SX.sym("x", 12), 1.0, [0.0, 0.0], PARAMS)


def test_function_signatures():
    pm = point_mass_function(PARAMS)
    assert pm.name() == "point_mass" and pm.name_in() == ["x", "u"] and pm.name_out() == ["xdot"]
    rb = rigid_body_function(PARAMS)
    assert rb.name() == "rigid_body"
    assert rb.name_in() == ["x", "thrust", "torque", "f_ext"]
    assert [rb.size1_in(i) for i in range(4)] == [12, 1, 3, 3]
    assert rb.size_out(0) == (12, 1)
