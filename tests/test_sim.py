"""Tests for quadmpc.quadrotor.sim: the closed loop, stop statuses and result contents."""

import time

import numpy as np
import pytest

from quadmpc.quadrotor.controller import Controller
from quadmpc.quadrotor.disturbances import gust_preset
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants import PlantStepper, PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.references import Hover, Lissajous
from quadmpc.quadrotor.results import ExitStatus, SimResult
from quadmpc.quadrotor.sim import ATTITUDE_LIMIT, simulate

PARAMS = VehicleParams()
U_MIN = np.array([-8.0, -8.0, 2.0])
U_MAX = np.array([8.0, 8.0, 22.0])


# ------------------------------------------------------------------ controllers
class PdController(Controller):
    """u = m (a_r + g e3) − K_p e_p − K_d e_v, clipped to the box (a test controller).

    Gains place the continuous closed-loop poles of ``m ë = −K_p e − K_d ė``
    at ``ω = 2 rad/s``, ``ζ = 0.9``: slow enough for a 0.1 s zero-order hold.
    """

    name = "pd"

    def __init__(self, reference, params=PARAMS, dt=0.1, omega=2.0, zeta=0.9):
        super().__init__()
        self._reference = reference
        self._params = params
        self._dt = dt
        self._kp = params.mass * omega**2
        self._kd = params.mass * 2.0 * zeta * omega

    @property
    def dt(self):
        return self._dt

    @property
    def u_min(self):
        return U_MIN

    @property
    def u_max(self):
        return U_MAX

    def reset(self, t0, x0):
        self._records.clear()

    def step(self, t, x):
        start = time.perf_counter_ns()
        ref = self._reference.evaluate(t)
        u = self._params.mass * (ref.a + np.array([0.0, 0.0, self._params.gravity]))
        u = np.clip(u - self._kp * (x[:3] - ref.p) - self._kd * (x[3:] - ref.v), U_MIN, U_MAX)
        elapsed = time.perf_counter_ns() - start
        self._records.append(t, np.nan, 0, 0, 0, elapsed, elapsed)
        return u

    def describe(self):
        return {"controller": self.name, "kp": self._kp, "kd": self._kd}


class ScriptedController(Controller):
    """Returns ``force(t)``; raises ``error`` once t >= ``fail_at``."""

    name = "scripted"

    def __init__(self, force, fail_at=np.inf, error=None, dt=0.1):
        super().__init__()
        error = RuntimeError("solver exploded") if error is None else error
        self._force, self._fail_at, self._error, self._dt = force, fail_at, error, dt
        self.reset_calls = []

    dt = property(lambda self: self._dt)
    u_min = property(lambda self: U_MIN)
    u_max = property(lambda self: U_MAX)

    def reset(self, t0, x0):
        self.reset_calls.append((t0, np.array(x0)))
        self._records.clear()

    def step(self, t, x):
        if t >= self._fail_at - 1e-9:
            raise self._error
        self._records.append(t, np.nan, 0, 0, 0, 1, 1)
        return np.asarray(self._force(t), dtype=float)


def hover_force(t):
    return np.array([0.0, 0.0, PARAMS.hover_force])


@pytest.fixture(scope="module")
def rigid() -> PlantStepper:
    return RigidBodyPlant().compile()


@pytest.fixture(scope="module")
def point_mass() -> PlantStepper:
    return PointMassPlant().compile()


def assert_all_finite(res: SimResult):
    for name in ("t", "x", "u", "thrust", "torque", "ref_p", "ref_v", "ref_a", "ref_yaw", "euler_d", "f_ext"):
        assert np.all(np.isfinite(getattr(res, name))), name


