"""Tests for quadmpc.quadrotor.inner: force decoupling and attitude PID gains (paper Remark 2)."""

import casadi as ca
import numpy as np
import pytest

from quadmpc.quadrotor.inner import (
    PidGains,
    decouple,
    decouple_casadi,
    recompose,
    wrap_angle,
)
from quadmpc.quadrotor.model import rotation_matrix
from quadmpc.quadrotor.params import VehicleParams

PARAMS = VehicleParams()


def _random_forces(rng, n):
    # Forces of a few N in every direction, including U_a3 <= 0 (the
    # two-argument arctan keeps the inversion exact there too).
    return rng.normal(scale=5.0, size=(n, 3)) + np.array([0.0, 0.0, 4.0])


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, 3.1])
def test_recompose_inverts_decouple(yaw):
    """recompose(decouple(u, ψ)) == u for 200 random forces; reference u itself, tolerance 1e-12 N."""
    rng = np.random.default_rng(1)
    u = _random_forces(rng, 200)
    thrust, phi, theta = decouple(u, yaw, PARAMS)
    np.testing.assert_allclose(recompose(thrust, phi, theta, yaw), u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(thrust, np.linalg.norm(u, axis=1), rtol=1e-15)
    assert np.all(np.abs(phi) <= np.pi / 2)


def test_decouple_matches_spec_formula_and_rotation_matrix():
    """For U_a3 > 0, θ_d equals the paper's arctan((U1 cψ + U2 sψ)/U3) and R(Θ_d) e3 f (model.rotation_matrix) equals u; tolerance 1e-13."""
    rng = np.random.default_rng(2)
    for _ in range(20):
        u = rng.uniform([-8, -8, 2], [8, 8, 22])
        psi = rng.uniform(-np.pi, np.pi)
        f, phi, theta = decouple(u, psi, PARAMS)
        a = u / PARAMS.mass
        spec_theta = np.arctan((a[0] * np.cos(psi) + a[1] * np.sin(psi)) / a[2])
        spec_phi = np.arcsin((a[0] * np.sin(psi) - a[1] * np.cos(psi)) / np.linalg.norm(a))
        assert abs(theta - spec_theta) < 1e-13 and abs(phi - spec_phi) < 1e-13
        r = np.asarray(rotation_matrix([phi, theta, psi]), dtype=float)
        np.testing.assert_allclose(r[:, 2] * f, u, atol=1e-13 * np.linalg.norm(u))


def test_decouple_casadi_equals_numpy():
    """The CasADi decoupling (compiled into the plant) equals the numpy one; tolerance 1e-14."""
    u = ca.SX.sym("u", 3)
    psi = ca.SX.sym("psi")
    fn = ca.Function("dec", [u, psi], list(decouple_casadi(u, psi, PARAMS)))
    rng = np.random.default_rng(3)
    for uu in list(_random_forces(rng, 30)) + [np.zeros(3), np.array([0.0, 0.0, -3.0])]:
        yaw = rng.uniform(-np.pi, np.pi)
        expected = decouple(uu, yaw, PARAMS)
        got = [float(v) for v in fn(uu, yaw)]
        np.testing.assert_allclose(got, [float(e) for e in expected], rtol=0, atol=1e-14)


def test_decouple_special_cases():
    """Hover force gives (mg, 0, 0) exactly; a zero force gives a level attitude; bad input raises."""
    f, phi, theta = decouple([0.0, 0.0, PARAMS.hover_force], 0.3, PARAMS)
    assert f == pytest.approx(PARAMS.hover_force, rel=1e-15) and phi == 0.0 and theta == 0.0
    f, phi, theta = decouple(np.zeros(3), 1.0, PARAMS)
    assert f == 0.0 and phi == 0.0 and theta == 0.0
    with pytest.raises(ValueError, match="u must have shape"):
        decouple([1.0, 2.0], 0.0, PARAMS)
    with pytest.raises(ValueError, match="params"):
        decouple([1.0, 2.0, 3.0], 0.0, None)


def test_wrap_angle():
    """wrap_angle maps to [−π, π]: 3π/2 → −π/2, −3π/2 → π/2; tolerance 1e-15."""
    np.testing.assert_allclose(wrap_angle([1.5 * np.pi, -1.5 * np.pi, 0.2]), [-np.pi / 2, np.pi / 2, 0.2], atol=1e-15)


def test_default_gains_are_the_documented_design():
    """PidGains() equals from_bandwidth(paper vehicle, ω=120, ζ=0.9, a=1); relative tolerance 1e-12."""
    design = PidGains.from_bandwidth(PARAMS, 120.0, 0.9, 1.0)
    default = PidGains()
    for name in ("kp", "ki", "kd"):
        np.testing.assert_allclose(getattr(default, name), getattr(design, name), rtol=1e-12)
    # The linearised closed loop I s³ + K_D s² + K_P s + K_I has its poles at
    # −1 and −ωζ ± jω√(1−ζ²): check for the roll axis, tolerance 1e-6.
    poles = np.sort_complex(np.roots([PARAMS.inertia[0], default.kd[0], default.kp[0], default.ki[0]]))
    expected = np.sort_complex(np.array([-1.0, -108 + 120j * np.sqrt(1 - 0.81), -108 - 120j * np.sqrt(1 - 0.81)]))
    np.testing.assert_allclose(poles, expected, atol=1e-6)


def test_pid_gains_validation():
    """Out-of-range fields raise ValueError naming the field."""
    with pytest.raises(ValueError, match="kp"):
        PidGains(kp=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="ki"):
        PidGains(ki=(1.0, 1.0))
    with pytest.raises(ValueError, match="kd"):
        PidGains(kd=(1.0, np.nan, 1.0))
    with pytest.raises(ValueError, match="integral_limit"):
        PidGains(integral_limit=(0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="derivative"):
        PidGains(derivative="setpoint")
    with pytest.raises(ValueError, match="torque_limit"):
        PidGains(torque_limit=(1.0, 1.0, -1.0))
    with pytest.raises(ValueError, match="bandwidth"):
        PidGains.from_bandwidth(PARAMS, bandwidth=0.0)
    g = PidGains(kp=[1, 2, 3], torque_limit=[1, 1, 1])
    assert g.kp == (1.0, 2.0, 3.0) and g.torque_limit == (1.0, 1.0, 1.0)
    hash(g)  # frozen and hashable
    assert g.to_dict()["torque_limit"] == [1.0, 1.0, 1.0]
