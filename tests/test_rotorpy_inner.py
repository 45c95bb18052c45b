"""quadmpc's inner loop on the rotorpy plant (``RotorpyPlant(inner="quadmpc")``).

References: rotorpy 3.0.0 itself (its allocation ``Multirotor.TM_to_f`` through
``get_cmd_motor_speeds`` in the ``cmd_ctbm`` abstraction, and ``Multirotor.step``
in the ``cmd_motor_speeds`` abstraction), driven by an independent numpy copy of
quadmpc's attitude PID (``quadmpc.quadrotor.inner.PidGains`` formulas, paper Remark 2).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rotorpy.vehicles.multirotor import Multirotor

from quadmpc.quadrotor.inner import PidGains, decouple
from quadmpc.quadrotor.rotorpy.plant import INNER_LOOPS, RotorpyPlant
from quadmpc.quadrotor.rotorpy.vehicle import quad_params
from quadmpc.quadrotor.rotorpy.wind import WindSpec


@pytest.fixture(scope="module")
def quadmpc_inner_stepper():
    """The default vehicle under quadmpc's inner loop in a constant 2 m/s x wind, 50 ms periods (compiled once)."""
    plant = RotorpyPlant(wind=WindSpec(kind="constant", mean=(2.0, 0.0, 0.0)), outer_dt=0.05, inner="quadmpc")
    return plant, plant.compile()


def _w_matrix(euler: np.ndarray) -> np.ndarray:
    """ω_body = W(Θ) Θ̇ for ZYX Euler angles (φ, θ, ψ)."""
    phi, theta = euler[0], euler[1]
    return np.array([[1.0, 0.0, -math.sin(theta)],
                     [0.0, math.cos(phi), math.sin(phi) * math.cos(theta)],
                     [0.0, -math.sin(phi), math.cos(phi) * math.cos(theta)]])


class _NumpyInnerLoop:
    """quadmpc's attitude PID (derivative on measurement, clamped integral) in numpy, on rotorpy's state dict."""

    def __init__(self, gains: PidGains, h: float) -> None:
        self.gains, self.h = gains, h
        self.integral = np.zeros(3)

    def moment(self, state: dict, att_d: np.ndarray) -> np.ndarray:
        psi, theta, phi = Rotation.from_quat(state["q"]).as_euler("ZYX")
        euler = np.array([phi, theta, psi])
        W = _w_matrix(euler)
        rates = np.linalg.solve(W, state["w"])
        err = np.arctan2(np.sin(att_d - euler), np.cos(att_d - euler))
        g = self.gains
        tau = np.asarray(g.kp) * err + np.asarray(g.ki) * self.integral - np.asarray(g.kd) * rates
        self.integral = np.clip(self.integral + err * self.h, -np.asarray(g.integral_limit), np.asarray(g.integral_limit))
        return np.linalg.solve(W.T, tau)  # τ = Wᵀ M


def test_inner_loop_names():
    from quadmpc.quadrotor.names import ROTORPY_INNER_LOOPS

    assert INNER_LOOPS == ROTORPY_INNER_LOOPS == ("rotorpy", "quadmpc")
    with pytest.raises(ValueError, match="RotorpyPlant.inner must be one of rotorpy, quadmpc"):
        RotorpyPlant(inner="px4")
    with pytest.raises(ValueError, match="RotorpyPlant.gains"):
        RotorpyPlant(inner="quadmpc", gains=(1.0, 2.0, 3.0))


def test_mixer_agrees_with_rotorpys_allocation_matrix():
    """Reference: rotorpy's Multirotor.get_cmd_motor_speeds (cmd_ctbm: TM_to_f, k_eta, signed sqrt) then the
    clip to [rotor_speed_min, rotor_speed_max] of Multirotor.step. Tolerance 1e-9 rad/s (float64 rounding)."""
    plant = RotorpyPlant(inner="quadmpc")
    mixer = plant.mixer_function()
    vehicle = Multirotor(quad_params(plant.params, plant.vehicle), control_abstraction="cmd_ctbm")
    rng = np.random.default_rng(0)
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
             "wind": np.zeros(3), "rotor_speeds": np.zeros(4)}
    saturated_seen = unsaturated_seen = 0
    for _ in range(200):
        thrust = rng.uniform(0.0, 25.0)
        moment = rng.normal(0.0, [0.4, 0.4, 0.05])
        raw = vehicle.get_cmd_motor_speeds(state, {"cmd_thrust": thrust, "cmd_moment": moment})
        expected = np.clip(raw, vehicle.rotor_speed_min, vehicle.rotor_speed_max)
        speeds, sat = mixer(thrust, moment)
        np.testing.assert_allclose(np.asarray(speeds).ravel(), expected, rtol=0, atol=1e-9)
        clipped = bool(np.any(raw < vehicle.rotor_speed_min) or np.any(raw > vehicle.rotor_speed_max))
        assert float(sat) == (1.0 if clipped else 0.0)
        saturated_seen += clipped
        unsaturated_seen += not clipped
    assert saturated_seen > 10 and unsaturated_seen > 10  # both branches exercised


