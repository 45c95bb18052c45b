"""One scenario, one way to a controller (quadmpc.experiments.scenario).

``track`` (TrackSettings) and ``sweep`` (SweepSpec / RunSpec) hold the same
Scenario and build their controllers through the same function, so the same
scenario gives the same controller in both. The controller knows the nominal
vehicle only: the Kalman filter's drag of the rotorpy plant is that of the
nominal mass (0.249 N·s/m per kg-scaled axis at mass-scale 1), not the true,
mass-scaled one (0.284 at mass-scale 1.3) — the bug where ``track`` built it
from the true plant.
"""

from __future__ import annotations

import pytest

from quadmpc.engine.validation import FieldError
from quadmpc.experiments.config import SettingError, TrackSettings
from quadmpc.experiments.scenario import Scenario, build_controller, controller_config
from quadmpc.experiments.sweep_spec import SweepSpec, expand
from quadmpc.quadrotor.estimation import estimator_for_plant
from quadmpc.quadrotor.params import VehicleParams


def _track_and_sweep_configs(flight, name, **track):
    """The configuration of ``name`` in track (flown beside cgmres, which the offset-free options need) and in sweep."""
    others = () if name == "cgmres" else (name,)
    settings = TrackSettings(controller="cgmres", compare=others, flight=flight, **track)
    runs = expand(SweepSpec(controllers=("cgmres",) + others, scenario="mass-mismatch", runs=1, flight=flight))
    (run,) = [r for r in runs if r.controller == name]
    return settings.controller_config(name), run.controller_config()


@pytest.mark.parametrize("flight", [
    Scenario(),
    Scenario(plant="pointmass", horizon=5, kmax=3, rate=100.0, estimator=True, estimator_bandwidth=4.0,
             first_interval="update", discretization="rk4"),
    Scenario(plant="rigid", offset_free=True, rate=50.0),
    Scenario(preset="offset-free"),
], ids=["defaults", "estimator", "offset-free", "preset"])
@pytest.mark.parametrize("name", ["cgmres", "improved", "smc", "ipopt"])
def test_track_and_sweep_build_the_same_controller(flight, name):
    """The same scenario gives equal ControllerConfigs (hence equal controller settings) in track and sweep,
    whatever mass the track plant flies (reference: the configuration of the sweep, which never knew it)."""
    track, sweep = _track_and_sweep_configs(flight, name, mass_scale=1.3, inertia_scale=0.8)
    assert track == sweep
    assert track.settings() == sweep.settings()


def test_track_estimator_drag_comes_from_the_nominal_plant():
    """At mass-scale 1.3 on rotorpy, the filter's drag is the nominal plant's (0.249 N·s/m on x, y),
    not the true plant's (0.284): reference estimator_for_plant of each plant."""
    pytest.importorskip("rotorpy")
    settings = TrackSettings.from_keys(plant="rotorpy", controller="cgmres", estimator=True, rate=100.0,
                                       estimator_bandwidth=4.0, mass_scale=1.3)
    got = settings.controller_config("cgmres").estimator
    nominal = estimator_for_plant(settings.flight.make_plant(), 4.0)
    true = estimator_for_plant(settings.make_plant(), 4.0)
    assert got == nominal
    assert got.drag[0] == pytest.approx(0.2495, abs=5e-4) and true.drag[0] == pytest.approx(0.2844, abs=5e-4)
    assert settings.make_plant().params == VehicleParams().scaled(1.3, 1.0)  # the plant that flies is the true one


def test_track_and_sweep_controllers_agree_on_rotorpy_with_mass_mismatch():
    """``track --plant rotorpy --mass-scale 1.3 --estimator`` and the sweep of that scenario build the same
    controller: equal configurations, equal describe(), and the nominal drag 0.249."""
    pytest.importorskip("rotorpy")
    flight = Scenario(plant="rotorpy", rate=100.0, estimator=True, estimator_bandwidth=4.0,
                      rotorpy={"rotorpy_wind": "constant"})
    track, sweep = _track_and_sweep_configs(flight, "cgmres", mass_scale=1.3)
    assert track == sweep
    assert track.estimator.drag[0] == pytest.approx(0.2495, abs=5e-4)
    a = build_controller(flight, "cgmres")
    b = TrackSettings(controller="cgmres", flight=flight, mass_scale=1.3).make_controller("cgmres")
    assert a.describe() == b.describe()


def test_preset_filter_comes_from_the_nominal_plant():
    """The preset's filter and model drag, too, are the nominal plant's whatever the true mass."""
    pytest.importorskip("rotorpy")
    flight = Scenario(plant="rotorpy", preset="offset-free")
    config = TrackSettings(controller="cgmres", flight=flight, mass_scale=1.3).controller_config("cgmres")
    assert config.model_drag == tuple(estimator_for_plant(flight.make_plant(), 4.0).drag)


def test_scenario_validation_names_the_field():
    for kwargs, field in ((dict(horizon=0), "Scenario.horizon"), (dict(rate=5.0), "Scenario.rate"),
                          (dict(rate=300.0), "Scenario.rate"), (dict(estimator=True, offset_free=True),
                                                                  "Scenario.estimator"),
                          (dict(preset="offset-free", rate=50.0), "Scenario.rate"),
                          (dict(rotorpy={"rotorpy_wind": "dryden"}), "Scenario.rotorpy_wind"),
                          (dict(rotorpy={"gale": 1}), "Scenario.rotorpy"), (dict(duration=0.0), "Scenario.duration")):
        with pytest.raises(FieldError) as info:
            Scenario(**kwargs)
        assert info.value.field == field and str(info.value).startswith(field), (kwargs, str(info.value))
    assert dict(Scenario().rotorpy)["vehicle"] == "paper"
    assert Scenario(rate=100.0).update_period == 0.01 and Scenario(preset="offset-free").update_period == 0.01


def test_track_keys_errors_name_the_key():
    """TrackSettings.from_keys reports a scenario's error under its track key (the command line's option)."""
    for keys, key in ((dict(N=0), "N"), (dict(rate=300.0), "rate"), (dict(plant="rigid", rotorpy_wind="dryden"),
                                                                    "rotorpy_wind"), (dict(nope=1), "nope")):
        with pytest.raises(SettingError) as info:
            TrackSettings.from_keys(**keys)
        assert info.value.key == key, (keys, str(info.value))
    assert TrackSettings().flight.duration == 30.0 and TrackSettings.from_keys().to_dict() == TrackSettings().to_dict()


def test_controller_config_rejects_plant_controllers():
    with pytest.raises(ValueError, match="se3"):
        controller_config(Scenario(), "se3")


def test_sweep_spec_round_trips_its_dict():
    spec = SweepSpec(controllers=("cgmres", "smc"), runs=3, seed=4,
                     flight=Scenario(horizon=5, kmax=3, duration=6.0, rate=100.0, estimator=True,
                                     estimator_bandwidth=4.0))
    assert SweepSpec.from_dict(spec.to_dict()) == spec
