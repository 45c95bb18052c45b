"""The rotorpy plant (quadmpc.quadrotor.rotorpy): agreement with rotorpy's own Multirotor, wind calibration, bad input.

rotorpy is installed by ``make test`` (the ``rotorpy`` extra); these tests use
the real package as the reference.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import rotorpy.vehicles.hummingbird_params as hummingbird
from rotorpy.vehicles.multirotor import Multirotor

from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.rotorpy import INSTALL_HINT, RotorpyMissing, require_rotorpy
from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant
from quadmpc.quadrotor.rotorpy.rotations import euler_to_quat, quat_to_euler
from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle, hover_rotor_speed, quad_params, vehicle_preset
from quadmpc.quadrotor.rotorpy.wind import WindSpec, dryden_filter, dryden_scale_lengths, stationary_std


@pytest.fixture(scope="module")
def wind_plant_stepper():
    """The default vehicle in a constant 2 m/s x wind, 50 ms periods (compiled once)."""
    plant = RotorpyPlant(wind=WindSpec(kind="constant", mean=(2.0, 0.0, 0.0)), outer_dt=0.05)
    return plant, plant.compile()


def hide_rotorpy(monkeypatch) -> None:
    """Make ``importlib.import_module("rotorpy")`` fail as if rotorpy were not installed (for this test)."""
    import importlib

    real = importlib.import_module

    def without_rotorpy(name, *args, **kwargs):
        if name == "rotorpy":
            raise ImportError("No module named 'rotorpy'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib, "import_module", without_rotorpy)


def _ctatt_command(u: np.ndarray) -> dict:
    """rotorpy's cmd_ctatt command for a world force u with zero yaw (SE3Control's R_d construction)."""
    b3 = u / np.linalg.norm(u)
    b2 = np.cross(b3, np.array([1.0, 0.0, 0.0]))
    b2 /= np.linalg.norm(b2)
    b1 = np.cross(b2, b3)
    return {"cmd_thrust": float(np.linalg.norm(u)), "cmd_q": Rotation.from_matrix(np.stack([b1, b2, b3]).T).as_quat()}


def test_plant_agrees_with_rotorpy_multirotor_step(wind_plant_stepper):
    """Reference: rotorpy 3.0.0 Multirotor.step (solve_ivp RK45, its default tolerances), cmd_ctatt, aero on,
    2 m/s wind, tilted and changing commands for 0.3 s from a moving start. Tolerance 1e-6 m on the position
    (measured 2.5e-8 m with 2 RK4 substeps), 1e-5 m/s on the velocity, 1e-3 rad/s on the rotor speeds."""
    plant, stepper = wind_plant_stepper
    x = plant.initial_state([0.1, 0.01, 0.01, 0.3, -0.2, 0.1])
    inner = stepper.initial_inner_state(x)
    row = np.zeros(10)
    vehicle = Multirotor(quad_params(plant.params, plant.vehicle), control_abstraction="cmd_ctatt", aero=True)
    state = plant.rotorpy_state(inner)
    commands = [np.array([1.5, -1.0, 11.5]), np.array([-2.0, 0.5, 10.0]), np.array([0.3, 2.5, 13.0]),
                np.array([0.0, 0.0, 9.0]), np.array([4.0, 4.0, 16.0]), np.array([-3.0, 0.0, 8.0])]
    worst = 0.0
    for u in commands:
        control = _ctatt_command(u)
        for _ in range(plant.n_inner):
            state["wind"] = np.array([2.0, 0.0, 0.0])
            state = vehicle.step(state, control, plant.inner_dt)
        stepper.advance_into(x, inner, u, 0.0, None, row)
        worst = max(worst, float(np.max(np.abs(inner[0:3] - state["x"]))))
        assert np.max(np.abs(inner[3:6] - state["v"])) < 1e-5
        assert np.max(np.abs(inner[13:17] - state["rotor_speeds"])) < 1e-3
        assert np.max(np.abs(inner[6:10] - state["q"])) < 1e-6
    assert worst < 1e-6
    # The simulator's view is the ZYX Euler angles of rotorpy's quaternion.
    np.testing.assert_allclose(x[6:9], quat_to_euler(inner[6:10]), atol=1e-12)
    np.testing.assert_allclose(x[0:6], inner[0:6], atol=0)


def test_quad_params_are_hummingbird_with_the_paper_vehicle():
    """Reference: rotorpy's hummingbird dictionary (drag, motor, attitude gains) and the paper-hummingbird values (docs/rotorpy.md)."""
    d = quad_params(VehicleParams(), RotorpyVehicle())
    for key in ("c_Dx", "c_Dy", "c_Dz", "k_d", "k_z", "k_h", "k_flap", "tau_m", "kp_att", "kd_att", "rotor_speed_min"):
        assert d[key] == hummingbird.quad_params[key], key
    assert set(hummingbird.quad_params) <= set(d)
    assert (d["mass"], d["Ixx"], d["Iyy"], d["Izz"]) == (1.12, 0.01, 0.0082, 0.0148)
    np.testing.assert_allclose(np.linalg.norm(d["rotor_pos"]["r1"]), 0.225, rtol=1e-10)
    # 19.99 N of thrust at most, hover at 55 % of it.
    assert abs(RotorpyVehicle().max_thrust - 19.99) < 0.01
    assert abs(VehicleParams().hover_force / RotorpyVehicle().max_thrust - 0.55) < 0.005
    # Rotors start at hover speed: sqrt(m g / (4 k_eta)) = 524.1 rad/s.
    plant = RotorpyPlant()
    s0 = plant.initial_rotorpy_state(plant.initial_state([0, 0, 0, 0, 0, 0]))
    np.testing.assert_allclose(s0[13:17], hover_rotor_speed(VehicleParams(), RotorpyVehicle()), rtol=1e-15)
    assert abs(s0[13] - 524.1) < 0.1


