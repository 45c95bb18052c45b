"""Named configurations (quadmpc.quadrotor.presets) and the ζ_aux gains of a ControllerConfig."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.estimation import OffsetFreeController, estimator_for_plant
from quadmpc.quadrotor.params import PAPER_Q
from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.names import PRESET_NAMES
from quadmpc.quadrotor.presets import OFFSET_FREE, preset_config, preset_fields
from quadmpc.quadrotor.references import Circle
from quadmpc.quadrotor.sim import simulate
from quadmpc.quadrotor.aux_law import SmcSettings


def test_offset_free_preset_fields_on_the_rigid_plant():
    plant = RigidBodyPlant()
    c = preset_config("offset-free", plant)
    assert (c.name, c.rate, c.discretization, c.first_interval, c.rho) == ("cgmres", 100.0, "rk4", "update", 1.0)
    assert c.Q == (400.0, 400.0, 1280.0) + tuple(PAPER_Q[3:])
    assert c.smc_gains == SmcSettings(k1=6.0, k2=7.0)
    assert c.estimator == estimator_for_plant(plant, 4.0)
    assert c.model_drag == (0.0, 0.0, 0.0)  # the own plant has no drag
    assert preset_config("offset-free", plant, name="improved").name == "improved"
    assert preset_config("offset-free", plant, reference=Circle(radius=1.5)).reference == Circle(radius=1.5)
    assert preset_fields("offset-free")["estimator_bandwidth"] == 4.0
    assert set(OFFSET_FREE) <= {f.name for f in dataclasses.fields(ControllerConfig)}


def test_offset_free_preset_on_rotorpy_carries_the_rotor_drag():
    pytest.importorskip("rotorpy")
    from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant

    c = preset_config("offset-free", RotorpyPlant())
    # rotorpy's H-force at hover, 4 ω_hover (k_d, k_d, k_z) (quadmpc.quadrotor.estimation.rotor_drag_coefficients); 1e-4 N·s/m
    np.testing.assert_allclose(c.model_drag, (0.2495, 0.2495, 0.4864), rtol=0, atol=1e-4)
    assert c.model_drag == tuple(c.estimator.drag)
    assert c.settings().model_drag  # the kernel is described with the drag term
    assert not preset_config("offset-free", RigidBodyPlant()).settings().model_drag


def test_unknown_preset_is_rejected():
    for call in (lambda: preset_config("fast", RigidBodyPlant()), lambda: preset_fields("fast")):
        with pytest.raises(ValueError, match="^preset must be one of 'offset-free', got 'fast'"):
            call()
    assert PRESET_NAMES == ("offset-free",)


def test_smc_gains_reach_the_aux_law_and_smc():
    gains = SmcSettings(k1=6.0, k2=7.0)
    assert ControllerConfig(name="improved", smc_gains=gains).settings().smc == gains
    assert ControllerConfig(name="smc", smc_gains=gains).settings().gains == gains
    assert ControllerConfig(name="improved").settings().smc == SmcSettings()
    with pytest.raises(ValueError, match="^smc_gains must be None or a SmcSettings"):
        ControllerConfig(name="improved", smc_gains={"k1": 6.0})
    with pytest.raises(ValueError, match="not 'ipopt'"):
        ControllerConfig(name="ipopt", smc_gains=gains)


def test_preset_flies_offset_free_on_the_exact_point_mass():
    """The preset on the exact point mass (no lag, no drag): the filter's estimate stays at rounding level
    (reference: 0, tolerance 1e-9 m/s²) and it tracks the lissajous (RMSE after 5 s over a 10 s flight < 1 mm;
    measured 0.54 mm, the tail of the approach from the paper's start; estimate measured 1.7e-14 m/s²)."""
    plant = PointMassPlant()
    c = preset_config("offset-free", plant)
    ctrl = make_controller(c)
    assert isinstance(ctrl, OffsetFreeController)
    res = simulate(ctrl, c.reference, PointMassPlant(outer_dt=c.update_period).compile(), duration=10.0)
    assert res.status.value == "ok"
    assert np.max(np.abs(ctrl.estimates())) < 1e-9
    assert res.metrics()["rmse_after_5s_m"] < 1e-3


def test_track_preset_builds_the_preset_config_of_the_nominal_plant():
    """TrackSettings.from_keys(preset=...) (``quadmpc track --preset``): the C/GMRES controllers get exactly
    preset_config of the nominal plant (reference: preset_config called directly; the mass error of
    mass_scale is not told to the controller), a compared smc flies at the preset's rate, and the
    settings the preset sets itself are rejected beside it, naming them."""
    from quadmpc.experiments.config import SettingError, TrackSettings

    settings = TrackSettings.from_keys(controller="cgmres", compare=("smc",), preset="offset-free", mass_scale=1.2)
    reference = settings.reference()
    got = settings.controller_config("cgmres", reference)
    want = preset_config("offset-free", RigidBodyPlant(outer_dt=0.01), name="cgmres", reference=reference)
    assert got == want
    assert settings.flight.update_period == pytest.approx(0.01, rel=1e-15)
    assert settings.make_plant().outer_dt == pytest.approx(0.01, rel=1e-15)
    smc = settings.controller_config("smc", reference)
    assert smc.rate == OFFSET_FREE["rate"] and smc.estimator is None
    for key, value in (("rate", 50.0), ("estimator", True), ("discretization", "rk4"), ("offset_free", True),
                       ("first_interval", "update"), ("estimator_bandwidth", 2.0)):
        with pytest.raises(SettingError, match=f"^{key}: the preset 'offset-free' sets it itself") as info:
            TrackSettings.from_keys(controller="cgmres", preset="offset-free", **{key: value})
        assert info.value.key == key
    with pytest.raises(SettingError, match="preset"):
        TrackSettings.from_keys(preset="fast")


def test_track_preset_from_the_command_line(track_cli):
    """`quadmpc track --preset offset-free` flies the preset (reference: the settings echoed in the JSON
    summary, status ok and the preset's 100 Hz: 300 updates in 3 s, where the paper's 10 Hz gives 30) and
    `--preset` beside `--rate` is a usage error naming --rate."""
    summary = track_cli.run("--plant", "pointmass", "--controller", "cgmres", "--preset", "offset-free", "--duration", "3")
    assert summary["settings"]["preset"] == "offset-free" and summary["status"] == "ok"
    assert summary["n_updates"] == 300
    track_cli.usage_error("--preset", "offset-free", "--rate", "50", needle="--rate")


def test_every_track_key_has_its_option():
    """A configuration-file key of track without a click option would crash merge_config (KeyError, as
    `preset` did); reference: the two key lists, equal but for trajectory_params (a table of the file,
    merged apart, no option)."""
    from quadmpc.cli.configfile import TRACK_PARAMS
    from quadmpc.experiments.config import TRACK_KEYS

    assert set(TRACK_PARAMS) == set(TRACK_KEYS) - {"trajectory_params"}
