"""`quadmpc sweep` from the command line (serial mode: the Dask path is tested in test_sweep.py)."""

from __future__ import annotations

import json

from click.testing import CliRunner

from quadmpc.cli import cli


def test_sweep_serial_writes_records_and_json(tmp_path):
    out = tmp_path / "sw"
    js = tmp_path / "agg.json"
    res = CliRunner().invoke(cli, ["sweep", "--serial", "--runs", "2", "--controllers", "smc", "improved",
                                   "--N", "5", "--scenario", "mass-mismatch", "--duration", "3",
                                   "--plant", "pointmass", "--out", str(out), "--json", str(js), "--no-progress"])
    assert res.exit_code == 0, res.output
    data = json.loads(js.read_text())
    assert set(data["controllers"]) == {"smc", "improved"}
    for agg in data["controllers"].values():
        assert agg["runs"] == 2 and 0.0 <= agg["success_rate"] <= 1.0
        assert "median" in agg["rmse_after_5s_m"] and "worst" in agg["rmse_after_5s_m"]
    assert len(list((out / "runs").glob("*.json"))) == 4
    assert (out / "sweep.md").is_file() and (out / "sweep_rmse.png").stat().st_size > 0


def test_sweep_rejects_bad_options(tmp_path):
    runner = CliRunner()
    res = runner.invoke(cli, ["sweep", "--scheduler", "nowhere", "--out", str(tmp_path / "x")])
    assert res.exit_code != 0 and "--scheduler" in res.output
    res = runner.invoke(cli, ["sweep", "--scenario", "volcano", "--out", str(tmp_path / "y")])
    assert res.exit_code != 0 and "--scenario" in res.output
    res = runner.invoke(cli, ["sweep", "--N", "5", "--kmax", "16", "--out", str(tmp_path / "z")])
    assert res.exit_code != 0 and "kmax" in res.output
    assert not any(tmp_path.iterdir()), "nothing written for bad options"
