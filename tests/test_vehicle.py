"""The one vehicle description (quadmpc.quadrotor.vehicle): rotorpy's format in and out, TOML files, bad input,
and a controller built for a plant taking that plant's vehicle.

References: rotorpy's own parameter modules (``rotorpy.vehicles.hummingbird_params``, ``crazyflie_params``),
compared exactly (bit for bit) for every key rotorpy's ``Multirotor`` and ``SE3Control`` read; the paper's
vehicle and force box (paper §4.1), exactly.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadmpc.engine.validation import FieldError
from quadmpc.quadrotor.controllers import ControllerConfig
from quadmpc.quadrotor.params import PAPER_U_MAX, PAPER_U_MIN, VehicleParams
from quadmpc.quadrotor.plant_factory import make_plant
from quadmpc.quadrotor.plants import RigidBodyPlant
from quadmpc.quadrotor.presets import preset_config
from quadmpc.quadrotor.rotors import RotorpyVehicle
from quadmpc.quadrotor.vehicle import (
    Vehicle, force_box, load_vehicle, vehicle_from_name, vehicle_from_name_or_file, vehicle_of,
)
from quadmpc.quadrotor.vehicle_file import TOP_KEYS

# The keys of quad_params that rotorpy 3.0's Multirotor and SE3Control read (rotorpy/vehicles/multirotor.py,
# rotorpy/controllers/quadrotor_control.py).
ROTORPY_READS = ("mass", "Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Ixz", "c_Dx", "c_Dy", "c_Dz", "num_rotors", "rotor_pos",
                 "rotor_directions", "rotor_speed_min", "rotor_speed_max", "k_eta", "k_m", "k_d", "k_z", "k_h",
                 "k_flap", "tau_m", "motor_noise_std", "k_w", "k_v", "kp_att", "kd_att")


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return set(a) == set(b) and all(np.array_equal(a[k], b[k]) for k in a)
    return np.array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("name", ["hummingbird", "crazyflie"])
def test_rotorpy_stock_vehicles_round_trip_quad_params_exactly(name):
    """Tolerance: none (np.array_equal on every key rotorpy reads)."""
    pytest.importorskip("rotorpy")
    import importlib

    stock = importlib.import_module(f"rotorpy.vehicles.{name}_params").quad_params
    vehicle = vehicle_from_name(name)
    back = vehicle.to_quad_params()
    for key in ROTORPY_READS:
        assert _same(stock.get(key, {"motor_noise_std": 0.0}.get(key)), back[key]), key
    assert Vehicle.from_quad_params(back, name=name) == vehicle
    # Derived values (rotorpy's numbers): Σ k_eta ω_max², the weight, rotorpy's motor constant and gains.
    assert vehicle.thrust_max == 4 * stock["k_eta"] * stock["rotor_speed_max"] ** 2
    assert vehicle.hover_force == stock["mass"] * 9.81
    assert (vehicle.motor_time_constant, vehicle.kp_att, vehicle.kd_att) == (stock["tau_m"], stock["kp_att"],
                                                                             stock["kd_att"])


def test_rotorpy_plant_of_a_stock_vehicle_is_rotorpys_vehicle():
    """The plant's rotor values, mass and inertia are rotorpy's dictionary (exact) and its controller's model too."""
    pytest.importorskip("rotorpy")
    import rotorpy.vehicles.crazyflie_params as crazyflie

    plant = make_plant("rotorpy", vehicle_from_name("crazyflie"), 0.01)
    from quadmpc.quadrotor.rotors import quad_params

    got = quad_params(plant.params, plant.vehicle)
    for key in ROTORPY_READS:
        assert _same(crazyflie.quad_params.get(key, 0.0), got[key]), key
    assert plant.flown_vehicle.name == "crazyflie"


def test_paper_vehicle_is_todays_defaults_exactly():
    """The paper vehicle: VehicleParams() and RotorpyVehicle() (the vehicle of every paper result) and the paper's box, exactly."""
    paper = vehicle_from_name("paper")
    assert paper.params == VehicleParams() and paper.rotors == RotorpyVehicle()
    assert force_box(paper) == (PAPER_U_MIN, PAPER_U_MAX)
    assert vehicle_from_name("paper-hummingbird") == paper
    assert vehicle_from_name("paper-hummingbird-noaero").rotors == RotorpyVehicle(aero=False)
    assert vehicle_of(VehicleParams()) == paper
    config = ControllerConfig(vehicle=paper)
    assert config == dataclasses.replace(ControllerConfig(), vehicle=paper)
    assert (config.params, config.u_min, config.u_max) == (VehicleParams(), PAPER_U_MIN, PAPER_U_MAX)


