"""The Table 1 benchmark library (quadmpc.experiments.bench): rows, ratios, deadlines, files."""

from __future__ import annotations

import json
import math

import pytest

from quadmpc.experiments.bench import (
    PAPER_TABLE1_US,
    PEERS_US,
    BenchSettings,
    machine_info,
    render_markdown,
    report_json,
    run_bench,
    write_json,
    write_markdown,
)
from quadmpc.experiments.scenario import Scenario


def _flight(**fields):
    """The bench's scenario (the point-mass plant) with ``fields`` changed."""
    return Scenario(plant="pointmass", **fields)

ROW_KEYS = {
    "controller", "N", "kmax", "median_us", "p95_us", "p99_us", "p999_us", "max_us", "kernel_median_us",
    "n_updates", "rmse_after_5s_m", "ratio_to_ipopt", "over_deadline",
}  # fmt: skip


@pytest.fixture(scope="module")
def report():
    """improved and ipopt at N = 5, 6 s flights (so that RMSE after 5 s exists), two repeats."""
    settings = BenchSettings(horizons=(5,), controllers=("improved", "ipopt"), flight=_flight(duration=6.0), repeat=2,
                             deadline_us=500.0)
    seen = []
    rep = run_bench(settings, on_row=seen.append)
    assert [r["controller"] for r in seen] == ["improved", "ipopt"]
    return rep


def test_rows_have_the_table_fields(report):
    assert [(r["controller"], r["N"]) for r in report.rows] == [("improved", 5), ("ipopt", 5)]
    for row in report.rows:
        assert ROW_KEYS <= set(row)
        assert row["n_updates"] == 2 * 60  # repeats pooled
        assert 0 < row["median_us"] <= row["p95_us"] <= row["p99_us"] <= row["p999_us"] <= row["max_us"]
        assert row["kernel_median_us"] > 0
        assert row["status"] == "ok"
        assert 0 < row["rmse_after_5s_m"] < 0.05
        assert 0.0 <= row["over_deadline"] <= 1.0
    improved, ipopt = report.rows
    assert improved["kmax"] == 5 and ipopt["kmax"] is None
    assert improved["paper_us"] == PAPER_TABLE1_US["improved C/GMRES (paper)"][5]
    assert ipopt["paper_us"] == PAPER_TABLE1_US["Hamiltonian NMPC (paper)"][5]


def test_ratio_to_ipopt_is_measured_in_the_same_run(report):
    """Reference: ipopt's median of the same report (pytest.approx default, 1e-6 relative); the fused
    update costs < 0.2 of a converged IPOPT solve (docs/experiments.md, Table 1, measures 0.003)."""
    improved, ipopt = report.rows
    assert ipopt["ratio_to_ipopt"] == pytest.approx(1.0)
    assert improved["ratio_to_ipopt"] == pytest.approx(improved["median_us"] / ipopt["median_us"])
    # The fused C/GMRES update is far cheaper than a converged IPOPT solve.
    assert improved["ratio_to_ipopt"] < 0.2


def test_ratio_is_null_without_ipopt():
    rep = run_bench(BenchSettings(horizons=(5, 10), controllers=("improved",), flight=_flight(duration=0.5), repeat=1))
    assert [r["N"] for r in rep.rows] == [5, 10]
    assert all(r["ratio_to_ipopt"] is None and r["over_deadline"] is None for r in rep.rows)
    assert all(r["rmse_after_5s_m"] is None for r in rep.rows)  # flight shorter than 5 s


def test_updates_set_the_flight_length_and_deadline_share():
    rep = run_bench(BenchSettings(horizons=(5,), controllers=("improved",), updates=25, repeat=1,
                                  deadline_us=1e-3))
    (row,) = rep.rows
    assert row["n_updates"] == 25
    assert row["over_deadline"] == 1.0  # nothing runs in a nanosecond


def test_json_and_markdown_files(report, tmp_path):
    write_json(report, tmp_path / "b.json")
    write_markdown(report, tmp_path / "b.md")
    doc = json.loads((tmp_path / "b.json").read_text())
    assert set(doc) >= {"machine", "rows", "settings", "paper_us", "peers_us"}
    for key in ("cpu", "cores", "python", "casadi", "numpy", "compiler", "date"):
        assert key in doc["machine"]
    assert doc["rows"] == [json.loads(json.dumps(r)) for r in report.rows]
    assert doc["peers_us"]["acados SQP-RTI (solver)"]["10"] == PEERS_US["acados SQP-RTI (solver)"][10]
    md = (tmp_path / "b.md").read_text()
    assert md == render_markdown(report)
    assert "| improved | 5 | 5 |" in md and "| ipopt | 5 | – |" in md
    assert "over 500 µs" in md and "acados SQP-RTI" in md


def test_machine_info_identifies_this_machine_and_software():
    """Reference: the sources machine_info documents (/proc/cpuinfo, os, platform, the packages, the toolchain)."""
    import datetime
    import os
    import platform

    import casadi
    import numpy as np

    from quadmpc.engine.codegen import Toolchain

    before = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
    info = machine_info()
    after = datetime.datetime.now(datetime.timezone.utc)
    with open("/proc/cpuinfo", encoding="utf-8") as fh:
        models = [line.split(":", 1)[1].strip() for line in fh if line.lower().startswith("model name")]
    assert info["cpu"] == models[0]
    assert info["cores"] == os.cpu_count()
    assert info["cores_available"] == len(os.sched_getaffinity(0)) and 1 <= info["cores_available"] <= info["cores"]
    assert info["platform"] == platform.platform()
    assert info["python"] == platform.python_version()
    assert (info["casadi"], info["numpy"]) == (casadi.__version__, np.__version__)
    assert info["compiler"] == Toolchain().identity  # the compiler the kernels are built with
    stamp = datetime.datetime.fromisoformat(info["date"])
    assert stamp.utcoffset() == datetime.timedelta(0) and before <= stamp <= after