def test_euler_quaternion_round_trip():
    """Reference: scipy's Rotation (intrinsic ZYX = extrinsic xyz), tolerance 1e-12 rad."""
    for euler in ([0.1, -0.2, 0.3], [0.0, 0.0, 0.0], [-1.0, 1.2, -3.0]):
        q = euler_to_quat(euler)
        np.testing.assert_allclose(q, Rotation.from_euler("ZYX", euler[::-1]).as_quat(), atol=1e-12)
        np.testing.assert_allclose(quat_to_euler(q), euler, atol=1e-12)


def test_dryden_filter_is_rotorpys_and_its_level_is_calibrated():
    """Reference: rotorpy's GustModelBase recursion (reproduced here in plain Python from its source),
    the closed form sqrt(dt/(3π)) of its stationary level (rel. 1e-4: Tustin warping), and a 3000 s record of the z gust
    (σ target 0.5 m/s, correlation time 4 s; sample std within 5 %)."""
    L, sigma, dt = 2.0, 0.7, 1e-3
    b, a = dryden_filter(L, sigma, dt)
    rng = np.random.default_rng(3)
    u = rng.uniform(-1, 1, 500)
    # rotorpy's run(): y_k = (C4 u_k + C5 u_k-1 + C6 u_k-2 - C2 y_k-1 - C3 y_k-2) / C1
    y, u1, u2, y1, y2 = [], 0.0, 0.0, 0.0, 0.0
    for uk in u:
        yk = b[0] * uk + b[1] * u1 + b[2] * u2 - a[1] * y1 - a[2] * y2
        u2, u1, y2, y1 = u1, uk, y1, yk
        y.append(yk)
    from scipy.signal import lfilter

    np.testing.assert_allclose(lfilter(b, a, u), y, rtol=1e-9, atol=1e-15)
    for length in dryden_scale_lengths(2.0):
        assert abs(stationary_std(length, 1.0, dt) / math.sqrt(dt / (3 * math.pi)) - 1) < 1e-4
    # Issue 10's observation: σ = 1 m/s unscaled, 1 ms step, 30 s from rest -> a few mm/s of gust.
    bx, ax = dryden_filter(dryden_scale_lengths(2.0)[0], 1.0, dt)
    assert lfilter(bx, ax, np.random.default_rng(0).uniform(-1, 1, 30000)).std() < 0.01
    spec = WindSpec(kind="dryden", mean=(2.0, 0.0, 0.0), sigma=(1.0, 1.0, 0.5), seed=1)
    w = spec.sequence(3_000_000, dt)
    assert abs(w[:, 2].std() / 0.5 - 1) < 0.05
    np.testing.assert_array_equal(spec.sequence(1000, dt), w[:1000])  # deterministic, prefix-stable