def test_toml_round_trip(tmp_path):
    """A vehicle written by to_toml reads back equal (17 significant digits: exact)."""
    for vehicle in (vehicle_from_name("paper"),
                    Vehicle(name="own 250 g", mass=0.25, inertia=((2e-4, 1e-6, 0.0), (1e-6, 2.2e-4, 0.0),
                                                                  (0.0, 0.0, 4e-4)), thrust_max=6.0, drag=(0.02, 0.02, 0.0),
                            motor_time_constant=0.02)):
        path = tmp_path / "v.toml"
        path.write_text(vehicle.to_toml(), encoding="utf-8")
        assert load_vehicle(path) == vehicle == Vehicle.from_toml(path) == vehicle_from_name_or_file(str(path))
    assert TOP_KEYS == tuple(f.name for f in dataclasses.fields(Vehicle) if f.name not in ("rotors", "scaled_from"))


def test_shipped_example_vehicles_load():
    from importlib.resources import files

    folder = files("quadmpc.quadrotor") / "vehicles"
    names = sorted(p.name for p in folder.iterdir() if p.name.endswith(".toml"))
    assert names, "no example vehicle files shipped"
    for name in names:
        vehicle = load_vehicle(folder / name)
        assert vehicle.thrust_to_weight >= 1.0


_GOOD = 'name = "v"\nmass = 0.25\ninertia = [2e-4, 2e-4, 4e-4]\nthrust_max = 6.0\n'


@pytest.mark.parametrize("text, key, needle", [
    ('mass = 0.25\ninertia = [2e-4, 2e-4, 4e-4]\n', "thrust_max", "missing"),
    ('inertia = [2e-4, 2e-4, 4e-4]\nthrust_max = 6.0\n', "mass", "missing"),
    (_GOOD.replace("mass = 0.25", "mass = -0.25"), "mass", "(0, 10000] kg"),
    (_GOOD.replace("thrust_max = 6.0", "thrust_max = 2.0"), "thrust_max", ">= the weight m g = 2.4525 N"),
    (_GOOD.replace("inertia = [2e-4, 2e-4, 4e-4]", "inertia = [[2e-4, 3e-4, 0], [3e-4, 2e-4, 0], [0, 0, 4e-4]]"),
     "inertia", "positive definite"),
    (_GOOD.replace("inertia = [2e-4, 2e-4, 4e-4]", "inertia = [[2e-4, 1e-6, 0], [0, 2e-4, 0], [0, 0, 4e-4]]"),
     "inertia", "symmetric"),
    (_GOOD + "u_min = [-1.0, -1.0, 1.0]\n", "u_max", "missing"),
    (_GOOD + "u_min = [-1.0, -1.0, 1.0]\nu_max = [1.0, 1.0, 2.0]\n", "u_max[2]", "> the weight m g = 2.4525 N"),
    (_GOOD + "u_min = [-1.0, -1.0, 3.0]\nu_max = [1.0, 1.0, 6.0]\n", "u_min[2]", "the rotors can produce"),
    (_GOOD + "colour = \"red\"\n", "colour", "unknown key"),
    (_GOOD + "[rotors]\nk_eta = 1e-5\n", "rotors.k_m", "missing"),
])
def test_bad_vehicle_file_is_one_error_naming_the_file_and_key(tmp_path, text, key, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError) as info:
        load_vehicle(path)
    message = str(info.value)
    assert message.startswith(f"vehicle file bad.toml, key {key!r}") and needle in message, message
    assert len(message.splitlines()) == 1


def test_crazyflie_with_the_paper_box_is_refused():
    """The paper's 2 N minimum z force is above the crazyflie's 0.575 N of thrust: a box the rotors cannot produce."""
    pytest.importorskip("rotorpy")
    crazyflie = vehicle_from_name("crazyflie")
    with pytest.raises(FieldError, match=r"Vehicle.u_min\[2\] must be a force the rotors can produce"):
        dataclasses.replace(crazyflie, u_min=PAPER_U_MIN, u_max=PAPER_U_MAX, thrust_max=None, thrust_min=None,
                            drag=None, motor_time_constant=None, kp_att=None, kd_att=None)


