"""Tests of quadmpc.experiments.faults: fault wrappers, scenario presets and scenario runs.

The closed-loop tests run every preset with ``improved`` at N = 5 for 12–13 s
(so the t = 10 s faults and the first gust happen), on the point mass where
the fault does not need the rigid body, and the inertia and sensor-NaN
scenarios on the rigid body.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.quadrotor.controller import FALLBACK_NONE, FALLBACK_NONFINITE, Controller
from quadmpc.quadrotor.controllers import ControllerConfig
from quadmpc.quadrotor.disturbances import Disturbance
from quadmpc.experiments.fault_wrappers import ActuatorSaturation, SensorFault
from quadmpc.experiments.names import FAULT_NAMES
from quadmpc.experiments.faults import (
    FaultScenario,
    SaturationSpec,
    SensorFaultSpec,
    fault_scenario,
    run_scenario,
)
from quadmpc.quadrotor.params import DEFAULT_X0
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.results import ExitStatus

DT = 0.1


class _Probe(Controller):
    """A stub controller that records what it sees and returns a scripted force."""

    name = "probe"

    def __init__(self, output=(0.0, 0.0, 11.0)):
        super().__init__()
        self.output = np.asarray(output, dtype=float)
        self.seen: list[np.ndarray] = []

    @property
    def dt(self):
        return DT

    @property
    def u_min(self):
        return np.array([-8.0, -8.0, 2.0])

    @property
    def u_max(self):
        return np.array([8.0, 8.0, 22.0])

    def reset(self, t0, x0):
        self.seen = []
        self._records.clear()

    def step(self, t, x):
        self.seen.append(np.array(x, dtype=float))
        self._records.append(t, math.nan, 0, FALLBACK_NONE, 0, 1, 1)
        return self.output.copy()


def _drive(ctrl: Controller, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Call ``step`` at t = k·Δt with measurement x = [k, 0, ...]; return (t, u)."""
    ctrl.reset(0.0, np.zeros(6))
    ts = np.arange(n) * DT
    us = np.array([ctrl.step(t, np.r_[float(k), np.zeros(5)]) for k, t in enumerate(ts)])
    return ts, us


# ------------------------------------------------------------------- wrappers
def test_sensor_nan_window_is_half_open_on_the_control_grid():
    # Reference: updates at t = k·0.1 s (k·Δt in floating point, so t = 10 is
    # 10.000000000000002 here); the fault covers k = 100..104 exactly.
    probe = _Probe()
    fault = SensorFault(probe, "nan", start=10.0, duration=0.5)
    _drive(fault, 110)
    nan_rows = [k for k, x in enumerate(probe.seen) if np.all(np.isnan(x))]
    assert nan_rows == list(range(100, 105))
    assert all(np.all(np.isfinite(x)) for k, x in enumerate(probe.seen) if k not in nan_rows)


def test_sensor_frozen_holds_last_measurement_before_the_fault():
    # Reference: the measurement at k = 99 (x[0] = 99) is held for k = 100..109.
    probe = _Probe()
    fault = SensorFault(probe, "frozen", start=10.0, duration=1.0)
    _drive(fault, 115)
    seen0 = np.array([x[0] for x in probe.seen])
    np.testing.assert_array_equal(seen0[100:110], 99.0)
    np.testing.assert_array_equal(seen0[:100], np.arange(100))
    np.testing.assert_array_equal(seen0[110:], np.arange(110, 115))


def test_actuator_saturation_clips_to_intersection_and_reports_box():
    # Reference: clip((9, -9, 30), box ∩ inner box) = (1.5, -1.5, 14); lower z
    # bound stays the inner 2 N (exact).
    probe = _Probe(output=(9.0, -9.0, 30.0))
    sat = ActuatorSaturation(probe, (-1.5, -1.5, -np.inf), (1.5, 1.5, 14.0))
    np.testing.assert_array_equal(sat.u_min, [-1.5, -1.5, 2.0])
    np.testing.assert_array_equal(sat.u_max, [1.5, 1.5, 14.0])
    _, us = _drive(sat, 3)
    np.testing.assert_array_equal(us, np.tile([1.5, -1.5, 14.0], (3, 1)))
    desc = sat.describe()
    assert desc["controller"] == "probe" and desc["faults"][0]["fault"] == "actuator_saturation"