def test_markdown_states_the_machine_of_the_run(report):
    md = render_markdown(report)
    m = report.machine
    assert f"Machine: {m['cpu']}, {m['cores']} cores ({m['cores_available']} available)" in md


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(horizons=()), "horizons"),
        (dict(horizons=(0,)), r"horizons\[0\] must be an integer in \[1, 500\]"),
        (dict(horizons=(501,)), r"horizons\[0\] must be an integer in \[1, 500\]"),
        (dict(horizons=(5, 5)), "repeated items"),
        (dict(horizons=5), "horizons must be a sequence"),
        (dict(flight=lambda: _flight(kmax=True)), "kmax"),
        (dict(horizons=(5,), flight=lambda: _flight(kmax=16)), "kmax"),
        (dict(controllers=("bogus",)), "controllers"),
        (dict(controllers=("ipopt", "ipopt")), "controllers"),
        (dict(repeat=0), "repeat"),
        (dict(flight=lambda: _flight(duration=0.01)), "duration"),
        (dict(flight=lambda: Scenario(plant="submarine")), "plant"),
        (dict(flight=lambda: _flight(horizon=7)), "horizon"),
        (dict(flight=(("plant", "rigid"),)), "flight"),
        (dict(updates=0), "updates"),
        (dict(deadline_us=-1.0), "deadline_us"),
        (dict(deadline_us=math.inf), "deadline_us"),
    ],
)
def test_settings_validation(kwargs, fragment):
    # A scenario is built inside pytest.raises: its own errors (plant, kmax) are the bench's too.
    with pytest.raises(ValueError, match=fragment):
        BenchSettings(**{key: value() if callable(value) else value for key, value in kwargs.items()})


def test_kmax_limit_ignored_without_gmres_controllers():
    assert BenchSettings(horizons=(5,), controllers=("ipopt", "smc"), flight=_flight(kmax=40)).flight.kmax == 40


def test_settings_hold_the_scenario_each_run_flies_with_its_n():
    """The bench's runs fly its Scenario with their N (duration left open), built through build_controller;
    the report's settings keep the keys of the flat settings, the scenario's other options only when set."""
    settings = BenchSettings(horizons=(5, 10), controllers=("smc",), flight=_flight(dt=0.05, kmax=3))
    assert settings.flight.duration == 30.0 and settings.flight_time == 30.0  # BENCH_DURATION
    assert settings.scenario(10) == Scenario(plant="pointmass", horizon=10, kmax=3, dt=0.05)
    doc = settings.to_dict()
    assert list(doc) == ["horizons", "kmax", "controllers", "duration", "repeat", "plant", "dt", "updates",
                         "deadline_us", "rotorpy", "flight_time_s"]
    assert (doc["kmax"], doc["dt"], doc["plant"]) == (3, 0.05, "pointmass")
    fast = BenchSettings(controllers=("smc",), updates=40, flight=_flight(rate=100.0, discretization="rk4"))
    assert fast.flight_time == pytest.approx(0.4)  # updates x the update period 1/rate
    assert {k: fast.to_dict()[k] for k in ("rate", "discretization")} == {"rate": 100.0, "discretization": "rk4"}
    assert "preset" not in fast.to_dict()


def _row(controller, N, median_us):
    return {"controller": controller, "N": N, "median_us": median_us}


def test_timing_warnings_name_a_loaded_machine_and_an_inconsistent_controller():
    """Reference: the rule of timing_warnings (load > CPUs − 1 + slack; a median halving as N grows)."""
    from quadmpc.experiments.bench import LOAD_SLACK, MONOTONE_SHARE, timing_warnings

    quiet = {"cores_available": 2, "load_average": {"start": 0.4, "end": 1.2}}
    rows = [_row("improved", 5, 2.0), _row("improved", 10, 2.7), _row("improved", 15, 3.4), _row("ipopt", 5, None)]
    assert timing_warnings(quiet, rows) == ()
    loaded = {"cores_available": 2, "load_average": {"start": 0.4, "end": 1 + LOAD_SLACK + 0.01}}
    (warning,) = timing_warnings(loaded, rows)
    assert "loaded" in warning and "2 CPU(s)" in warning
    # The case: improved-python 5938 µs at N = 5, 1180 µs at N = 15 in one run.
    odd = [_row("improved-python", 5, 5938.0), _row("improved-python", 15, 1180.0)]
    assert 1180.0 < MONOTONE_SHARE * 5938.0
    (warning,) = timing_warnings(quiet, odd)
    assert "improved-python" in warning and "N = 5" in warning and "N = 15" in warning
    assert timing_warnings({"cores": 1, "load_average": {"start": None, "end": None}}, rows) == ()


def test_report_carries_the_load_and_its_warnings(report):
    """The run records the load at its start and end; JSON and Markdown carry the warnings (reference: the report)."""
    load = report.machine["load_average"]
    assert set(load) == {"start", "end"}
    data = json.loads(report_json(report))
    assert data["warnings"] == list(report.warnings) and data["machine"]["load_average"] == load
    for w in report.warnings:
        assert w in render_markdown(report)