def test_unknown_vehicle_name():
    with pytest.raises(FieldError, match="vehicle must be one of paper, hummingbird, crazyflie .* got 'blimp'"):
        vehicle_from_name_or_file("blimp")


def test_bad_vehicle_on_the_command_line_is_refused_before_any_work(tmp_path, runner, one_line_error):
    from quadmpc.cli import cli

    bad = tmp_path / "heavy.toml"
    bad.write_text(_GOOD.replace("thrust_max = 6.0", "thrust_max = 1.0"), encoding="utf-8")
    for command in (["track"], ["bench"], ["compare"], ["sweep"], ["export", "--out", str(tmp_path / "e")]):
        for value, needle in ((str(bad), "key 'thrust_max'"), ("blimp", "must be one of paper")):
            res = runner.invoke(cli, [*command, "--vehicle", value])
            assert res.exit_code == 2, (command, res.output)
            line = one_line_error(res)
            assert "--vehicle" in line and needle in line, line
    assert not (tmp_path / "e").exists()


def test_preset_for_a_plant_uses_the_plants_mass_and_inertia():
    """Before the vehicle description, preset_config(plant) kept the paper's 1.12 kg whatever the plant."""
    light = Vehicle(name="light", mass=0.5, inertia=(3.65e-3, 3.68e-3, 7.03e-3), thrust_max=12.0)
    plant = make_plant("rigid", light, 0.01)
    config = preset_config("offset-free", plant)
    assert config.params == light.params and config.params.mass == 0.5
    # The paper's box in units of the hover force (22 N × 0.5/1.12), within the 12 N thrust limit; rel. 1e-12.
    assert (config.u_min, config.u_max) == force_box(light)
    assert config.u_max[2] == pytest.approx(22.0 * 0.5 / 1.12, rel=1e-12) and config.u_max[2] < light.thrust_max
    assert config.vehicle == light
    # The legacy plant of bare parameters: its own mass too.
    assert preset_config("offset-free", RigidBodyPlant(params=VehicleParams(mass=0.9))).params.mass == 0.9
    # An explicit mismatch only where asked for.
    mismatch = preset_config("offset-free", plant, model_vehicle=light.scaled(mass=1.3))
    assert mismatch.params.mass == pytest.approx(0.65, rel=1e-15)


def test_controller_config_refuses_params_that_contradict_its_vehicle():
    light = Vehicle(name="light", mass=0.5, inertia=(3.65e-3, 3.68e-3, 7.03e-3), thrust_max=12.0)
    with pytest.raises(ValueError, match="params and vehicle must describe the same model vehicle"):
        ControllerConfig(vehicle=light, params=VehicleParams())


def test_both_vehicles_appear_in_the_result(tmp_path):
    """A short flight (0.2 s) through the scenario: the plant's and the model's vehicle in SimResult.info."""
    from quadmpc.experiments.config import TrackSettings
    from quadmpc.experiments.scenario import Scenario
    from quadmpc.quadrotor.sim import simulate

    settings = TrackSettings(controller="smc", flight=Scenario(duration=0.2), mass_scale=1.3)
    result = simulate(settings.make_controller("smc"), settings.reference(), settings.make_plant(), 0.2)
    assert result.info["model_vehicle"]["name"] == "paper" and result.info["model_vehicle"]["mass"] == 1.12
    assert result.info["plant_vehicle"]["mass"] == pytest.approx(1.12 * 1.3, rel=1e-15)
    assert result.info["plant_vehicle"]["name"] == "paper (mass x1.3, inertia x1)"


def test_products_of_inertia_reach_rotorpys_rigid_body_and_are_refused_by_the_rigid_plant():
    pytest.importorskip("rotorpy")
    paper = vehicle_from_name("paper")
    tilted = dataclasses.replace(paper, name="tilted", inertia=((0.01, 1e-4, 0.0), (1e-4, 0.0082, 0.0),
                                                                (0.0, 0.0, 0.0148)),
                                 thrust_max=None, thrust_min=None, drag=None, motor_time_constant=None,
                                 kp_att=None, kd_att=None)
    assert tilted.rotors.inertia_products == (1e-4, 0.0, 0.0)
    assert tilted.to_quad_params()["Ixy"] == 1e-4
    make_plant("rotorpy", tilted, 0.1)
    with pytest.raises(ValueError, match="products of inertia"):
        make_plant("rigid", tilted, 0.1)