def test_plant_bad_input_is_rejected_with_the_field_name():
    with pytest.raises(ValueError, match="WindSpec.kind"):
        WindSpec(kind="gale")
    with pytest.raises(ValueError, match="rotorpy vehicle must be one of"):
        vehicle_preset("crazyflie-xl")
    with pytest.raises(ValueError, match="RotorpyVehicle.rotor_speed_min"):
        RotorpyVehicle(rotor_speed_min=800.0)
    with pytest.raises(ValueError, match="RotorpyPlant.inner_dt"):
        RotorpyPlant(inner_dt=0.003)
    with pytest.raises(ValueError, match="RotorpyPlant.thrust"):
        RotorpyPlant(thrust="max")
    with pytest.raises(ValueError, match="WindSpec.sigma"):
        WindSpec(kind="dryden", sigma=(1.0, -1.0, 0.5))


@pytest.mark.parametrize("bad", ["0.1", True, [0.1], None])
def test_rotorpy_settings_follow_the_one_number_rule(bad):
    """Bools, strings and sequences are never numbers (before the shared specs ``"0.1"`` was parsed as 0.1)."""
    for make, field in ((lambda v: RotorpyPlant(outer_dt=v), "RotorpyPlant.outer_dt"),
                        (lambda v: RotorpyPlant(substeps=v), "RotorpyPlant.substeps"),
                        (lambda v: WindSpec(altitude=v), "WindSpec.altitude"),
                        (lambda v: WindSpec(seed=v), "WindSpec.seed"),
                        (lambda v: WindSpec(mean=(v, 0.0, 0.0)), r"WindSpec.mean\[0\]"),
                        (lambda v: RotorpyVehicle(k_eta=v), "RotorpyVehicle.k_eta"),
                        (lambda v: RotorpyVehicle(c_d=(0.005, v, 0.01)), r"RotorpyVehicle.c_d\[1\]")):
        with pytest.raises(ValueError, match=field):
            make(bad)
    with pytest.raises(ValueError, match="RotorpyVehicle.aero"):
        RotorpyVehicle(aero=1)


def test_rotorpy_settings_accept_numpy_scalars_as_numbers():
    plant = RotorpyPlant(outer_dt=np.float64(0.05), substeps=np.int64(3))
    assert type(plant.outer_dt) is float and plant.n_inner == 50 and type(plant.substeps) is int
    wind = WindSpec(kind="constant", mean=np.array([2.0, 0.0, 0.0]), altitude=np.float32(2.0), seed=np.int64(4))
    assert wind.mean == (2.0, 0.0, 0.0) and wind.seed == 4
    assert RotorpyVehicle(k_eta=np.float64(1e-5), aero=np.bool_(False)).aero is False


def test_rotorpy_plant_is_a_plant_on_the_one_stepper(wind_plant_stepper):
    from quadmpc.quadrotor.plants import Plant, PlantStepper

    plant, stepper = wind_plant_stepper
    assert isinstance(plant, Plant) and type(stepper) is PlantStepper
    assert stepper.name == "rotorpy" and stepper.state_size == 12
    with pytest.raises(ValueError, match="record"):
        stepper.play_wind([["2", "0", "0"]] * 10)  # strings are not wind speeds


def test_nan_command_never_reaches_the_motors(wind_plant_stepper, rejects_nonfinite_command):
    plant, stepper = wind_plant_stepper
    rejects_nonfinite_command(plant, stepper, np.array([np.nan, 0.0, 11.0]))


def test_missing_rotorpy_gives_one_line_install_hint(monkeypatch):
    hide_rotorpy(monkeypatch)
    with pytest.raises(RotorpyMissing) as info:
        require_rotorpy()
    assert str(info.value) == INSTALL_HINT and "\n" not in INSTALL_HINT and "pip install" in INSTALL_HINT


