"""Tests for quadmpc.quadrotor.plants: compiled inner loop + plant over one outer period.

Each plant kernel is compiled once per module (module-scoped fixtures); the
on-disk kernel cache makes later sessions a load.
"""

import subprocess
import sys

import numpy as np
import pytest

from quadmpc.quadrotor.disturbances import Disturbance, GustEvent, gust_preset
from quadmpc.quadrotor.inner import PidGains, decouple, recompose
from quadmpc.quadrotor.model import rigid_body_function
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants import (
    DisturbanceInputs,
    Plant,
    PlantStepper,
    PointMassPlant,
    RigidBodyPlant,
    disturbance_inputs,
)

PARAMS = VehicleParams()
HOVER = np.array([0.0, 0.0, PARAMS.hover_force])
STRONG = np.array([2.0, 0.1, 1.0])  # the paper's strong gust d_s, m/s²


@pytest.fixture(scope="module")
def rigid() -> PlantStepper:
    return RigidBodyPlant().compile()


@pytest.fixture(scope="module")
def rigid_saturating() -> PlantStepper:
    # Exercises the clamps and the derivative on error.
    gains = PidGains(integral_limit=(2e-4, 2e-4, 2e-4), torque_limit=(0.4, 0.3, 0.5), derivative="error")
    return RigidBodyPlant(params=PARAMS.scaled(1.2, 0.9), gains=gains).compile()


@pytest.fixture(scope="module")
def rigid_1ms() -> PlantStepper:
    # Outer period = inner step: one native call per ms, to sample responses.
    return RigidBodyPlant(outer_dt=1e-3).compile()


@pytest.fixture(scope="module")
def point_mass() -> PlantStepper:
    return PointMassPlant().compile()


# ------------------------------------------------------------------ reference
def _wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


def _reference_period(plant: RigidBodyPlant, x, inner, u, yaw_d, dist, counts=None):
    """Plain-Python inner loop: numpy PID + decoupling, RK4 on the CasADi rigid_body_function.

    ``counts`` (a dict), if given, receives how many inner steps hit the
    torque and the integral clamps.
    """
    p, g, h, n = plant.params, plant.gains, plant.inner_dt, plant.n_inner
    rb = rigid_body_function(p)
    kp, ki, kd = (np.array(v) for v in (g.kp, g.ki, g.kd))
    lim = np.array(g.integral_limit)
    f, phi_d, theta_d = decouple(u, yaw_d, p)
    f = float(f)
    att_d = np.array([float(phi_d), float(theta_d), yaw_d])
    x = np.array(x, dtype=float)
    z = np.array(inner[:3], dtype=float)
    prev = np.array(inner[3:6], dtype=float)
    tau_sum = np.zeros(3)
    f_sum = np.zeros(3)
    for j in range(n):
        e = _wrap(att_d - x[6:9])
        if g.derivative == "measurement":
            edot = -x[9:12]
        else:
            rate_d = _wrap(att_d - prev) / h if j == 0 else np.zeros(3)
            edot = rate_d - x[9:12]
        tau = kp * e + ki * z + kd * edot
        if g.torque_limit is not None:
            tmax = np.array(g.torque_limit)
            if counts is not None:
                counts["torque"] = counts.get("torque", 0) + int(np.any(np.abs(tau) > tmax))
            tau = np.clip(tau, -tmax, tmax)
        if counts is not None:
            counts["integral"] = counts.get("integral", 0) + int(np.any(np.abs(z + e * h) > lim))
        z = np.clip(z + e * h, -lim, lim)

        def force(xx, j=j):
            return dist.f_const[j] + dist.drag[j] * (dist.wind[j] - xx[3:6])

        def rhs(xx, tau=tau):
            return np.asarray(rb(xx, f, tau, force(xx)), dtype=float).ravel()

        k1 = rhs(x)
        x2 = x + h / 2 * k1
        k2 = rhs(x2)
        x3 = x + h / 2 * k2
        k3 = rhs(x3)
        x4 = x + h * k3
        k4 = rhs(x4)
        f_sum += (force(x) + 2 * force(x2) + 2 * force(x3) + force(x4)) / 6
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        tau_sum += tau
    return x, np.concatenate([z, att_d]), f, tau_sum / n, att_d, f_sum / n


