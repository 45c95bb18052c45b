"""The settings of ``quadmpc compare`` (quadmpc.experiments.compare): the Scenario every run flies."""

from __future__ import annotations

import pytest

from quadmpc.experiments.compare import COMPARE_DURATION, EXPERIMENTS, CompareSettings
from quadmpc.experiments.config import SettingError
from quadmpc.experiments.scenario import Scenario


def test_every_run_flies_the_scenario_with_its_own_n_and_kmax():
    settings = CompareSettings(quick=True, experiments=("grid",), flight=Scenario(plant="pointmass", dt=0.05))
    assert Scenario().duration is None and CompareSettings().flight.duration == COMPARE_DURATION == 30.0
    (grid,) = settings.selected
    for run in grid.runs:
        track = settings.run_settings(grid, run)
        assert track.controller == run.controller and track.wind == grid.wind == "none"
        assert track.flight == Scenario(plant="pointmass", dt=0.05, horizon=run.horizon, kmax=run.kmax,
                                        duration=settings.flight_time)
    assert settings.flight_time == 4.0  # quick


def test_settings_keep_the_keys_of_the_flat_settings():
    doc = CompareSettings(flight=Scenario(plant="pointmass", duration=12.0)).to_dict()
    assert list(doc) == ["duration", "plant", "quick", "wind_model", "experiments", "rotorpy", "flight_time_s",
                         "gust_times_s"]
    assert (doc["duration"], doc["plant"], doc["gust_times_s"]) == (12.0, "pointmass", [10.0])
    assert CompareSettings(flight=Scenario(rate=50.0)).to_dict()["rate"] == 50.0  # set: reported


@pytest.mark.parametrize("flight, match", [
    (Scenario(horizon=5), r"^CompareSettings.flight.horizon: each run of an experiment sets its own \(leave it at 10\), got 5$"),
    (Scenario(kmax=3), r"^CompareSettings.flight.kmax: each run .* got 3$"),
    (Scenario(duration=0.5), r"^CompareSettings.flight.duration must be a finite number in \[1, 100000\] s, got 0.5$"),
])
def test_fields_the_runs_set_or_out_of_range_are_rejected(flight, match):
    with pytest.raises(ValueError, match=match):
        CompareSettings(flight=flight)


def test_a_scenario_one_run_cannot_fly_fails_before_anything_flies():
    """offset_free is for the C/GMRES controllers: the nominal experiment's ipopt run cannot fly it."""
    with pytest.raises(SettingError, match=r"offset_free is available for .*not 'ipopt' \(the run ipopt N=10 of nominal\)"):
        CompareSettings(flight=Scenario(offset_free=True))
    gusts = CompareSettings(experiments=("gust_small",), flight=Scenario(offset_free=True))  # no ipopt run there
    assert [e.key for e in gusts.selected] == ["gust_small"] and gusts.selected[0] is EXPERIMENTS[3]
