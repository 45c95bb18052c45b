"""Tests of quadmpc.experiments.sweep: specs, seeds, records, resume, and a real Dask cluster.

The Dask test starts a ``distributed.LocalCluster`` of 2 worker processes,
runs 2 controllers × 2 runs of the gust storm for 6 s on the point mass
(``smc`` and ``improved`` at N = 5) through ``run_sweep(scheduler=...)`` and
checks the records against the same runs done serially in this process. The
runs are deterministic, so status, fallbacks and bound violations must be
equal and the RMSEs equal to 1e-12 m.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quadmpc.engine import native
from quadmpc.experiments.scenario import Scenario
from quadmpc.experiments.sweep import RECORD_KEYS, run_one, run_sweep
from quadmpc.experiments.sweep_report import SweepResult, aggregate, plot_rmse_distribution
from quadmpc.experiments.sweep_spec import RunSpec, SweepSpec, expand, run_seed

SPEC = SweepSpec(controllers=("smc", "improved"), scenario="gust-storm", runs=2, seed=11,
                 flight=Scenario(duration=6.0, horizon=5, kmax=5, plant="pointmass"))
TOL = 1e-12  # m, deterministic runs
NUMBERS = ("rmse_m", "rmse_after_5s_m", "max_error_m", "fallback_rate")


def _close(a, b, tol=TOL):
    if a is None or b is None:
        return a is None and b is None
    return abs(float(a) - float(b)) <= tol


def _assert_same_records(got, want):
    assert len(got) == len(want)
    for g, w in zip(got, want):
        for key in ("controller", "index", "seed", "status", "message", "fallbacks", "bound_violations"):
            assert g[key] == w[key], (key, g, w)
        for key in NUMBERS:
            assert _close(g[key], w[key]), (key, g[key], w[key])


def _assert_same_aggregate(a, b):
    assert a["controllers"].keys() == b["controllers"].keys()
    for name in a["controllers"]:
        x, y = a["controllers"][name], b["controllers"][name]
        assert (x["runs"], x["successes"], x["success_rate"]) == (y["runs"], y["successes"], y["success_rate"])
        for key in ("median", "p90", "worst"):
            assert _close(x["rmse_after_5s_m"][key], y["rmse_after_5s_m"][key])
        assert _close(x["fallback_rate_mean"], y["fallback_rate_mean"])
        assert x["failures"] == y["failures"]


# ---------------------------------------------------------------------- specs
def test_spec_validation_names_the_field():
    with pytest.raises(ValueError, match="controllers"):
        SweepSpec(controllers=("pid",))
    with pytest.raises(ValueError, match="controllers"):
        SweepSpec(controllers="smc")
    with pytest.raises(ValueError, match="distinct"):
        SweepSpec(controllers=("smc", "smc"))
    with pytest.raises(ValueError, match="scenario"):
        SweepSpec(scenario="meteor")
    with pytest.raises(ValueError, match="runs"):
        SweepSpec(runs=0)
    with pytest.raises(ValueError, match="seed"):
        SweepSpec(seed=-1)
    with pytest.raises(ValueError, match="duration"):
        SweepSpec(flight=Scenario(duration=-3.0))
    with pytest.raises(ValueError, match="kmax"):
        SweepSpec(flight=Scenario(horizon=2, kmax=7))
    with pytest.raises(ValueError, match="plant"):
        SweepSpec(flight=Scenario(plant="boat"))
    with pytest.raises(ValueError, match="flight.dt"):
        SweepSpec(flight=Scenario(dt=0.05))
    with pytest.raises(ValueError, match="flight.rotorpy_seed"):
        SweepSpec(flight=Scenario(plant="rotorpy", rotorpy={"rotorpy_seed": 3}))
    with pytest.raises(ValueError, match="workers"):
        run_sweep(SPEC, "/nonexistent-never-created", workers=0)


def test_expand_seeds_are_deterministic_and_paired():
    # Reference: numpy SeedSequence(seed, spawn_key=(i,)) — equal to the
    # i-th child of SeedSequence(seed).spawn(n), independent of n.
    runs = expand(SPEC)
    assert [(r.controller, r.index) for r in runs] == [("smc", 0), ("smc", 1), ("improved", 0), ("improved", 1)]
    assert runs[0].seed == runs[2].seed and runs[1].seed == runs[3].seed and runs[0].seed != runs[1].seed
    child = np.random.SeedSequence(11).spawn(5)[1]
    assert run_seed(11, 1) == int(child.generate_state(1, dtype=np.uint32)[0])
    assert expand(SPEC) == runs
    assert [r.seed for r in expand(SweepSpec(runs=5, seed=11))][:2] == [runs[0].seed, runs[1].seed]


def test_failed_run_is_an_error_record(tmp_path):
    # A kernel cache that is a regular file makes the build raise: the run
    # must come back as status "error" with the message, not as an exception.
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("x")
    run = RunSpec("smc", 0, "nominal", 1, Scenario(horizon=5, kmax=5, duration=1.0, plant="pointmass"))
    rec = run_one(run, build_dir=blocker)
    assert tuple(rec) == RECORD_KEYS
    assert rec["status"] == "error" and rec["message"] and rec["rmse_m"] is None
    json.dumps(rec, allow_nan=False)
    agg = aggregate([rec])["controllers"]["smc"]
    assert agg["successes"] == 0 and agg["failures"][0]["status"] == "error"


# ------------------------------------------------------------------ the sweep
@pytest.fixture(scope="module")
def serial_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return out, run_sweep(SPEC, out, serial=True)


def test_serial_sweep_writes_records_and_resumes(serial_sweep):
    out, result = serial_sweep
    assert isinstance(result, SweepResult) and result.resumed == 0
    files = sorted(p.name for p in (out / "runs").glob("*.json"))
    assert files == ["improved-0.json", "improved-1.json", "smc-0.json", "smc-1.json"]
    for p in (out / "sweep.json", out / "sweep.md", out / "sweep_rmse.png"):
        assert p.is_file() and p.stat().st_size > 0
    saved = json.loads((out / "sweep.json").read_text())
    assert saved["aggregate"]["runs"] == 4
    for rec in result.records:
        assert rec["status"] == "ok" and rec["bound_violations"] == 0
    # Resume after an "interrupt": one record lost, the others are reused as is.
    (out / "runs" / "improved-1.json").unlink()
    before = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")}
    calls = []
    again = run_sweep(SPEC, out, serial=True, progress=lambda d, n, r: calls.append((d, n)), write=False)
    assert again.resumed == 3
    assert calls[-1] == (4, 4) and len(calls) == 4
    assert {p: (out / "runs" / p).stat().st_mtime_ns for p in before} == before
    _assert_same_records(again.records, result.records)
    # A record of another sweep in the same out_dir is refused.
    with pytest.raises(ValueError, match="different sweep"):
        run_sweep(SweepSpec.from_dict({**SPEC.to_dict(), "controllers": ("smc", "improved"), "seed": 12}), out,
                  serial=True, write=False)


def test_plot_rmse_distribution(serial_sweep):
    _, result = serial_sweep
    fig = plot_rmse_distribution(result, title="t")
    assert len(fig.axes) == 1
    labels = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert labels[0].startswith("smc") and labels[1].startswith("improved")


def test_dask_sweep_equals_serial(serial_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, serial = serial_sweep
    build = native.default_build_dir().resolve()
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
        env={"QUADMPC_BUILD_DIR": str(build)},
    )
    try:
        # Generous timeout: worker start-up and imports dominate (about 10 s).
        result = run_sweep(SPEC, tmp_path, scheduler=cluster.scheduler_address, timeout=300)
        _assert_same_records(result.records, serial.records)
        _assert_same_aggregate(result.aggregate, serial.aggregate)
        assert sorted(p.name for p in (tmp_path / "runs").glob("*.json")) == [
            "improved-0.json", "improved-1.json", "smc-0.json", "smc-1.json"]
        on_disk = [json.loads((tmp_path / "runs" / f"{r['controller']}-{r['index']}.json").read_text())
                   for r in result.records]
        assert on_disk == list(result.records)
        # Rerun with the same out_dir: every run is resumed, nothing resubmitted.
        before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("*.json")}
        again = run_sweep(SPEC, tmp_path, scheduler=cluster.scheduler_address, timeout=300, write=False)
        assert again.resumed == 4
        assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("*.json")} == before
        assert math.isfinite(result.wall_s) and result.wall_s > 0
        # Lose one record and rerun with scheduler=None: run_sweep starts (and
        # closes) its own LocalCluster for the missing run only.
        (tmp_path / "runs" / "smc-1.json").unlink()
        own = run_sweep(SPEC, tmp_path, workers=1, timeout=300, write=False)
        assert own.resumed == 3
        _assert_same_records(own.records, serial.records)
    finally:
        cluster.close()


def test_serial_sweep_without_a_bar_beats_through_a_long_run(tmp_path, monkeypatch, caplog):
    # One run that takes 1.6 s and prints nothing itself (run_one replaced): the heartbeat over the run
    # must log within its quiet period (1 s) and then every second, so no gap reaches 2 s.
    import time

    import quadmpc.experiments.sweep as sweep_module

    def slow_run(run, build_dir=None):
        time.sleep(1.6)
        return real(run, build_dir=build_dir)

    real = sweep_module.run_one
    monkeypatch.setattr(sweep_module, "run_one", slow_run)
    spec = SweepSpec(controllers=("smc",), scenario="nominal", runs=1, seed=3,
                     flight=Scenario(duration=1.0, horizon=5, kmax=5, plant="pointmass"))
    with caplog.at_level("INFO", logger="quadmpc"):
        run_sweep(spec, tmp_path / "out", serial=True)
    beats = [r.getMessage() for r in caplog.records if r.getMessage().startswith("sweep: run 1 of 1")]
    assert beats, [r.getMessage() for r in caplog.records]