def test_quadmpc_inner_loop_plant_agrees_with_rotorpy_multirotor_step(quadmpc_inner_stepper):
    """Reference: rotorpy 3.0.0 Multirotor.step (solve_ivp RK45, default tolerances) in the cmd_motor_speeds
    abstraction, its speeds from the numpy PID above through rotorpy's own allocation (get_cmd_motor_speeds,
    cmd_ctbm), aero on, 2 m/s wind, tilted and changing commands for 0.3 s from a moving start. Tolerance
    1e-6 m on the position (measured 6.4e-8 m), 1e-5 m/s on the velocity, 1e-2 rad/s on the rotor speeds (2e-5 relative; RK45's
    default tolerances on the rotors' bang-bang commands while saturated give ~1.4e-3 rad/s); saturated-step
    count equal."""
    plant, stepper = quadmpc_inner_stepper
    x = plant.initial_state([0.1, 0.01, 0.01, 0.3, -0.2, 0.1])
    inner = stepper.initial_inner_state(x)
    assert inner.shape == (plant.inner_size,) == (23,)
    row = np.zeros(10)
    params = quad_params(plant.params, plant.vehicle)
    mixer = Multirotor(params, control_abstraction="cmd_ctbm")
    vehicle = Multirotor(params, control_abstraction="cmd_motor_speeds", aero=True)
    state = plant.rotorpy_state(inner)
    pid = _NumpyInnerLoop(plant.gains, plant.inner_dt)
    # Small attitude steps (the PID's default gains, designed for a plant without rotor limits, saturate the
    # rotors for steps above ~0.3°) and two large ones, so both the linear and the clipped mixer are flown.
    commands = [np.array([0.02, -0.01, 11.0]), np.array([0.0, 0.03, 11.3]), np.array([1.0, -0.5, 12.0]),
                np.array([-0.02, 0.0, 10.8]), np.array([0.01, 0.02, 11.0]), np.array([0.0, 0.0, 9.0])]
    worst, saturated = 0.0, 0
    for k, u in enumerate(commands):
        yaw = 0.0 if k < 5 else 0.02
        thrust, phi_d, theta_d = decouple(u, yaw, plant.params)
        att_d = np.array([float(phi_d), float(theta_d), yaw])
        for _ in range(plant.n_inner):
            raw = mixer.get_cmd_motor_speeds(state, {"cmd_thrust": float(thrust), "cmd_moment": pid.moment(state, att_d)})
            saturated += bool(np.any(raw < vehicle.rotor_speed_min) or np.any(raw > vehicle.rotor_speed_max))
            state["wind"] = np.array([2.0, 0.0, 0.0])
            state = vehicle.step(state, {"cmd_motor_speeds": raw}, plant.inner_dt)
        stepper.advance_into(x, inner, u, yaw, None, row)
        worst = max(worst, float(np.max(np.abs(inner[0:3] - state["x"]))))
        assert np.max(np.abs(inner[3:6] - state["v"])) < 1e-5
        assert np.max(np.abs(inner[13:17] - state["rotor_speeds"])) < 1e-2
        np.testing.assert_allclose(inner[17:20], pid.integral, atol=1e-7)  # the PID's ∫e
        np.testing.assert_allclose(row[4:7], att_d, atol=1e-12)  # the desired attitude recorded
    assert worst < 1e-6
    assert 0 < saturated < 0.8 * len(commands) * plant.n_inner  # both regimes flown
    assert stepper.run_info()["rotor_saturation_share"] == saturated / (len(commands) * plant.n_inner)


def test_short_flight_with_quadmpc_inner_loop_tracks():
    """A 3 s cgmres flight (paper lissajous, 10 Hz) on the rotorpy plant with quadmpc's inner loop through
    quadmpc.quadrotor.sim.simulate. Reference: the SimResult contract; the error bound 0.05 m at the end is loose (it
    starts 0.4 m off; accuracy is measured by benchmarks/bench_rotorpy_inner.py)."""
    from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
    from quadmpc.quadrotor.results import compute_metrics
    from quadmpc.quadrotor.sim import simulate

    config = ControllerConfig(name="cgmres")
    result = simulate(make_controller(config), config.reference, RotorpyPlant(inner="quadmpc"), 3.0)
    assert result.status.value == "ok" and len(result) == 30
    err = np.linalg.norm(result.position_error, axis=1)
    assert err[0] > 0.3 and err[-1] < 0.05
    assert result.info["plant"]["inner"] == "quadmpc" and "gains" in result.info["plant"]
    share = compute_metrics(result)["rotor_saturation_share"]
    assert 0.0 < share < 0.5  # the first updates ask for more than the rotors give (counted, not hidden)
    for name in ("thrust", "torque", "euler_d"):
        assert np.all(np.isfinite(getattr(result, name))), name


