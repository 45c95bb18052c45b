"""Runs too large for memory are refused before any work, with the estimate and the limit.

The limit comes from ``QUADMPC_MEMORY_LIMIT`` here (a few MiB or KiB), so no
test allocates more than a short flight does. Also: the pre-flight check of
a long flight samples a bounded number of instants, and a sweep whose
scheduler cannot be reached is refused at once, leaving nothing behind.
"""

from __future__ import annotations

import socket
import time
from pathlib import Path

import numpy as np
import pytest

from quadmpc.cli import cli
from quadmpc.engine.memory import (
    MEMORY_LIMIT_ENV,
    MemoryLimit,
    MemoryLimitError,
    check_memory,
    format_bytes,
    memory_limit,
    parse_bytes,
    run_bytes,
    updates_of,
)
from quadmpc.experiments import footprint
from quadmpc.experiments.config import SettingError, TrackSettings
from quadmpc.experiments.scenario import Scenario
from quadmpc.experiments.sweep import SchedulerUnreachable, connect_scheduler, run_sweep
from quadmpc.experiments.sweep_spec import SweepSpec
from quadmpc.experiments.track import PREFLIGHT_POINTS, _preflight_times, preflight


def _closed_port() -> int:
    """A loopback port nothing listens on (bound, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ------------------------------------------------------------------ the limit
@pytest.mark.parametrize("text, expected", [
    ("8GiB", 8 * 1024**3), ("8G", 8 * 1024**3), ("500M", 500 * 1024**2), ("2.5 k", 2560), ("1e9", 10**9),
    ("3MB", 3 * 10**6), ("4096", 4096),
])
def test_sizes_parse_with_binary_and_decimal_units(text, expected):
    assert parse_bytes(text) == expected


@pytest.mark.parametrize("text", ["", "lots", "8 parsecs", "-5G", "0", "1e999"])
def test_a_malformed_limit_names_the_variable(text):
    with pytest.raises(ValueError, match=MEMORY_LIMIT_ENV):
        parse_bytes(text)


def test_the_limit_is_the_variable_else_half_the_available_memory(monkeypatch):
    assert memory_limit({MEMORY_LIMIT_ENV: "64M"}) == MemoryLimit(64 * 1024**2, MEMORY_LIMIT_ENV)
    monkeypatch.setattr("quadmpc.engine.memory.available_memory", lambda: 8 * 1024**3)
    default = memory_limit({})
    assert default.bytes == 4 * 1024**3 and "half of the 8 GiB available" in default.source
    assert MEMORY_LIMIT_ENV in default.source  # says how to change it
    assert memory_limit({MEMORY_LIMIT_ENV: "25%"}).bytes == 2 * 1024**3
    with pytest.raises(ValueError, match=MEMORY_LIMIT_ENV):
        memory_limit({MEMORY_LIMIT_ENV: "150%"})
    monkeypatch.setattr("quadmpc.engine.memory.available_memory", lambda: None)
    assert memory_limit({}).bytes is None  # unknown: no limit rather than a guess


def test_a_run_over_the_limit_is_refused_with_the_estimate_and_the_limit():
    limit = MemoryLimit(1024**3, "a test limit")
    check_memory(1024**3, "track", "--duration", limit)  # at the limit: accepted
    with pytest.raises(MemoryLimitError) as info:
        check_memory(3 * 1024**3, "track", "--duration or --rate", limit)
    assert str(info.value) == ("track needs ~3 GiB of memory, the limit is 1 GiB (a test limit); "
                               "lower --duration or --rate")
    assert info.value.field == "duration" and info.value.needed == 3 * 1024**3
    check_memory(10**15, "track", "--duration", MemoryLimit(None, "unknown"))


def test_format_and_counts():
    assert format_bytes(512) == "512 B"
    assert format_bytes(7.45 * 1024**3) == "7.45 GiB"
    assert format_bytes(300 * 1024**2) == "300 MiB"
    assert updates_of(30.0, 0.1) == 300  # 30 / 0.1 = 299.99999999999994
    assert updates_of(30.05, 0.1) == 301
    assert updates_of(1e-3, 0.1) == 1
    assert run_bytes(10, 100.0, inner_steps=100, per_inner_step=2.0, fixed=5.0) == 5 + 10 * (100 + 200)
    with pytest.raises(ValueError, match="per_update"):
        run_bytes(10, -1.0)


# --------------------------------------------------------------- the estimates
def test_the_estimate_grows_with_duration_rate_and_what_is_recorded():
    base = footprint.track_bytes(TrackSettings())
    assert footprint.track_bytes(TrackSettings.from_keys(duration=300.0)) == pytest.approx(10 * base, rel=0.01)
    assert footprint.track_bytes(TrackSettings.from_keys(rate=100.0)) == pytest.approx(10 * base, rel=0.01)
    assert footprint.track_bytes(TrackSettings.from_keys(compare=("ipopt",))) > 1.1 * base
    assert footprint.track_bytes(TrackSettings.from_keys(estimator=True)) > base
    # The rotorpy plant's Dryden gust is drawn per 1 ms inner step: 100 per update at 10 Hz.
    windy = footprint.flight_bytes(Scenario(plant="rotorpy", rotorpy={"rotorpy_wind": "dryden"}), "improved", 30.0)
    calm = footprint.flight_bytes(Scenario(plant="rotorpy"), "improved", 30.0)
    assert windy.flying - calm.flying == 300 * 100 * footprint.GUST_PER_INNER_STEP
    # rotorpy's SE3 controller updates at the inner rate.
    assert footprint.flight_bytes(Scenario(plant="rotorpy"), "se3", 30.0).updates == 30_000


def test_the_estimate_covers_what_a_flight_keeps():
    """KEPT_PER_UPDATE is at least the bytes of a finished flight's arrays and records, per update."""
    from quadmpc.experiments.track import fly

    settings = TrackSettings.from_keys(plant="pointmass", controller="smc", duration=20.0)
    result = fly(settings, "smc")
    arrays = [getattr(result, name) for name in ("t", "x", "u", "thrust", "torque", "euler_d", "f_ext", "ref_p",
                                                 "ref_v", "ref_a", "ref_yaw")]
    kept = sum(a.nbytes for a in arrays) + sum(a.nbytes for a in result.records.as_dict().values())
    assert kept / len(result.t) <= footprint.KEPT_PER_UPDATE