def test_nan_guard_applies_clipped_hover_and_records_code_2():
    # Reference: a NaN inner output becomes clip([0, 0, m g]) = [0, 0, 10.9872]
    # and fallback code 2 is recorded for exactly those updates.
    probe = _Probe(output=(np.nan, 0.0, 11.0))
    fault = SensorFault(probe, "nan", start=100.0, duration=1.0, hover_force=1.12 * 9.81)
    _, us = _drive(fault, 4)
    np.testing.assert_allclose(us, np.tile([0.0, 0.0, 1.12 * 9.81], (4, 1)), rtol=0, atol=1e-12)
    assert fault.records().fallback.tolist() == [FALLBACK_NONFINITE] * 4
    assert fault.guard_count == 4
    # Nested wrappers: saturation outside, the guard result is clipped into its box.
    sat = ActuatorSaturation(SensorFault(_Probe(output=(np.inf, 0, 0)), "nan", 100.0, 1.0),
                             (-1.0, -1.0, 2.0), (1.0, 1.0, 9.0))
    _, us = _drive(sat, 2)
    assert np.all(np.isfinite(us)) and np.all(us <= sat.u_max) and np.all(us >= sat.u_min)
    assert len(sat.describe()["faults"]) == 2


def test_wrapper_validation_names_the_parameter():
    probe = _Probe()
    with pytest.raises(ValueError, match="kind"):
        SensorFault(probe, "stuck")
    with pytest.raises(ValueError, match="duration"):
        SensorFault(probe, "nan", 1.0, 0.0)
    with pytest.raises(ValueError, match="start"):
        SensorFault(probe, "nan", -1.0, 1.0)
    with pytest.raises(ValueError, match="does not intersect"):
        ActuatorSaturation(probe, (-1, -1, 30), (1, 1, 40))
    with pytest.raises(ValueError, match="u_max"):
        ActuatorSaturation(probe, (-1, -1, 2), (1, 1))
    with pytest.raises(ValueError, match="inner"):
        SensorFault(object(), "nan")


# -------------------------------------------------------------------- presets
def test_fault_scenario_validation_and_names():
    assert len(FAULT_NAMES) == 13 and len(set(FAULT_NAMES)) == 13
    with pytest.raises(ValueError, match="sensor-nan"):  # lists the valid names
        fault_scenario("broken")
    with pytest.raises(ValueError, match="seed"):
        fault_scenario("nominal", seed=-1)
    with pytest.raises(ValueError, match="duration"):
        fault_scenario("nominal", duration=0.0)
    with pytest.raises(ValueError, match="mass_scale"):
        FaultScenario(name="x", mass_scale=0.0)
    with pytest.raises(ValueError, match="x0"):
        FaultScenario(name="x", x0=(0.0, 0.0))
    with pytest.raises(ValueError, match="faults"):
        FaultScenario(name="x", faults=("nan",))
    with pytest.raises(ValueError, match="SensorFaultSpec.kind"):
        SensorFaultSpec(kind="zero")
    with pytest.raises(ValueError, match="SaturationSpec.u_min"):
        SaturationSpec((1, 1, 1), (0, 0, 0))
    for name in FAULT_NAMES:
        sc = fault_scenario(name, seed=3, duration=12.0)
        assert sc.name == name and sc.duration == 12.0 and sc.seed == 3
        d = sc.to_dict()
        assert d["name"] == name


def test_random_scenarios_are_reproducible_from_the_seed():
    # Reference: same seed → identical scenario; mass scale in [0.7, 1.3].
    scales = [fault_scenario("mass-mismatch", seed=s).mass_scale for s in range(20)]
    assert all(0.7 <= s <= 1.3 for s in scales) and len(set(scales)) == 20
    assert fault_scenario("mass-mismatch", seed=5) == fault_scenario("mass-mismatch", seed=5)
    a, b = fault_scenario("gust-storm", seed=7), fault_scenario("gust-storm", seed=7)
    assert a.disturbance == b.disturbance and len(a.disturbance.gusts) > 0
    assert a.disturbance != fault_scenario("gust-storm", seed=8).disturbance
    assert all(g.start >= 2.0 for g in a.disturbance.gusts)