def test_nan_never_reaches_the_motors_with_quadmpc_inner_loop(quadmpc_inner_stepper, rejects_nonfinite_command):
    plant, stepper = quadmpc_inner_stepper
    x, inner = rejects_nonfinite_command(plant, stepper, np.array([0.0, np.inf, 11.0]))
    # At the Euler singularity (θ = π/2, where W(Θ) is singular) the motor commands stay finite and inside
    # the limits: the rotor speeds after a period are finite and in [ω_min, ω_max].
    inner[6:10] = Rotation.from_euler("ZYX", [0.0, math.pi / 2, 0.0]).as_quat()
    inner[10:13] = [0.5, -0.3, 0.2]
    stepper.advance_into(x, inner, np.array([0.0, 0.0, 11.0]), 0.0, None, np.zeros(10))
    assert np.all(np.isfinite(inner))
    assert np.all(inner[13:17] >= plant.vehicle.rotor_speed_min) and np.all(inner[13:17] <= plant.vehicle.rotor_speed_max)


def test_cli_track_with_rotorpy_inner_quadmpc(track_cli):
    summary = track_cli.run("--plant", "rotorpy", "--rotorpy-inner", "quadmpc", "--controller", "smc", "--duration", "1")
    assert summary["status"] == "ok" and summary["settings"]["rotorpy_inner"] == "quadmpc"
    assert 0.0 <= summary["rotor_saturation_share"] <= 1.0
    for args, needle in ((["--plant", "rotorpy", "--rotorpy-inner", "px4"], "--rotorpy-inner"),
                         (["--rotorpy-inner", "quadmpc"], "--plant rotorpy only")):
        track_cli.usage_error(*args, needle=needle)


def test_estimator_for_plant_uses_the_lag_of_the_inner_loop_flown():
    """Reference: the force lag stated in quadmpc.quadrotor.estimation.estimator_for_plant (rotorpy's attitude loop:
    the slowest real pole of τ_m s³ + s² + kd s + kp, 1/17.956 s for kp 544, kd 46.64, τ_m 5 ms; quadmpc's PID:
    K_D/K_P + τ_m). Tolerance 1e-12 relative (5e-4 s on the pole's rounded value)."""
    from quadmpc.quadrotor.derive import force_lag
    from quadmpc.quadrotor.estimation import estimator_for_plant

    lag = estimator_for_plant(RotorpyPlant(), 2.0).lag
    assert lag == force_lag(RotorpyPlant().flown_vehicle) == pytest.approx(1.0 / 17.956, abs=5e-4)
    gains = RotorpyPlant(inner="quadmpc").gains
    settings = estimator_for_plant(RotorpyPlant(inner="quadmpc"), 2.0)
    assert settings.lag == pytest.approx(gains.kd[0] / gains.kp[0] + 0.005, rel=1e-12)
    assert settings.drag == estimator_for_plant(RotorpyPlant(), 2.0).drag


def test_rotorpy_inner_through_sweep_bench_and_compare(tmp_path):
    """`--rotorpy-inner quadmpc` reaches the plant flown by sweep (one definition: cli.options.rotorpy_options,
    rotorpy_options.rotorpy_plant_kwargs): a 1 s smc run from the paper's 0.4 m offset saturates quadmpc's PID at the start
    and never rotorpy's cmd_ctatt loop (reference: the 3 s flight above and the campaigns of docs/rotorpy.md, share 0);
    bench and compare record the option in their settings."""
    from click.testing import CliRunner

    from quadmpc.cli import cli
    from quadmpc.experiments.rotorpy_options import rotorpy_plant_kwargs
    from quadmpc.quadrotor.params import VehicleParams
    from quadmpc.quadrotor.plant_factory import make_plant

    plant = make_plant("rotorpy", VehicleParams(), 0.1, **rotorpy_plant_kwargs({"rotorpy_inner": "quadmpc"}))
    assert plant.inner == "quadmpc"
    runner = CliRunner()
    shares = {}
    for inner in INNER_LOOPS:
        res = runner.invoke(cli, ["sweep", "--serial", "--runs", "1", "--controllers", "smc", "--scenario",
                                  "mass-mismatch", "--duration", "1", "--plant", "rotorpy", "--rotorpy-inner", inner,
                                  "--out", str(tmp_path / f"s-{inner}"), "--no-progress"])
        assert res.exit_code == 0, res.output
        record = json.loads(next((tmp_path / f"s-{inner}" / "runs").glob("*.json")).read_text())
        assert record["rotorpy"]["rotorpy_inner"] == inner and record["status"] == "ok"
        shares[inner] = record["rotor_saturation_share"]
    assert shares["rotorpy"] == 0.0 and shares["quadmpc"] > 0.0
    res = runner.invoke(cli, ["bench", "--plant", "rotorpy", "--rotorpy-inner", "quadmpc", "--controllers", "smc",
                              "--N", "5", "--repeat", "1", "--duration", "0.5", "--json", str(tmp_path / "b.json"),
                              "--no-progress"])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "b.json").read_text())["settings"]["rotorpy"]["rotorpy_inner"] == "quadmpc"
    res = runner.invoke(cli, ["compare", "--plant", "rigid", "--rotorpy-inner", "quadmpc", "--quick", "--out",
                              str(tmp_path / "c")])
    assert res.exit_code == 2 and "rotorpy" in res.output and not (tmp_path / "c" / "report.md").exists()