def test_the_sweep_counts_the_runs_flying_at_once():
    spec = SweepSpec(controllers=("improved",), scenario="nominal", runs=2, flight=Scenario(duration=30.0))
    one = footprint.sweep_bytes(spec, 1)
    assert footprint.sweep_bytes(spec, 4) == 4 * one
    assert footprint.sweep_bytes(spec, None) == 0  # an external scheduler's workers are not this machine


# ---------------------------------------------------------------- the commands
@pytest.mark.parametrize("args, option", [
    (["track", "--duration", "1000000", "--out", "o"], "--duration"),
    (["track", "--rate", "1000", "--duration", "1000", "--out", "o"], "--duration"),
    (["bench", "--duration", "1000000", "--out", "o"], "--duration"),
    (["bench", "--updates", "100000000", "--controllers", "smc", "--out", "o"], "--updates"),
    (["compare", "--duration", "100000", "--out", "o"], "--duration"),
    (["sweep", "--duration", "1000000", "--serial", "--out", "o"], "--duration"),
    (["example", "cartpole", "--duration", "10000", "--out", "o"], "--duration"),
])
def test_a_run_too_large_for_memory_is_refused_before_any_work(runner, tmp_path, monkeypatch, args, option, one_line_error):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(tmp_path / "build"))
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "4M")
    t0 = time.perf_counter()
    result = runner.invoke(cli, args)
    assert result.exit_code == 2, result.output
    message = one_line_error(result)
    assert option in message and "needs ~" in message and "the limit is 4 MiB (QUADMPC_MEMORY_LIMIT)" in message
    assert time.perf_counter() - t0 < 10.0  # no flight, no build (generous: the CI machine is shared)
    assert list(tmp_path.iterdir()) == []  # nothing built, nothing written


def test_a_default_run_fits_a_modest_limit(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "64M")
    result = runner.invoke(cli, ["track", "--plant", "pointmass", "--controller", "smc", "--duration", "2",
                                 "--no-progress", "--out", "o"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "o" / "summary.json").is_file()


def test_a_malformed_limit_is_named(runner, tmp_path, monkeypatch, one_line_error):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "lots")
    result = runner.invoke(cli, ["track", "--out", "o"])
    assert result.exit_code == 2
    assert MEMORY_LIMIT_ENV in one_line_error(result)


# ---------------------------------------------------------------- the pre-flight
def test_preflight_of_a_long_flight_samples_a_bounded_number_of_instants(monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "1000T")  # the check under test here is the reference's
    settings = TrackSettings.from_keys(duration=1e6, rate=1000.0)
    times = _preflight_times(settings)
    assert len(times) <= PREFLIGHT_POINTS
    assert times[0] == 0.0 and times[-1] == pytest.approx(1e6)
    assert np.allclose(times * 1000.0, np.round(times * 1000.0))  # controller instants k·Δt
    t0 = time.perf_counter()
    preflight(settings, settings.validate())
    assert time.perf_counter() - t0 < 5.0
    short = TrackSettings()
    assert np.array_equal(_preflight_times(short), 0.1 * np.arange(301))  # a usual flight: every instant


def test_preflight_refuses_a_flight_over_the_limit_as_a_duration_error(monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "100K")
    settings = TrackSettings()
    with pytest.raises(SettingError) as info:
        preflight(settings, settings.validate())
    assert info.value.key == "duration" and "1 flight of 300 updates" in str(info.value)


# ---------------------------------------------------------------- the scheduler
def test_an_unreachable_scheduler_is_refused_at_once_and_nothing_is_created(tmp_path):
    address = f"tcp://127.0.0.1:{_closed_port()}"
    spec = SweepSpec(controllers=("smc",), scenario="nominal", runs=1, flight=Scenario(duration=1.0))
    t0 = time.perf_counter()
    with pytest.raises(SchedulerUnreachable, match="cannot reach the Dask scheduler"):
        run_sweep(spec, tmp_path / "out", scheduler=address)
    assert time.perf_counter() - t0 < 5.0
    assert not (tmp_path / "out").exists()
    with pytest.raises(SchedulerUnreachable, match="not-a-port|port"):
        connect_scheduler("tcp://127.0.0.1:not-a-port", timeout=1.0)


def test_the_cli_refuses_an_unreachable_scheduler_in_one_line(runner, tmp_path, monkeypatch, one_line_error):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(cli, ["sweep", "--scheduler", f"tcp://127.0.0.1:{_closed_port()}", "--out", "o"])
    assert result.exit_code == 1
    assert "cannot reach the Dask scheduler" in one_line_error(result)
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_over_the_limit_creates_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "100K")
    spec = SweepSpec(controllers=("smc",), scenario="nominal", runs=1, flight=Scenario(duration=100.0))
    with pytest.raises(MemoryLimitError, match="one run at a time"):
        run_sweep(spec, tmp_path / "out", serial=True)
    assert not Path(tmp_path / "out").exists()