def test_short_flight_on_the_rotorpy_plant_reports_saturation_and_wind():
    """A 2 s smc flight on the rotorpy plant through quadmpc.quadrotor.sim.simulate (reference: the SimResult contract;
    the final-error bound 0.05 m is loose — accuracy is measured by benchmarks/bench_rotorpy.py)."""
    from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
    from quadmpc.quadrotor.sim import simulate

    config = ControllerConfig(name="smc")
    plant = RotorpyPlant(wind=WindSpec(kind="dryden", mean=(2.0, 0.0, 0.0), seed=4))
    result = simulate(make_controller(config), config.reference, plant, 2.0)
    assert result.status.value == "ok" and len(result) == 20
    err = np.linalg.norm(result.position_error, axis=1)
    assert err[0] > 0.3 and err[-1] < 0.05  # starts 0.4 m off the lissajous, converges
    run = result.info["plant_run"]
    assert run["inner_steps"] == 2000 and 0.0 <= run["rotor_saturation_share"] <= 1.0
    assert abs(run["wind_mean"][0] - 2.0) < 3.0 and all(s > 0 for s in run["wind_std"])
    assert result.info["plant"]["wind"]["kind"] == "dryden"


def test_adapter_flies_a_quadmpc_controller_in_rotorpys_environment(rotorpy_environment):
    """A quadmpc controller (smc) through RotorpyController in rotorpy's own Environment (real Multirotor,
    cmd_ctatt, 1 kHz) for 0.5 s. Reference: the same controller on RotorpyPlant through quadmpc.quadrotor.sim.simulate;
    tolerance 1e-6 m on the final position (measured 5e-10 m)."""
    from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
    from quadmpc.quadrotor.sim import simulate

    config = ControllerConfig(name="smc")
    plant = RotorpyPlant()
    x0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    env, adapter = rotorpy_environment(config, plant, x0)
    out = env.run(t_final=0.5, terminate=False)
    assert abs(out["time"][-1] - 0.5) < 1e-9 and adapter.updates == 6 and adapter.fallbacks == 0
    result = simulate(make_controller(config), config.reference, plant, 0.5, x0=x0)
    np.testing.assert_allclose(out["state"]["x"][-1], result.info["final_state"][0:3], atol=1e-6)
    assert len(adapter.records()) == 6


def test_adapter_never_sends_nan_to_the_motors(nan_command_controller):
    from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
    from quadmpc.quadrotor.rotorpy.adapter import RotorpyController

    adapter = RotorpyController(nan_command_controller(nan_until=0.05))
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]), "w": np.zeros(3)}
    out = adapter.update(0.0, state, {"yaw": 0.0})
    assert adapter.fallbacks == 1 and "u =" in adapter.last_error
    assert all(np.all(np.isfinite(np.asarray(v))) for v in out.values())
    np.testing.assert_allclose(out["cmd_thrust"], VehicleParams().hover_force)
    np.testing.assert_allclose(out["cmd_q"], [0, 0, 0, 1], atol=1e-12)
    bad = dict(state, x=np.array([np.nan, 0.0, 0.0]))
    out = adapter.update(0.1, bad, {"yaw": 0.0})
    assert adapter.fallbacks == 2 and all(np.all(np.isfinite(np.asarray(v))) for v in out.values())
    adapter = RotorpyController(make_controller(ControllerConfig(name="smc")))
    assert np.isfinite(adapter.update(0.0, state, {"yaw": 0.0})["cmd_thrust"])


def test_rotorpy_se3_on_the_plant_is_rotorpys_se3_loop():
    """rotorpy's SE3Control via RotorpySE3 on RotorpyPlant(thrust="projected", 1 ms) for 0.2 s. Reference:
    rotorpy's SE3Control driving rotorpy's Multirotor (cmd_ctatt) step by step; tolerance 1e-6 m."""
    from rotorpy.controllers.quadrotor_control import SE3Control

    from quadmpc.quadrotor.references import Lissajous
    from quadmpc.quadrotor.rotorpy.adapter import ReferenceTrajectory, RotorpySE3
    from quadmpc.quadrotor.sim import simulate

    reference = Lissajous()
    plant = RotorpyPlant(outer_dt=1e-3, thrust="projected")
    x0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    result = simulate(RotorpySE3(reference), reference, plant, 0.2, x0=x0)
    s = plant.initial_rotorpy_state(plant.initial_state(x0))
    state = {"x": s[0:3], "v": s[3:6], "q": s[6:10], "w": s[10:13], "wind": np.zeros(3), "rotor_speeds": s[13:17]}
    params = quad_params(plant.params, plant.vehicle)
    vehicle, se3, traj = Multirotor(params, control_abstraction="cmd_ctatt"), SE3Control(params), ReferenceTrajectory(reference)
    for k in range(200):
        state = vehicle.step(state, se3.update(k * 1e-3, state, traj.update(k * 1e-3)), 1e-3)
    np.testing.assert_allclose(result.info["final_state"][0:3], state["x"], atol=1e-6)