# ------------------------------------------------------------------ closed loop
@pytest.mark.parametrize("which", ["rigid", "point_mass"])
def test_pd_tracks_lissajous(request, which):
    """PD on the lissajous for 10 s: OK, bounded (max error <= initial 0.403 m), RMSE after 5 s < 3 mm
    (measured ≈ 0.6 mm on both plants), one update per period, no bound violation."""
    plant = request.getfixturevalue(which)
    ref = Lissajous()
    res = simulate(PdController(ref), ref, plant, duration=10.0)
    assert res.status is ExitStatus.OK, res.message
    assert len(res) == 100 and len(res.records) == 100
    np.testing.assert_allclose(res.t, 0.1 * np.arange(100), atol=1e-12)
    m = res.metrics()
    initial_error = np.linalg.norm(np.array([0.1, 0.01, 0.01]) - np.array([0.0, 0.0, 0.4]))
    assert m["max_error_m"] <= initial_error + 1e-9
    assert m["rmse_after_5s_m"] < 3e-3, m["rmse_after_5s_m"]
    assert m["bound_violations"] == 0
    assert_all_finite(res)
    assert res.info["controller"] == "pd" and res.info["plant_name"] == plant.name
    assert res.info["trajectory"] == ref.key() and res.info["dt"] == 0.1 and res.info["duration"] == 10.0
    assert res.info["mass"] == PARAMS.mass and res.info["disturbance"] is None
    assert len(res.info["final_state"]) == plant.state_size
    np.testing.assert_array_equal(res.u_min, U_MIN)
    assert res.sim_wall_s > 0.0
    if which == "rigid":
        # The inner loop follows: attitude error small, thrust ≈ ‖u‖ (tolerance 1e-12 relative).
        np.testing.assert_allclose(res.thrust, np.linalg.norm(res.u, axis=1), rtol=1e-12)
        assert np.max(np.abs(res.attitude_error[50:])) < 0.05
    else:
        assert not np.any(res.x[:, 6:])


def test_point_mass_rows_follow_the_exact_discretisation(point_mass):
    """Row alignment: on the point mass x_{k+1} = x_k + ZOH solution under u_k exactly; tolerance 1e-12."""
    ref = Lissajous()
    res = simulate(PdController(ref), ref, point_mass, duration=2.0)
    T = 0.1
    a = res.u / PARAMS.mass - np.array([0.0, 0.0, PARAMS.gravity])
    p, v = res.p, res.v
    np.testing.assert_allclose(p[1:], p[:-1] + v[:-1] * T + 0.5 * a[:-1] * T**2, atol=1e-12)
    np.testing.assert_allclose(v[1:], v[:-1] + a[:-1] * T, atol=1e-12)
    np.testing.assert_allclose(res.x[0, :6], [0.1, 0.01, 0.01, 0, 0, 0])


