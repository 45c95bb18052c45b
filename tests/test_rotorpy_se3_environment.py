"""rotorpy's SE3 controller from the command line, and rotorpy Environment flights as quadmpc results."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant


def test_track_se3_is_rotorpys_se3_loop_on_the_rotorpy_plant():
    """`track`'s se3 (TrackSettings.make_controller / make_plant) against RotorpySE3 on
    RotorpyPlant(thrust="projected", outer_dt=1 ms), the loop tests/test_rotorpy.py checks against rotorpy's
    SE3Control + Multirotor.step (1e-6 m). Reference: that run; tolerance 0 (the same computation)."""
    from quadmpc.experiments.config import TrackSettings
    from quadmpc.quadrotor.rotorpy.adapter import RotorpySE3
    from quadmpc.quadrotor.sim import simulate
    from quadmpc.experiments.track import fly

    settings = TrackSettings.from_keys(plant="rotorpy", controller="se3", duration=0.2, rotorpy_wind="constant")
    plant = settings.make_plant("se3")
    assert plant.outer_dt == plant.inner_dt == 1e-3 and plant.thrust == "projected" and plant.inner == "rotorpy"
    assert settings.make_plant("smc").outer_dt == 0.1 and settings.make_plant("smc").thrust == "norm"
    result = fly(settings, "se3")
    reference = settings.reference()
    expected = simulate(RotorpySE3(reference), reference, plant, 0.2, x0=settings.initial_state())
    assert result.status.value == "ok" and len(result) == 200 and result.info["controller"] == "rotorpy-se3"
    np.testing.assert_array_equal(result.x, expected.x)
    with pytest.raises(ValueError, match="not a registry controller"):
        settings.controller_config("se3")


def test_cli_track_se3_and_its_errors(track_cli):
    summary = track_cli.run("--plant", "rotorpy", "--controller", "smc", "--compare", "se3", "--duration", "0.3")
    assert summary["runs"]["se3"]["status"] == "ok" and summary["runs"]["se3"]["n_updates"] == 300
    assert (track_cli.out / "se3.npz").exists() and (track_cli.out / "position_errors.png").exists()
    for args, needle in ((["--controller", "se3"], "'--controller'"),
                         (["--plant", "pointmass", "--compare", "se3"], "'--compare'"),
                         (["--plant", "rotorpy", "--controller", "se3", "--rotorpy-inner", "quadmpc"], "'--rotorpy-inner'")):
        assert "se3" in track_cli.usage_error(*args, needle=needle)


def _environment_flight(rotorpy_environment, duration: float):
    """smc through RotorpyController in rotorpy's own Environment (Multirotor, cmd_ctatt, 1 kHz)."""
    from quadmpc.quadrotor.controllers import ControllerConfig

    config = ControllerConfig(name="smc")
    plant = RotorpyPlant()
    x0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    env, _ = rotorpy_environment(config, plant, x0)
    env.run(t_final=duration, terminate=False)
    return env, config, plant, x0


def test_environment_flight_as_a_quadmpc_result(tmp_path, rotorpy_environment):
    """Reference: the same controller on RotorpyPlant through quadmpc.quadrotor.sim.simulate (which agrees with
    rotorpy's Multirotor.step to 1e-6 m, tests/test_rotorpy.py). Tolerances: state 1e-6 (m, m/s, rad, rad/s),
    force 1e-6 N, mean thrust 1e-5 N, commanded moment 1e-6 N·m, desired attitude 1e-8 rad, aerodynamic
    force 5e-3 N (a momentum balance over 1 ms samples against the plant's RK4 quadrature; measured 5.5e-4 N),
    metrics 1e-8 relative."""
    from quadmpc.experiments.plotting import write_figures
    from quadmpc.quadrotor.results import compute_metrics, load_npz, save_npz
    from quadmpc.quadrotor.rotorpy.environment import environment_result
    from quadmpc.quadrotor.sim import simulate

    env, config, plant, x0 = _environment_flight(rotorpy_environment, 0.3)
    result = environment_result(env)
    from quadmpc.quadrotor.controllers import make_controller

    expected = simulate(make_controller(config), config.reference, plant, 0.3, x0=x0)
    assert result.status.value == "ok" and len(result) == len(expected) == 3
    np.testing.assert_allclose(result.t, expected.t, atol=1e-12)
    np.testing.assert_allclose(result.x, expected.x, atol=1e-6)
    np.testing.assert_allclose(result.u, expected.u, atol=1e-6)
    np.testing.assert_allclose(result.thrust, expected.thrust, atol=1e-5)
    np.testing.assert_allclose(result.torque, expected.torque, atol=1e-6)
    np.testing.assert_allclose(result.euler_d, expected.euler_d, atol=1e-8)
    np.testing.assert_allclose(result.f_ext, expected.f_ext, atol=5e-3)
    np.testing.assert_allclose(result.ref_p, expected.ref_p, atol=1e-12)
    assert len(result.records) == 3
    got, want = compute_metrics(result), compute_metrics(expected)
    for key in ("rmse_m", "closed_loop_cost", "rotor_saturation_share", "duration_s"):
        np.testing.assert_allclose(got[key], want[key], rtol=1e-8, err_msg=key)
    assert got["degraded"] is False and got["n_updates"] == 3
    assert result.info["plant_name"] == "rotorpy-environment" and result.info["rotorpy_exit"] == "TIMEOUT"
    # The usual files and figures work on it.
    save_npz(result, tmp_path / "env.npz")
    assert load_npz(tmp_path / "env.npz").equals(result)
    write_figures({"smc (rotorpy Environment)": result}, tmp_path, ("position_errors", "inputs"))
    assert (tmp_path / "position_errors.png").exists() and (tmp_path / "inputs.png").exists()