def _result_with_error(error_m: float, status: str = "ok", plant_run=None):
    from quadmpc.quadrotor.results import SimResult

    t = np.arange(0.0, 10.0, 0.1)
    ref = np.zeros((t.size, 3))
    x = np.zeros((t.size, 12))
    x[:, 0] = error_m
    info = {} if plant_run is None else {"plant_run": plant_run}
    return SimResult(t=t, x=x, u=np.tile([0.0, 0.0, 11.0], (t.size, 1)), ref_p=ref, ref_v=ref, ref_a=ref,
                     status=status, info=info)


def test_degraded_flag_and_rotor_saturation_share_in_metrics_and_sweep():
    """Reference: the definitions in compute_metrics (median error after 5 s > 0.3 m, status ok) and the
    sweep's success rule (a degraded run is not a success)."""
    from quadmpc.quadrotor.results import compute_metrics
    from quadmpc.experiments.sweep_report import aggregate

    far = compute_metrics(_result_with_error(0.5, plant_run={"rotor_saturation_share": 0.25}))
    assert far["degraded"] is True and far["degraded_threshold_m"] == 0.3 and far["rotor_saturation_share"] == 0.25
    assert abs(far["median_error_after_5s_m"] - 0.5) < 1e-12
    near = compute_metrics(_result_with_error(0.1))
    assert near["degraded"] is False and math.isnan(near["rotor_saturation_share"])
    assert compute_metrics(_result_with_error(0.5, status="diverged"))["degraded"] is False
    assert compute_metrics(_result_with_error(0.1), degraded_threshold_m=0.05)["degraded"] is True
    with pytest.raises(ValueError, match="degraded_threshold_m"):
        compute_metrics(_result_with_error(0.1), degraded_threshold_m=0.0)
    base = {"controller": "cgmres", "seed": 0, "status": "ok", "message": "", "rmse_m": 0.1, "rmse_after_5s_m": 0.1,
            "bound_violations": 0, "fallback_rate": 0.0, "wall_s": 1.0}
    agg = aggregate([dict(base, index=0, degraded=False), dict(base, index=1, degraded=True)])["controllers"]["cgmres"]
    assert agg["successes"] == 1 and agg["degraded"] == 1 and agg["failures"][0]["index"] == 1


# ------------------------------------------------------------------------------ command line
def test_cli_track_and_sweep_on_the_rotorpy_plant(tmp_path, track_cli):
    """`--plant rotorpy` for track (with a rotorpy wind) and sweep (serial, 2 short mass-mismatch runs)."""
    import json

    from click.testing import CliRunner

    from quadmpc.cli import cli

    summary = track_cli.run("--plant", "rotorpy", "--controller", "smc", "--duration", "1",
                            "--rotorpy-wind", "dryden", "--rotorpy-seed", "3")
    assert summary["status"] == "ok" and summary["degraded"] is False
    assert 0.0 <= summary["rotor_saturation_share"] <= 1.0
    assert summary["settings"]["rotorpy_wind"] == "dryden"
    res = CliRunner().invoke(cli, ["sweep", "--serial", "--runs", "2", "--controllers", "smc", "--scenario", "mass-mismatch",
                              "--duration", "1", "--plant", "rotorpy", "--rotorpy-wind", "constant",
                              "--out", str(tmp_path / "s"), "--json", str(tmp_path / "s.json"), "--no-progress"])
    assert res.exit_code == 0, res.output
    agg = json.loads((tmp_path / "s.json").read_text())["controllers"]["smc"]
    assert agg["runs"] == 2 and agg["degraded"] == 0
    record = json.loads(next((tmp_path / "s" / "runs").glob("*.json")).read_text())
    assert record["plant"] == "rotorpy" and record["rotorpy_wind"] == "constant"
    assert record["rotor_saturation_share"] is not None