def test_gust_in_closed_loop(point_mass):
    """Strong gusts (acceleration mode) at 1, 2 s: f_ext rows = m d_s on the two gust periods each, info carries the gusts."""
    dist = gust_preset("strong", times=(1.0, 2.0))
    res = simulate(ScriptedController(hover_force), Hover(), point_mass, duration=3.0, disturbance=dist,
                   x0=[0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    active = np.isin(np.round(res.t, 9), [1.0, 1.1, 2.0, 2.1])
    np.testing.assert_allclose(res.f_ext[active], np.tile(PARAMS.mass * np.array([2.0, 0.1, 1.0]), (4, 1)), atol=1e-12)
    np.testing.assert_array_equal(res.f_ext[~active], 0.0)
    # Two gusts of 0.2 s: Δv = 0.4 d_s (tolerance 1e-12).
    np.testing.assert_allclose(res.v[-1], 0.4 * np.array([2.0, 0.1, 1.0]), atol=1e-12)
    assert [g["start"] for g in res.info["disturbance"]["gusts"]] == [1.0, 2.0]
    assert res.metrics()["gust_start_s"] == [1.0, 2.0]


# ------------------------------------------------------------------ stop statuses
def test_divergent_run_stops(point_mass):
    """A constant sideways force (8 N) diverges: DIVERGED, the terminal row exceeds 5 m, no NaN anywhere."""
    ctrl = ScriptedController(lambda t: np.array([8.0, 0.0, PARAMS.hover_force]))
    res = simulate(ctrl, Hover(), point_mass, duration=30.0)
    assert res.status is ExitStatus.DIVERGED
    assert "divergence_limit" in res.message
    err = np.linalg.norm(res.position_error, axis=1)
    assert err[-1] > 5.0 and np.all(err[:-1] <= 5.0)
    assert len(res.records) == len(res) - 1  # the terminal row has no update
    np.testing.assert_array_equal(res.u[-1], res.u[-2])  # input repeated on the terminal row
    assert_all_finite(res)
    assert res.info["final_state"] is None


def test_attitude_singular_run_stops(rigid):
    """A horizontal force asks θ_d = π/2: the pitch passes 1.45 rad, ATTITUDE_SINGULAR, finite series."""
    ctrl = ScriptedController(lambda t: np.array([10.0, 0.0, 0.0]))
    res = simulate(ctrl, Hover(), rigid, duration=5.0)
    assert res.status is ExitStatus.ATTITUDE_SINGULAR, res.message
    assert abs(res.x[-1, 7]) > ATTITUDE_LIMIT
    assert len(res) <= 3  # the PID reaches π/2 within a few tens of ms
    assert_all_finite(res)


def test_controller_error(point_mass):
    """A controller raising at t = 0.5 s: CONTROLLER_ERROR with its message; rows 0..4 plus the terminal state."""
    ctrl = ScriptedController(hover_force, fail_at=0.5)
    res = simulate(ctrl, Hover(), point_mass, duration=2.0)
    assert res.status is ExitStatus.CONTROLLER_ERROR
    assert "RuntimeError" in res.message and "solver exploded" in res.message
    assert len(res) == 6 and len(res.records) == 5
    np.testing.assert_allclose(res.t[-1], 0.5)
    assert_all_finite(res)
    # Failure at the very first update: no input was ever applied, no row.
    res0 = simulate(ScriptedController(hover_force, fail_at=0.0), Hover(), point_mass, duration=1.0)
    assert res0.status is ExitStatus.CONTROLLER_ERROR and len(res0) == 0
    # A non-finite or misshaped input is a controller error too.
    bad = simulate(ScriptedController(lambda t: np.array([np.nan, 0.0, 1.0])), Hover(), point_mass, duration=1.0)
    assert bad.status is ExitStatus.CONTROLLER_ERROR and "finite" in bad.message
    short = simulate(ScriptedController(lambda t: np.zeros(2)), Hover(), point_mass, duration=1.0)
    assert short.status is ExitStatus.CONTROLLER_ERROR


def test_controller_reset_error(point_mass):
    """A controller whose reset raises: CONTROLLER_ERROR naming reset, no rows, no step called."""

    class BadReset(ScriptedController):
        def reset(self, t0, x0):
            raise ValueError("Newton did not converge")

    res = simulate(BadReset(hover_force), Hover(), point_mass, duration=1.0)
    assert res.status is ExitStatus.CONTROLLER_ERROR and len(res) == 0
    assert "reset" in res.message and "Newton did not converge" in res.message


def test_non_finite_state(point_mass, rigid):
    """A force of 1.7e308 N overflows the state: NON_FINITE_STATE, series truncated at the last finite row.

    The overflowing period (from t = 0.5 s) has an infinite mean thrust, so its
    row is dropped too: 5 rows (t = 0 … 0.4 s) remain.
    """
    for plant in (point_mass, rigid):
        ctrl = ScriptedController(lambda t: hover_force(t) if t < 0.45 else np.array([1.7e308, 0.0, 1.7e308]))
        res = simulate(ctrl, Hover(), plant, duration=2.0, divergence_limit=1e300)
        assert res.status is ExitStatus.NON_FINITE_STATE, (plant.name, res.status, res.message)
        assert len(res) == 5
        assert_all_finite(res)


def test_keyboard_interrupt_returns_partial_run(point_mass):
    """KeyboardInterrupt from the controller at t = 0.3 s: INTERRUPTED, the 3 completed rows kept."""
    ctrl = ScriptedController(hover_force, fail_at=0.3, error=KeyboardInterrupt())
    res = simulate(ctrl, Hover(), point_mass, duration=2.0)
    assert res.status is ExitStatus.INTERRUPTED and len(res) == 3


# ------------------------------------------------------------------ interface
def test_arguments_and_options(point_mass):
    """x0, t0, progress and info are honoured; the plant may be passed as settings (compiled on the fly)."""
    calls = []
    ctrl = ScriptedController(hover_force)
    res = simulate(ctrl, Hover(position=(0.0, 0.0, 1.0)), PointMassPlant(), duration=0.5, t0=2.0,
                   x0=np.r_[0.0, 0.0, 1.0, np.zeros(9)], progress=lambda k, K: calls.append((k, K)),
                   info={"run": "unit", "dt": 0.1})
    assert res.status is ExitStatus.OK
    assert calls == [(k, 5) for k in range(1, 6)]
    np.testing.assert_allclose(res.t, 2.0 + 0.1 * np.arange(5), atol=1e-12)
    np.testing.assert_allclose(ctrl.reset_calls[0][1], [0.0, 0.0, 1.0, 0, 0, 0])
    assert ctrl.reset_calls[0][0] == 2.0
    assert res.info["run"] == "unit" and res.info["t0"] == 2.0
    np.testing.assert_allclose(res.p, np.tile([0.0, 0.0, 1.0], (5, 1)), atol=1e-12)
    # Default x0 is the paper's (§4.1).
    res = simulate(ScriptedController(hover_force), Hover(), point_mass, duration=0.2)
    np.testing.assert_allclose(res.x[0, :6], [0.1, 0.01, 0.01, 0.0, 0.0, 0.0])


def test_validation(point_mass):
    """Invalid arguments raise ValueError naming the parameter."""
    ctrl = ScriptedController(hover_force)
    ref = Hover()
    for bad in (0.0, -1.0, np.nan, np.inf, "long"):
        with pytest.raises(ValueError, match="duration"):
            simulate(ctrl, ref, point_mass, duration=bad)
    with pytest.raises(ValueError, match="x0"):
        simulate(ctrl, ref, point_mass, x0=np.zeros(5))
    with pytest.raises(ValueError, match="x0"):
        simulate(ctrl, ref, point_mass, x0=[0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="x0"):
        simulate(ctrl, ref, point_mass, x0=np.r_[np.zeros(6), 0.2, np.zeros(5)])  # point mass has no attitude
    with pytest.raises(ValueError, match="outer_dt"):
        simulate(ScriptedController(hover_force, dt=0.05), ref, point_mass)
    with pytest.raises(ValueError, match="divergence_limit"):
        simulate(ctrl, ref, point_mass, divergence_limit=0.0)
    with pytest.raises(ValueError, match="t0"):
        simulate(ctrl, ref, point_mass, t0=np.nan)
    with pytest.raises(ValueError, match="reference"):
        simulate(ctrl, "lissajous", point_mass)
    with pytest.raises(ValueError, match="plant"):
        simulate(ctrl, ref, "rigid")
    with pytest.raises(ValueError, match="controller"):
        simulate(object(), ref, point_mass)
    with pytest.raises(ValueError, match="disturbance"):
        simulate(ctrl, ref, point_mass, disturbance="strong")
    with pytest.raises(ValueError, match="progress"):
        simulate(ctrl, ref, point_mass, progress=3)


def test_a_force_outside_the_box_is_constraint_violated(point_mass):
    """A controller that commands 0.5 N above u_max[2] = 22 N from t = 0.3 s: the run reaches its end with status
    CONSTRAINT_VIOLATED naming u_max[2] and the time; SimResult.violations holds the excess (0.5 N, to 1e-12,
    the float difference 22.5 − 22) and 0 for every other bound. Under the tolerance (1 N here) it is OK with the
    same violations; a forces-inside run is OK with all zeros."""
    over = lambda t: np.array([0.0, 0.0, 22.5 if t >= 0.3 - 1e-9 else PARAMS.hover_force])  # noqa: E731
    res = simulate(ScriptedController(over), Hover(), point_mass, duration=1.0)
    assert res.status is ExitStatus.CONSTRAINT_VIOLATED and len(res) == 10  # every update of the 1 s run
    assert "u_max[2]" in res.message and "t = 0.300 s" in res.message
    assert res.violations["u_max[2]"] == pytest.approx(0.5, abs=1e-12)
    assert all(v == 0.0 for k, v in res.violations.items() if k != "u_max[2]") and len(res.violations) == 6
    assert res.summary()["violations"]["u_max[2]"] == pytest.approx(0.5, abs=1e-12)
    loose = simulate(ScriptedController(over), Hover(), point_mass, duration=1.0, constraint_tolerance=1.0)
    assert loose.status is ExitStatus.OK and loose.violations == res.violations
    inside = simulate(ScriptedController(hover_force), Hover(), point_mass, duration=1.0)
    assert inside.status is ExitStatus.OK and all(v == 0.0 for v in inside.violations.values())
    with pytest.raises(ValueError, match="constraint_tolerance"):
        simulate(ScriptedController(hover_force), Hover(), point_mass, duration=1.0, constraint_tolerance=-1.0)