def test_far_start_is_1p5_m_off_the_reference():
    # Reference: |x0[:3] − p_r(0)| = 1.5 m to 1e-12, velocity = v_r(0).
    ref = Lissajous()
    x0 = fault_scenario("far-start").initial_state(ref)
    r0 = ref.evaluate(0.0)
    assert abs(np.linalg.norm(x0[:3] - r0.p) - 1.5) < 1e-12
    np.testing.assert_allclose(x0[3:], r0.v, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(fault_scenario("nominal").initial_state(ref), DEFAULT_X0)


# -------------------------------------------------------------- closed loop
CONFIG = ControllerConfig(name="improved", horizon=5)

# (scenario, plant, duration s, bound on the peak position error over
# t >= 5 s, bound on the error over the last second of the run; m). What each
# scenario promises, measured with improved at N = 5 (seed 1)
# (peak / last second):
#   nominal, actuator-saturation 1.53 / 0.26 mm (the box does not bind on the
#     lissajous); inertia ±50 % (rigid) 1.46 / 0.30 mm: tracking as nominal;
#   sensor-nan 2.73 / 0.74 mm (pointmass), 2.57 / 0.44 mm (rigid): the safe
#     law bridges the 0.5 s of NaN, tracking resumes;
#   sensor-frozen 596 / 4.4 mm: the stuck sensor (1 s from 10 s) lets the
#     vehicle drift 0.6 m, then it recovers within 5 s (14 s run: 7.0 mm);
#   mass ±30 % 192–199 / 42–44 mm: no integral action in the NMPC, ζ_aux's
#     integral surface pulls the offset down slowly;
#   gust-storm 104 / 6.8 mm, strong-gust 59 / 6.4 mm, strong-gust-random
#     85 / 16 mm: bounded deviation, recovery after the last gust;
#   far-start 3.09 / 1.10 mm and mass-mismatch (seed 1: 1.007×) 2.82 / 2.16 mm:
#     converged by 5 s.
# Every bound is twice the measured value (a stated margin for other compilers
# and libm; tracking errors at this level are deterministic), so a loss of
# control, a slower recovery or a larger steady error fails.
CASES = [
    ("nominal", "pointmass", 12.0, 0.0031, 0.00052),
    ("sensor-nan", "pointmass", 12.0, 0.0055, 0.0015),
    ("sensor-nan", "rigid", 12.0, 0.0052, 0.00088),
    ("sensor-frozen", "pointmass", 16.0, 1.2, 0.0088),
    ("actuator-saturation", "pointmass", 12.0, 0.0031, 0.00052),
    ("mass-plus30", "pointmass", 12.0, 0.385, 0.084),
    ("mass-minus30", "pointmass", 12.0, 0.40, 0.088),
    ("inertia-plus50", "rigid", 12.0, 0.0030, 0.00060),
    ("inertia-minus50", "rigid", 12.0, 0.0030, 0.00060),
    ("gust-storm", "pointmass", 12.0, 0.21, 0.014),
    ("strong-gust", "pointmass", 12.0, 0.12, 0.013),
    ("strong-gust-random", "pointmass", 12.0, 0.17, 0.033),
    ("far-start", "pointmass", 12.0, 0.0062, 0.0022),
    ("mass-mismatch", "pointmass", 12.0, 0.0057, 0.0044),
]


@pytest.mark.parametrize("name, plant, duration, peak_bound, final_bound", CASES,
                         ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_scenario_keeps_its_promise(name, plant, duration, peak_bound, final_bound):
    scenario = fault_scenario(name, seed=1, duration=duration)
    result = run_scenario(scenario, CONFIG, plant=plant)
    assert result.status is ExitStatus.OK, result.message
    assert result.info["scenario"]["name"] == name and result.info["plant_choice"] == plant
    # Every applied input finite and inside the box.
    assert np.all(np.isfinite(result.u))
    assert result.u_min is not None and result.u_max is not None
    assert np.all(result.u >= result.u_min - 1e-12) and np.all(result.u <= result.u_max + 1e-12)
    err = np.linalg.norm(result.position_error, axis=1)
    assert np.all(np.isfinite(err)) and np.all(np.isfinite(result.x))
    late = result.t >= 5.0 - 1e-9
    last = result.t >= duration - 1.0 - 1e-9
    assert err[late].max() < peak_bound, f"peak error after 5 s {err[late].max() * 1e3:.3f} mm"
    assert err[last].max() < final_bound, f"error in the last second {err[last].max() * 1e3:.3f} mm"
    fb = result.records.fallback
    t = result.records.t
    if name == "sensor-nan":
        # The safe law (code 2) acts at exactly the 5 updates of [10, 10.5) s.
        in_fault = (t >= 10.0 - 1e-9) & (t < 10.5 - 1e-9)
        assert np.count_nonzero(in_fault) == 5
        assert np.all(fb[in_fault] == FALLBACK_NONFINITE)
        assert not np.any(fb[~in_fault] == FALLBACK_NONFINITE)
    else:
        assert not np.any(fb == FALLBACK_NONFINITE)
    if name == "actuator-saturation":
        np.testing.assert_array_equal(result.u_max, [1.5, 1.5, 14.0])
        assert np.all(np.abs(result.u[:, :2]) <= 1.5) and np.all(result.u[:, 2] <= 14.0)
    if name in ("mass-plus30", "mass-minus30", "mass-mismatch", "inertia-plus50", "inertia-minus50"):
        plant_params = result.info["plant"]["params"]
        assert plant_params["mass"] == pytest.approx(1.12 * scenario.mass_scale, rel=1e-12)
        assert plant_params["inertia"][0] == pytest.approx(0.01 * scenario.inertia_scale, rel=1e-12)


def test_run_scenario_validation():
    with pytest.raises(ValueError, match="plant"):
        run_scenario(fault_scenario("nominal", duration=1.0), CONFIG, plant="quad")
    with pytest.raises(ValueError, match="scenario"):
        run_scenario("nominal", CONFIG)
    with pytest.raises(ValueError, match="controller_config"):
        run_scenario(fault_scenario("nominal", duration=1.0), "improved")


def test_disturbance_is_passed_to_the_plant():
    # Reference: during the strong gust the plant sees F_ext = m d_s with the
    # *plant* mass, on the point mass (mean over the period, exact for a gust
    # aligned with the 1 ms grid).
    result = run_scenario(fault_scenario("strong-gust", duration=10.5), CONFIG, plant="pointmass")
    k = int(np.argmin(np.abs(result.t - 10.0)))
    np.testing.assert_allclose(result.f_ext[k], 1.12 * np.array([2.0, 0.1, 1.0]), rtol=1e-9, atol=1e-9)
    assert isinstance(fault_scenario("strong-gust").disturbance, Disturbance)


def test_saturation_binds_and_holds_from_a_far_start():
    # A custom scenario (far start + the saturation preset's box) where the
    # box binds: the NMPC asks for up to 6.5 N horizontally from 1.5 m away.
    # Reference: every applied |F_x|, |F_y| <= 1.5 N and F_z <= 14 N exactly
    # (clipping is exact), the bound is reached, and the run recovers to
    # under 10 mm after 8 s (measured: 4.7 mm).
    far = fault_scenario("far-start", duration=12.0)
    sat = fault_scenario("actuator-saturation")
    scenario = FaultScenario(name="far-start+saturation", faults=sat.faults, x0=far.x0, x0_relative=True,
                             duration=12.0)
    result = run_scenario(scenario, CONFIG, plant="pointmass")
    assert result.status is ExitStatus.OK, result.message
    assert np.all(np.abs(result.u[:, :2]) <= 1.5) and np.all(result.u[:, 2] <= 14.0)
    assert np.max(np.abs(result.u[:, :2])) == 1.5
    err = np.linalg.norm(result.position_error, axis=1)
    assert err[result.t >= 8.0 - 1e-9].max() < 0.01