def test_a_config_files_vehicle_file_is_read_beside_it(tmp_path, runner, one_line_error):
    """A relative vehicle file in a --config file is the config's folder's; a bad one names the config key."""
    from quadmpc.cli import cli
    from quadmpc.experiments.config_file import load_config

    folder = tmp_path / "cfg"
    folder.mkdir()
    (folder / "mine.toml").write_text(_GOOD, encoding="utf-8")
    (folder / "c.toml").write_text('vehicle = "mine.toml"\n', encoding="utf-8")
    assert load_config(folder / "c.toml") == {"vehicle": str(folder / "mine.toml")}
    (folder / "old.toml").write_text('rotorpy_vehicle = "paper-hummingbird"\n', encoding="utf-8")
    assert load_config(folder / "old.toml") == {"vehicle": "paper-hummingbird"}  # the old key
    (folder / "mine.toml").write_text(_GOOD.replace("mass = 0.25", "mass = 0"), encoding="utf-8")
    res = runner.invoke(cli, ["track", "--config", str(folder / "c.toml"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    line = one_line_error(res)
    assert "'vehicle' in config" in line and "key 'mass'" in line, line
    assert not (tmp_path / "o").exists()


def test_a_bad_vehicle_file_is_refused_without_loading_the_numerical_libraries(tmp_path):
    """The refusal reads the file with numpy only: no CasADi, scipy, matplotlib, Dask or rotorpy (a fresh process)."""
    import subprocess
    import sys

    bad = tmp_path / "bad.toml"
    bad.write_text(_GOOD.replace("thrust_max = 6.0", "thrust_max = 1.0"), encoding="utf-8")
    code = ("import sys\nfrom click.testing import CliRunner\nfrom quadmpc.cli import cli\n"
            f"r = CliRunner().invoke(cli, ['track', '--vehicle', {str(bad)!r}])\n"
            "print(r.exit_code, sorted(m for m in ('casadi', 'scipy', 'matplotlib', 'dask', 'rotorpy') "
            "if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.split(maxsplit=1) == ["2", "[]\n"], out


def test_the_scenarios_vehicle_reaches_plant_and_every_controller():
    """--vehicle crazyflie: the plant flies rotorpy's crazyflie; the preset's, smc's and se3's model is it too."""
    pytest.importorskip("rotorpy")
    from quadmpc.experiments.config import TrackSettings
    from quadmpc.experiments.scenario import Scenario

    flight = Scenario(plant="rotorpy", preset="offset-free", rotorpy={"vehicle": "crazyflie"})
    settings = TrackSettings(controller="cgmres", compare=("smc",), flight=flight)
    crazyflie = vehicle_from_name("crazyflie")
    assert settings.make_plant().flown_vehicle == crazyflie
    for name in ("cgmres", "smc"):
        config = settings.controller_config(name)
        assert config.vehicle == crazyflie and config.params.mass == 0.03
        assert (config.u_min, config.u_max) == force_box(crazyflie)
    assert settings.controller_config("cgmres").estimator.max_thrust == crazyflie.thrust_max
    with_se3 = TrackSettings(controller="se3", flight=Scenario(plant="rotorpy", rotorpy={"vehicle": "crazyflie"}))
    assert with_se3.make_controller("se3").model_vehicle == crazyflie


def test_track_on_rotorpys_hummingbird_records_both_vehicles(tmp_path, runner):
    """A 0.5 s flight of `quadmpc track --plant rotorpy --vehicle hummingbird`: the summary holds both vehicles."""
    pytest.importorskip("rotorpy")
    import json

    from quadmpc.cli import cli

    summary = tmp_path / "s.json"
    res = runner.invoke(cli, ["track", "--plant", "rotorpy", "--vehicle", "hummingbird", "--preset", "offset-free",
                              "--controller", "cgmres", "--duration", "0.5", "--out", str(tmp_path / "o"),
                              "--json", str(summary), "--no-progress"])
    assert res.exit_code == 0, res.output
    vehicles = json.loads(summary.read_text(encoding="utf-8"))["runs"]["cgmres"]["vehicles"]
    assert vehicles["plant"]["name"] == vehicles["model"]["name"] == "hummingbird"
    assert vehicles["plant"]["mass"] == vehicles["model"]["mass"] == 0.5
    assert vehicles["model"]["force_box"]["u_max"][2] == force_box(vehicle_from_name("hummingbird"))[1][2] == pytest.approx(22.0 * 0.5 / 1.12, rel=1e-12)
