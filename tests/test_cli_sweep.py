"""`quadmpc sweep` from the command line (serial mode: the Dask path is tested in test_sweep.py)."""

from __future__ import annotations

import json
import math

import numpy as np

from click.testing import CliRunner

from quadmpc.cli import cli


def test_sweep_serial_writes_records_and_json(tmp_path):
    """An 8 s mass-mismatch campaign on the point mass: real RMSEs, aggregated as documented.

    References: the aggregate is numpy.percentile (linear) / max of the run
    records, exactly; the tracking bounds are what the controllers promise on a
    plant mass x U(0.7, 1.3): the offset-free C/GMRES removes the steady offset
    (measured <= 6.2 mm RMSE after 5 s on these seeds; bound 20 mm), SMC has no
    integral action and keeps a steady error (measured 37-110 mm; bound
    (5 mm, 250 mm)). max_error_m includes the start, 0.4027 m from the reference.
    """
    out = tmp_path / "sw"
    js = tmp_path / "agg.json"
    res = CliRunner().invoke(cli, ["sweep", "--serial", "--runs", "3", "--controllers", "smc", "improved",
                                   "--N", "5", "--scenario", "mass-mismatch", "--duration", "8", "--offset-free",
                                   "--plant", "pointmass", "--out", str(out), "--json", str(js), "--no-progress"])
    assert res.exit_code == 0, res.output
    data = json.loads(js.read_text())
    assert list(data["controllers"]) == ["smc", "improved"]
    records = {name: sorted((json.loads(p.read_text()) for p in (out / "runs").glob(f"{name}-*.json")),
                            key=lambda r: r["index"]) for name in ("smc", "improved")}
    assert [len(r) for r in records.values()] == [3, 3]
    # The same seeded scenario for every controller, a different one per run.
    assert [r["seed"] for r in records["smc"]] == [r["seed"] for r in records["improved"]]
    assert len({r["seed"] for r in records["smc"]}) == 3
    start_error = math.dist((0.1, 0.01, 0.01), (0.0, 0.0, 0.4))  # x0 vs the lissajous at t = 0
    for name, recs in records.items():
        late = [r["rmse_after_5s_m"] for r in recs]
        assert all(r["status"] == "ok" and r["bound_violations"] == 0 for r in recs)
        assert all(r["max_error_m"] >= start_error - 1e-12 and r["rmse_m"] <= r["max_error_m"] for r in recs)
        agg = data["controllers"][name]
        assert (agg["runs"], agg["successes"], agg["success_rate"], agg["failures"]) == (3, 3, 1.0, [])
        assert agg["rmse_after_5s_m"] == {"median": float(np.median(late)), "p90": float(np.percentile(late, 90)),
                                          "worst": max(late)}
        assert agg["rmse_m_median"] == float(np.median([r["rmse_m"] for r in recs]))
    assert max(r["rmse_after_5s_m"] for r in records["improved"]) < 0.020
    assert all(0.005 < r["rmse_after_5s_m"] < 0.250 for r in records["smc"])
    md = (out / "sweep.md").read_text()
    assert "| improved | 3 | 3 | 1.00 | 0 |" in md and "A success is status ok, no bound violation and not degraded" in md
    assert all(agg["degraded"] == 0 for agg in data["controllers"].values())
    assert (out / "sweep_rmse.png").stat().st_size > 0


def test_sweep_rejects_bad_options(tmp_path):
    runner = CliRunner()
    res = runner.invoke(cli, ["sweep", "--scheduler", "nowhere", "--out", str(tmp_path / "x")])
    assert res.exit_code != 0 and "--scheduler" in res.output
    res = runner.invoke(cli, ["sweep", "--scenario", "volcano", "--out", str(tmp_path / "y")])
    assert res.exit_code != 0 and "--scenario" in res.output
    res = runner.invoke(cli, ["sweep", "--N", "5", "--kmax", "16", "--out", str(tmp_path / "z")])
    assert res.exit_code != 0 and "kmax" in res.output
    assert not any(tmp_path.iterdir()), "nothing written for bad options"