def test_cli_rejects_bad_rotorpy_options_before_any_work(tmp_path, track_cli, monkeypatch):
    from click.testing import CliRunner

    from quadmpc.cli import cli
    from quadmpc.quadrotor.names import ROTORPY_VEHICLES, ROTORPY_WIND_KINDS
    from quadmpc.quadrotor.rotorpy.vehicle import VEHICLE_NAMES
    from quadmpc.quadrotor.rotorpy.wind import WIND_KINDS

    assert ROTORPY_WIND_KINDS == WIND_KINDS and ROTORPY_VEHICLES == VEHICLE_NAMES
    for args, needle in ((["--plant", "rotorpy", "--rotorpy-wind", "gale"], "--rotorpy-wind"),
                         (["--plant", "rotorpy", "--rotorpy-vehicle", "blimp"], "--rotorpy-vehicle"),
                         (["--plant", "rotorpy", "--rotorpy-wind-mean", "1", "2"], "--rotorpy-wind-mean"),
                         (["--rotorpy-wind", "constant"], "--plant rotorpy only")):
        track_cli.usage_error(*args, needle=needle)
    hide_rotorpy(monkeypatch)
    runner = CliRunner()
    for command in (["track", "--out", str(tmp_path / "n1")], ["sweep", "--serial", "--out", str(tmp_path / "n2")],
                    ["bench", "--json", str(tmp_path / "n3.json")], ["compare", "--out", str(tmp_path / "n4")]):
        res = runner.invoke(cli, [*command, "--plant", "rotorpy"])
        assert res.exit_code != 0 and INSTALL_HINT in res.output, (command, res.output)
        assert not (tmp_path / "n3.json").exists()


def test_play_wind_record_is_flown_like_the_equivalent_spec(wind_plant_stepper):
    """A constant record of 2 m/s played through play_wind flies bit-identically to WindSpec(constant, 2 m/s)."""
    plant, stepper = wind_plant_stepper
    u = np.array([0.5, -0.3, 11.2])
    finals = []
    for record in (None, np.tile([2.0, 0.0, 0.0], (plant.n_inner * 4, 1))):
        stepper.play_wind(record)
        x = plant.initial_state([0, 0, 0, 0, 0, 0])
        inner = stepper.initial_inner_state(x)
        for _ in range(4):
            stepper.advance_into(x, inner, u, 0.0, None, np.zeros(10))
        finals.append(inner.copy())
    with pytest.raises(ValueError, match="wind record"):
        stepper.advance_into(x, inner, u, 0.0, None, np.zeros(10))
    stepper.play_wind(None)
    np.testing.assert_array_equal(finals[0], finals[1])
    with pytest.raises(ValueError, match="shape"):
        stepper.play_wind(np.zeros((3, 2)))


def test_a_diverging_rotorpy_run_ends_with_the_usual_status_and_no_nan():
    """A controller that tips the vehicle over (a 20 N sideways force) on the rotorpy plant: the run stops
    with ATTITUDE_SINGULAR or DIVERGED, its message says why, and no stored value is non-finite."""
    from quadmpc.quadrotor.controller import Controller
    from quadmpc.quadrotor.references import Lissajous
    from quadmpc.quadrotor.sim import simulate

    class TipOver(Controller):
        name = "tip-over"

        def __init__(self):
            super().__init__()
            self._configure(0.1, (-50.0, -50.0, -50.0), (50.0, 50.0, 50.0), VehicleParams().hover_force)

        def reset(self, t0, x0):
            self._records.clear()

        def step(self, t, x):
            self._records.append(t, math.nan, 0, 0, 0, 0, 0)
            return np.array([20.0, 0.0, 1.0])

    result = simulate(TipOver(), Lissajous(), RotorpyPlant(), 30.0)
    assert result.status.value in ("attitude_singular", "diverged") and result.message
    assert len(result) < 300
    for name in ("x", "u", "thrust", "torque", "euler_d", "f_ext"):
        assert np.all(np.isfinite(getattr(result, name))), name