def _mixed_disturbance(n, mass):
    """A constant force on steps 10–49 and a drag gust on steps 30–69 (overlapping)."""
    f_const = np.zeros((n, 3))
    f_const[10:50] = mass * np.array([0.2, 0.1, 0.3])
    wind = np.zeros((n, 3))
    wind[30:70] = [2.0, -1.0, 0.5]
    drag = np.zeros(n)
    drag[30:70] = 0.5
    return DisturbanceInputs(f_const=f_const, wind=wind, drag=drag)


CASES = [
    # (x, inner, u, yaw_d): a tilted, spinning state; then yaw near ±π (wrapping)
    (
        [0.1, -0.2, 0.5, 0.3, -0.1, 0.2, 0.05, -0.08, 0.3, 0.4, -0.2, 0.1],
        [1e-3, -2e-3, 5e-4, 0.02, -0.03, 0.25],
        [1.5, -0.8, 11.5],
        0.4,
    ),
    (
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -0.1, 0.1, -3.1, 0.0, 0.0, -0.5],
        [0.0, 0.0, 0.0, -0.1, 0.1, -3.1],
        [-2.0, 1.0, 10.0],
        3.1,
    ),
]


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("which", ["rigid", "rigid_saturating"])
def test_rigid_kernel_equals_python_reference(request, which, case):
    """One compiled outer period (100 inner steps) equals the plain-Python RK4 reference; tolerance 1e-9 (abs + rel)."""
    stepper = request.getfixturevalue(which)
    x, inner, u, yaw = CASES[case]
    dist = _mixed_disturbance(stepper.n_inner, stepper.plant.params.mass)
    got = stepper.advance(x, inner, u, yaw, dist)
    ref_x, ref_inner, ref_f, ref_tau, ref_att, ref_fext = _reference_period(stepper.plant, x, inner, u, yaw, dist)
    np.testing.assert_allclose(got.x, ref_x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got.inner, ref_inner, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got.thrust, ref_f, rtol=1e-12)
    np.testing.assert_allclose(got.torque, ref_tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got.euler_d, ref_att, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got.f_ext, ref_fext, rtol=1e-9, atol=1e-9)
    assert got.max_abs_pitch >= abs(got.x[7]) and np.isfinite(got.max_abs_pitch)
    # Without disturbance the buffers are reset (a previous call wrote them).
    clean = stepper.advance(x, inner, u, yaw, None)
    ref_clean = _reference_period(stepper.plant, x, inner, u, yaw, DisturbanceInputs(
        np.zeros((stepper.n_inner, 3)), np.zeros((stepper.n_inner, 3)), np.zeros(stepper.n_inner)))
    np.testing.assert_allclose(clean.x, ref_clean[0], rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(clean.f_ext, np.zeros(3))


@pytest.mark.parametrize("case", range(len(CASES)))
def test_saturation_is_active_in_the_saturating_case(rigid_saturating, case):
    """Sanity of the previous test: the torque clamp (0.4, 0.3, 0.5) N·m and the integral clamp bind on some inner steps."""
    x, inner, u, yaw = CASES[case]
    got = rigid_saturating.advance(x, inner, u, yaw)
    assert np.all(np.abs(got.torque) <= np.array([0.4, 0.3, 0.5]) + 1e-15)
    counts = {}
    _reference_period(rigid_saturating.plant, x, inner, u, yaw,
                      _mixed_disturbance(rigid_saturating.n_inner, 1.0), counts)
    assert counts["torque"] > 0 and counts["integral"] > 0, counts


def test_hover_is_held(rigid):
    """At hover (u = m g e3, level, at rest) the state stays put over 1 s (10 periods); tolerance 1e-9."""
    x0 = rigid.initial_state([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    x, inner = x0.copy(), rigid.initial_inner_state(x0)
    for _ in range(10):
        r = rigid.advance(x, inner, HOVER, 0.0)
        x, inner = r.x, r.inner
        assert r.thrust == pytest.approx(PARAMS.hover_force, rel=1e-15)
    np.testing.assert_allclose(x, x0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(inner, 0.0, atol=1e-12)


def test_roll_step_response(rigid_1ms):
    """A 0.1 rad roll command: 10–90 % rise < 30 ms, settles within 5 % in < 0.1 s (design: ~25 ms, ~35 ms), overshoot < 5 %."""
    step = 0.1
    # Any thrust works; the attitude loop does not depend on it.
    u = recompose(PARAMS.hover_force / np.cos(step), step, 0.0, 0.0)
    x = rigid_1ms.initial_state(np.zeros(6))
    inner = rigid_1ms.initial_inner_state(x)
    phi = []
    for _ in range(300):  # 0.3 s at 1 ms
        r = rigid_1ms.advance(x, inner, u, 0.0)
        x, inner = r.x, r.inner
        np.testing.assert_allclose(r.euler_d, [step, 0.0, 0.0], atol=1e-15)
        phi.append(x[6])
    t = 1e-3 * np.arange(1, 301)
    phi = np.array(phi)
    rise = t[np.argmax(phi >= 0.9 * step)] - t[np.argmax(phi >= 0.1 * step)]
    outside = np.nonzero(np.abs(phi - step) > 0.05 * step)[0]
    settling = t[outside[-1]] if outside.size else 0.0
    assert rise < 0.030, rise
    assert settling < 0.1, settling
    assert phi.max() < 1.05 * step
    # Pitch and yaw stay at zero (decoupled axes at θ = 0); tolerance 1e-9 rad.
    assert abs(x[7]) < 1e-9 and abs(x[8]) < 1e-9


@pytest.fixture(scope="module")
def rigid_1ms_error() -> PlantStepper:
    return RigidBodyPlant(outer_dt=1e-3, gains=PidGains(derivative="error")).compile()


def test_derivative_modes(rigid_1ms, rigid_1ms_error):
    """First inner step after a roll command Δφ_d = 0.05 rad from rest: τ_φ = K_P Δφ_d (measurement) and
    K_P Δφ_d + K_D Δφ_d / h (error, the derivative kick); no kick on the next step. Tolerance 1e-12 relative."""
    g = PidGains()
    u = recompose(PARAMS.hover_force, 0.05, 0.0, 0.0)
    x0 = np.zeros(12)
    meas = rigid_1ms.advance(x0, np.zeros(6), u, 0.0)
    err = rigid_1ms_error.advance(x0, np.zeros(6), u, 0.0)
    assert meas.torque[0] == pytest.approx(g.kp[0] * 0.05, rel=1e-12)
    assert err.torque[0] == pytest.approx(g.kp[0] * 0.05 + g.kd[0] * 0.05 / 1e-3, rel=1e-12)
    # Second step from the same state and inner state [∫e, Θ_d,prev = Θ_d]: identical laws.
    inner = meas.inner
    a = rigid_1ms.advance(meas.x, inner, u, 0.0)
    b = rigid_1ms_error.advance(meas.x, inner, u, 0.0)
    np.testing.assert_allclose(a.torque, b.torque, rtol=1e-12)


def test_state_is_held_near_the_singularity(rigid):
    """With |θ| >= hold_pitch (1.5 rad) the kernel holds the state (finite, unchanged)."""
    x = np.zeros(12)
    x[7] = 1.55
    x[10] = 2.0
    r = rigid.advance(x, np.zeros(6), [10.0, 0.0, 0.0], 0.0)
    np.testing.assert_array_equal(r.x, x)
    assert r.max_abs_pitch == pytest.approx(1.55)
    assert np.all(np.isfinite(r.torque))


# ----------------------------------------------------------------- point mass
def test_point_mass_is_exact_for_constant_input(point_mass):
    """Point mass, constant u, no drag: x⁺ equals the exact ZOH solution; tolerance 1e-12."""
    x = np.array([0.1, -0.2, 0.3, 0.5, -0.4, 0.2])
    u = np.array([1.0, -2.0, 12.0])
    r = point_mass.advance(x, None, u)
    a = u / PARAMS.mass - np.array([0.0, 0.0, PARAMS.gravity])
    T = 0.1
    np.testing.assert_allclose(r.x[:3], x[:3] + x[3:] * T + 0.5 * a * T**2, atol=1e-12)
    np.testing.assert_allclose(r.x[3:], x[3:] + a * T, atol=1e-12)
    assert r.thrust == pytest.approx(np.linalg.norm(u), rel=1e-15)
    assert r.inner.shape == (0,) and r.max_abs_pitch == 0.0


@pytest.mark.parametrize("start", [0.1, 0.1005])
def test_gust_impulse_on_point_mass_at_hover(point_mass, start):
    """Strong gust d_s for 0.2 s at hover: Δv = 0.2 d_s (m/s) and Δp = 0.2 d_s (T_end − gust midpoint); tolerance 1e-12.

    A gust on inner-step boundaries (start 0.1 s) is exact in position too;
    one starting mid-step (0.1005 s) still gets the exact impulse (Δv), and
    its position is off by at most |d| h²/2 per switch.
    """
    dist = Disturbance(gusts=(GustEvent(start=start, duration=0.2, vector=tuple(STRONG)),))
    x = np.array([0.0, 0.0, 0.4, 0.0, 0.0, 0.0])
    f_ext_sum = np.zeros(3)
    for k in range(4):  # 0.4 s
        r = point_mass.advance(x, None, HOVER, 0.0, point_mass.disturbance_inputs(dist, 0.1 * k))
        x = r.x
        f_ext_sum += r.f_ext * 0.1
    np.testing.assert_allclose(x[3:], 0.2 * STRONG, rtol=0, atol=1e-12)
    mid = start + 0.1
    pos_tol = 1e-12 if start == 0.1 else 2 * np.linalg.norm(STRONG) * 1e-6 / 2
    np.testing.assert_allclose(x[:3], [0.0, 0.0, 0.4] + 0.2 * STRONG * (0.4 - mid), rtol=0, atol=pos_tol)
    # Mean external force × period summed = the impulse m d_s × 0.2 (N·s).
    np.testing.assert_allclose(f_ext_sum, PARAMS.mass * 0.2 * STRONG, atol=1e-12)


def test_drag_gust_on_point_mass(point_mass):
    """Drag mode: F = k_d (w − v) during a 0.2 s gust from rest, v(t) = w (1 − exp(−k_d t/m)) exactly; RK4 at 1 ms, tolerance 1e-10."""
    w = np.array([2.0, 0.1, 1.0])
    dist = gust_preset("strong", times=(0.0,), duration=0.2, mode="drag", drag_coefficient=0.5)
    x = np.zeros(6)
    for k in range(2):
        x = point_mass.advance(x, None, HOVER, 0.0, point_mass.disturbance_inputs(dist, 0.1 * k)).x
    expected_v = w * (1 - np.exp(-0.5 * 0.2 / PARAMS.mass))
    np.testing.assert_allclose(x[3:], expected_v, rtol=0, atol=1e-10)
    # After the gust the force is zero again (not −k_d v): velocity constant.
    v_end = x[3:].copy()
    x = point_mass.advance(x, None, HOVER, 0.0, point_mass.disturbance_inputs(dist, 0.2)).x
    np.testing.assert_allclose(x[3:], v_end, atol=1e-15)


# ------------------------------------------------------------ schedule inputs
def test_disturbance_inputs_schedule():
    """Acceleration mode on aligned steps: f_const = m d on exactly the 200 active steps; drag mode: k_d where active."""
    dist = gust_preset("strong", times=(10.0,))
    h, n = 1e-3, 100
    total = 0
    for k in range(98, 104):
        d = disturbance_inputs(dist, 0.1 * k, n, h, 2.0)
        if d is None:
            continue
        active = np.any(np.abs(d.f_const) > 1e-6, axis=1)
        total += int(active.sum())
        np.testing.assert_allclose(d.f_const[active], np.tile(2.0 * STRONG, (active.sum(), 1)), rtol=1e-9)
        np.testing.assert_allclose(d.f_const[~active], 0.0, atol=1e-9)
        assert not d.drag.any() and not d.wind.any()
    assert total == 200
    assert disturbance_inputs(dist, 5.0, n, h, 2.0) is None
    assert disturbance_inputs(None, 10.0, n, h, 2.0) is None
    drag = gust_preset("small", times=(10.0,), mode="drag", drag_coefficient=0.7)
    d = disturbance_inputs(drag, 10.15, n, h, 2.0)
    np.testing.assert_array_equal(d.drag[:50], 0.7)
    np.testing.assert_array_equal(d.drag[50:], 0.0)
    np.testing.assert_allclose(d.wind[:50], np.tile([0.2, 0.1, 0.3], (50, 1)))
    with pytest.raises(ValueError, match="wind"):
        DisturbanceInputs(f_const=np.zeros((3, 3)), wind=np.zeros((2, 3)), drag=np.zeros(3))
    with pytest.raises(ValueError, match="drag"):
        DisturbanceInputs(f_const=np.zeros((3, 3)), wind=np.zeros((3, 3)), drag=-np.ones(3))


def test_plant_settings_validation():
    """Out-of-range settings raise ValueError naming the field."""
    with pytest.raises(ValueError, match="inner_dt"):
        RigidBodyPlant(inner_dt=0.003)  # 0.1/0.003 is not an integer
    with pytest.raises(ValueError, match="inner_dt"):
        PointMassPlant(inner_dt=0.2)
    with pytest.raises(ValueError, match="outer_dt"):
        RigidBodyPlant(outer_dt=-0.1)
    with pytest.raises(ValueError, match="hold_pitch"):
        RigidBodyPlant(hold_pitch=1.6)
    with pytest.raises(ValueError, match="gains"):
        RigidBodyPlant(gains=None)
    with pytest.raises(ValueError, match="params"):
        PointMassPlant(params="heavy")
    with pytest.raises(ValueError, match="x0"):
        PointMassPlant().initial_state(np.r_[np.zeros(6), 0.1, np.zeros(5)])
    with pytest.raises(ValueError, match="x0"):
        RigidBodyPlant().initial_state(np.zeros(5))
    plant = RigidBodyPlant(inner_dt=0.002, outer_dt=0.05)
    assert plant.n_inner == 25
    assert plant.to_dict()["gains"]["derivative"] == "measurement"
    assert PointMassPlant().to_dict()["n_inner"] == 100


def test_mass_mismatch_uses_the_plant_mass(point_mass):
    """A 20 % heavier point mass under the nominal hover force sinks at g (1 − 1/1.2); tolerance 1e-12."""
    heavy = PointMassPlant(params=PARAMS.scaled(1.2)).compile()
    r = heavy.advance(np.zeros(6), None, HOVER)
    np.testing.assert_allclose(r.x[5], -PARAMS.gravity * (1 - 1 / 1.2) * 0.1, atol=1e-12)


def test_every_plant_is_a_plant_and_compiles_to_the_one_stepper(rigid, point_mass):
    """The Plant contract: both plants implement it, compile to a PlantStepper; neither has run statistics or a
    wind to play (the rotorpy plant's side is in tests/test_rotorpy.py)."""
    for stepper in (rigid, point_mass):
        assert isinstance(stepper, PlantStepper) and isinstance(stepper.plant, Plant)
        assert stepper.run_info() is None
        with pytest.raises(ValueError, match="no wind input"):
            stepper.play_wind(np.zeros((10, 3)))
    assert rigid.plant.hold_pitch == 1.5 and point_mass.plant.hold_pitch == np.inf
    with pytest.raises(TypeError):
        Plant()  # abstract: a plant states its kernel, layout, states and description


@pytest.mark.parametrize("value", ["0.1", True, b"0.1", [0.1], None, float("nan")])
def test_plant_periods_follow_the_one_number_rule(value):
    """Bools, strings and sequences are never numbers (before the shared specs a string period was parsed)."""
    for cls in (RigidBodyPlant, PointMassPlant):
        with pytest.raises(ValueError, match=f"{cls.__name__}.outer_dt"):
            cls(outer_dt=value)
        with pytest.raises(ValueError, match=f"{cls.__name__}.inner_dt"):
            cls(inner_dt=value)


def test_plant_fields_accept_numpy_scalars_as_numbers():
    plant = RigidBodyPlant(outer_dt=np.float64(0.05), inner_dt=np.float64(0.001), hold_pitch=np.float32(1.2))
    assert type(plant.outer_dt) is float and plant.outer_dt == 0.05 and plant.n_inner == 50
    assert PointMassPlant(outer_dt=np.int64(1)).n_inner == 1000


def test_disturbance_inputs_take_real_numbers_only():
    good = np.zeros((2, 3))
    for field, bad in (("f_const", np.ones((2, 3), dtype=bool)), ("wind", [["1", "2", "3"]] * 2),
                       ("drag", [True, False])):
        kwargs = {"f_const": good, "wind": good, "drag": np.zeros(2), field: bad}
        with pytest.raises(ValueError, match=f"DisturbanceInputs.{field}"):
            DisturbanceInputs(**kwargs)
    assert DisturbanceInputs(f_const=[[1, 2, 3]], wind=[[0, 0, 0]], drag=[0]).f_const.dtype == float



def test_the_plants_package_loads_neither_rotorpy_nor_the_solvers():
    """plants sits below the rotorpy plant (which builds on it) and below the solvers: importing it loads
    neither (the factory of every plant by name is quadmpc.quadrotor.plant_factory, one level up)."""
    code = ("import sys, quadmpc.quadrotor.plants; "
            "print([m for m in sys.modules if m.startswith(('quadmpc.quadrotor.rotorpy', 'quadmpc.quadrotor.solvers'))])")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.strip() == "[]"