def test_environment_result_rejects_what_it_cannot_convert():
    from quadmpc.quadrotor.rotorpy.environment import ROTORPY_EXIT_STATUS, environment_result

    from rotorpy.simulate import ExitStatus as RotorpyExit

    assert set(ROTORPY_EXIT_STATUS) == {e.name for e in RotorpyExit}  # every rotorpy exit is mapped

    class NotAnEnvironment:
        controller = object()
        vehicle = None

    with pytest.raises(ValueError, match="RotorpyController"):
        environment_result(NotAnEnvironment())


def test_adapter_with_quadmpc_inner_loop_in_rotorpys_environment(rotorpy_environment):
    """RotorpyController(inner="quadmpc") drives a Multirotor in the cmd_motor_speeds abstraction in rotorpy's
    own Environment (solve_ivp) for 0.3 s (cgmres, saturating at the start). Reference: the same controller on
    RotorpyPlant(inner="quadmpc") through quadmpc.quadrotor.sim.simulate. Tolerances: final position 1e-6 m (measured
    1.1e-7 m), rows of the converted result 1e-5 (m, m/s, rad, rad/s; measured 8e-7), force 1e-4 N, the
    same rotor saturation share (1e-12)."""
    from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
    from quadmpc.quadrotor.results import compute_metrics
    from quadmpc.quadrotor.rotorpy.environment import environment_result
    from quadmpc.quadrotor.sim import simulate

    config = ControllerConfig(name="cgmres")
    plant = RotorpyPlant(inner="quadmpc")
    x0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    env, adapter = rotorpy_environment(config, plant, x0, inner="quadmpc")
    out = env.run(t_final=0.3, terminate=False)
    expected = simulate(make_controller(config), config.reference, plant, 0.3, x0=x0)
    np.testing.assert_allclose(out["state"]["x"][-1], expected.info["final_state"][0:3], atol=1e-6)
    result = environment_result(env)
    assert adapter.fallbacks == 0 and result.status.value == "ok" and len(result) == 3
    np.testing.assert_allclose(result.x, expected.x, atol=1e-5)
    np.testing.assert_allclose(result.u, expected.u, atol=1e-4)
    share = compute_metrics(result)["rotor_saturation_share"]
    assert share > 0.1 and share == pytest.approx(compute_metrics(expected)["rotor_saturation_share"], abs=1e-12)
    assert np.all(np.isfinite(out["control"]["cmd_motor_speeds"]))


def test_adapter_with_quadmpc_inner_loop_never_sends_nan_to_the_motors(nan_command_controller):
    from quadmpc.quadrotor.params import VehicleParams
    from quadmpc.quadrotor.rotorpy.adapter import RotorpyController
    from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle, hover_rotor_speed

    Broken = nan_command_controller  # NaN at every update
    hover = hover_rotor_speed(VehicleParams(), RotorpyVehicle())
    adapter = RotorpyController(Broken(), inner="quadmpc")
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]), "w": np.zeros(3)}
    out = adapter.update(0.0, state, {"yaw": 0.0})
    assert adapter.fallbacks == 1 and all(np.all(np.isfinite(np.asarray(v))) for v in out.values())
    np.testing.assert_allclose(out["cmd_motor_speeds"], hover, rtol=1e-12)  # hover force, level: hover speeds
    out = adapter.update(0.001, dict(state, q=np.array([np.nan, 0, 0, 1.0])), {"yaw": 0.0})
    assert adapter.fallbacks == 2 and all(np.all(np.isfinite(np.asarray(v))) for v in out.values())
    np.testing.assert_allclose(out["cmd_motor_speeds"], hover, rtol=1e-12)
    with pytest.raises(ValueError, match="inner must be one of rotorpy, quadmpc"):
        RotorpyController(Broken(), inner="px4")
    with pytest.raises(ValueError, match="inner_dt"):
        RotorpyController(Broken(), inner="quadmpc", inner_dt=0.5)
