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
    # Without the bar, the start is said at once (the kernels load for seconds before the first run ends).
    assert res.stderr.splitlines()[0] == "sweep: 6 run(s) to fly in this process", res.stderr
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


# ------------------------------------------------------------ estimator, rate and rotorpy winds
def test_sweep_rejects_bad_rate_estimator_and_rotorpy_options_before_any_work(tmp_path):
    """Each bad option is a usage error (exit 2) naming the option and its valid range; nothing is written."""
    cases = [
        (["--rate", "33"], "--rate", "whole number of inner steps"),           # 1000/33 inner steps
        (["--rate", "5"], "--rate", ">= 1/δ = 10 Hz"),                          # slower than δ = 0.1 s
        (["--rate", "2000"], "--rate", "at most that rate"),                    # faster than the 1 kHz inner loop
        (["--estimator", "--estimator-bandwidth", "3"], "--estimator-bandwidth", "(0, 2] rad/s"),  # 10 Hz: 0.2/Δt
        (["--estimator", "--rate", "100", "--estimator-bandwidth", "25"], "--estimator-bandwidth", "(0, 20] rad/s"),
        (["--estimator", "--estimator-bandwidth", "-1"], "--estimator-bandwidth", "(0, 10000]"),
        (["--estimator", "--offset-free"], "--estimator", "choose one"),
        (["--estimator", "--controllers", "smc", "ipopt"], "--estimator", "C/GMRES controllers"),
        (["--rotorpy-wind", "dryden"], "--rotorpy-wind", "plant rotorpy only"),
        (["--vehicle", "blimp"], "--vehicle", "must be one of paper, hummingbird, crazyflie"),
        (["--plant", "rotorpy", "--rotorpy-wind", "gale"], "--rotorpy-wind", "'gale' is not one of"),
        (["--plant", "rotorpy", "--rotorpy-wind-mean", "1", "2"], "--rotorpy-wind-mean", "expected 3 values"),
        (["--plant", "rotorpy", "--rotorpy-gust-sigma", "1", "1", "-1"], "--rotorpy-gust-sigma", "[0, 100] m/s"),
        (["--plant", "rotorpy", "--rotorpy-seed", "3"], "--rotorpy-seed", "No such option"),  # seeded per run
    ]
    runner = CliRunner()
    for args, option, needle in cases:
        out = tmp_path / "never"
        res = runner.invoke(cli, ["sweep", "--serial", "--controllers", "cgmres", *args, "--out", str(out)]
                            if "--controllers" not in args else ["sweep", "--serial", *args, "--out", str(out)])
        assert res.exit_code == 2, (args, res.output)
        assert option in res.output and needle in res.output, (args, res.output)
        assert not out.exists(), args


def test_bench_and_compare_take_the_shared_rotorpy_options(tmp_path, monkeypatch):
    """bench and compare: the same rotorpy options as track (one definition), checked before any work, and
    handed to the plant. Reference: quadmpc.experiments.rotorpy_options.rotorpy_plant_kwargs (the WindSpec of the options)."""
    import quadmpc.experiments.compare
    import quadmpc.experiments.scenario
    import quadmpc.quadrotor.plant_factory
    from quadmpc.experiments.bench import BenchSettings
    from quadmpc.experiments.compare import CompareSettings
    from quadmpc.quadrotor.rotorpy.wind import WindSpec

    runner = CliRunner()
    for command, target in ((["bench"], ["--json", str(tmp_path / "b.json")]),
                            (["compare"], ["--out", str(tmp_path / "c")])):
        for args, option, needle in ((["--rotorpy-wind", "constant"], "--rotorpy-wind", "plant rotorpy only"),
                                     (["--plant", "rotorpy", "--rotorpy-wind", "gale"], "--rotorpy-wind", "gale"),
                                     (["--plant", "rotorpy", "--rotorpy-wind-mean", "1"], "--rotorpy-wind-mean", "3 values"),
                                     (["--plant", "rotorpy", "--rotorpy-gust-sigma", "1", "1", "-2"],
                                      "--rotorpy-gust-sigma", "[0, 100] m/s")):
            res = runner.invoke(cli, [*command, *args, *target])
            assert res.exit_code == 2 and option in res.output and needle in res.output, (command, args, res.output)
        assert not (tmp_path / "b.json").exists() and not (tmp_path / "c").exists()

    seen = {}

    class Stop(Exception):
        pass

    def capture_plant(name, vehicle, outer_dt, **kwargs):
        seen["bench"] = (name, {**kwargs, "vehicle": vehicle})
        raise Stop

    def capture_fly(settings, *args, **kwargs):
        seen["compare"] = settings
        raise Stop

    # The bench plant is its scenario's (Scenario.make_plant, through the plant factory).
    monkeypatch.setattr(quadmpc.quadrotor.plant_factory, "make_plant", capture_plant)
    monkeypatch.setattr(quadmpc.experiments.compare, "fly", capture_fly)
    wind = ["--plant", "rotorpy", "--rotorpy-wind", "dryden", "--rotorpy-wind-mean", "1", "0", "0",
            "--rotorpy-gust-sigma", "0.5", "0.5", "0.2", "--rotorpy-seed", "7"]
    expected = WindSpec(kind="dryden", mean=(1.0, 0.0, 0.0), sigma=(0.5, 0.5, 0.2), seed=7)
    res = runner.invoke(cli, ["bench", *wind, "--controllers", "smc", "--N", "5", "--no-progress"])
    assert isinstance(res.exception, Stop), res.output
    assert seen["bench"][0] == "rotorpy" and seen["bench"][1]["rotorpy_wind"] == expected
    assert seen["bench"][1]["vehicle"].name == "paper"  # the vehicle, default the paper's, goes to every plant
    res = runner.invoke(cli, ["compare", *wind, "--quick", "--only", "nominal", "--out", str(tmp_path / "c2"),
                              "--no-progress"])
    assert isinstance(res.exception, Stop), res.output
    flight = seen["compare"].flight
    assert flight.plant == "rotorpy" and flight.plant_kwargs()["rotorpy_wind"] == expected
    # The library settings hold every option, the defaults included.
    settings = BenchSettings(flight=quadmpc.experiments.scenario.Scenario(plant="rotorpy",
                                                                          rotorpy={"rotorpy_wind": "constant"}))
    assert dict(settings.flight.rotorpy)["rotorpy_wind_mean"] == (2.0, 0.0, 0.0)
    assert settings.to_dict()["rotorpy"]["rotorpy_wind"] == "constant"
    assert dict(CompareSettings().flight.rotorpy)["rotorpy_wind"] == "none"


def test_tiny_rotorpy_sweep_with_the_estimator_and_a_constant_wind(tmp_path):
    """2 mass-mismatch runs on rotorpy in a constant 2 m/s wind, cgmres with the Kalman estimator at 100 Hz
    (RK4) against smc at the same rate: every run ok and counted a success, the records carry the options,
    the run's mass draw (quadmpc.experiments.faults.fault_scenario of its seed) and the estimator's effect.

    Reference for the tracking bounds: these two 8 s flights measured 4.9-5.0 mm RMSE after 5 s for cgmres
    with the estimator and 48-73 mm for smc (mass mismatch and wind); the pure cgmres keeps a ~155 mm offset
    in this wind alone (docs/rotorpy.md, "Offset-free NMPC on rotorpy"), so < 10 mm (tolerance 2x) means the estimator acts.
    """
    from quadmpc.experiments.faults import fault_scenario

    out = tmp_path / "sw"
    js = tmp_path / "agg.json"
    res = CliRunner().invoke(cli, ["sweep", "--serial", "--runs", "2", "--controllers", "cgmres", "smc",
                                   "--scenario", "mass-mismatch", "--duration", "8", "--plant", "rotorpy",
                                   "--rotorpy-wind", "constant", "--rate", "100", "--discretization", "rk4",
                                   "--estimator", "--estimator-bandwidth", "4", "--out", str(out),
                                   "--json", str(js), "--no-progress"])
    assert res.exit_code == 0, res.output
    data = json.loads(js.read_text())
    assert data["spec"]["estimator"] is True and data["spec"]["rate"] == 100.0
    assert data["spec"]["rotorpy"]["rotorpy_wind"] == "constant"
    for name in ("cgmres", "smc"):
        agg = data["controllers"][name]
        assert (agg["runs"], agg["successes"], agg["degraded"], agg["failures"]) == (2, 2, 0, [])
    records = {p.stem: json.loads(p.read_text()) for p in (out / "runs").glob("*.json")}
    assert sorted(records) == ["cgmres-0", "cgmres-1", "smc-0", "smc-1"]
    for key, r in records.items():
        assert r["status"] == "ok" and r["degraded"] is False and r["rotorpy_wind"] == "constant"
        assert r["rate"] == 100.0 and r["discretization"] == "rk4" and r["estimator"] is True
        assert r["rotorpy"]["rotorpy_wind_mean"] == [2.0, 0.0, 0.0]
        assert r["mass_scale"] == fault_scenario("mass-mismatch", seed=r["seed"]).mass_scale
        assert 0.7 <= r["mass_scale"] <= 1.3 and r["rotor_saturation_share"] == 0.0
    for i in (0, 1):
        kf, smc = records[f"cgmres-{i}"]["rmse_after_5s_m"], records[f"smc-{i}"]["rmse_after_5s_m"]
        assert kf < 0.010 and kf < smc, (kf, smc)
    md = (out / "sweep.md").read_text()
    assert "updates at 100 Hz" in md and "Kalman estimator at 4 rad/s" in md and "rotorpy wind constant" in md


def test_sweep_preset_is_the_presets_configuration_and_excludes_its_own_options(tmp_path):
    """--preset offset-free: the C/GMRES controllers get quadmpc.quadrotor.presets.preset_config of the *nominal* plant
    (reference: that function, field for field), smc and ipopt its rate; the options the preset sets are
    rejected beside it, before any work."""
    from quadmpc.quadrotor.params import VehicleParams
    from quadmpc.quadrotor.plant_factory import make_plant
    from quadmpc.quadrotor.presets import preset_config
    from quadmpc.experiments.scenario import Scenario
    from quadmpc.experiments.sweep_spec import SweepSpec, expand

    spec = SweepSpec(controllers=("cgmres", "smc"), scenario="mass-mismatch", runs=2,
                     flight=Scenario(plant="rotorpy", rotorpy={"rotorpy_wind": "constant"}, preset="offset-free"))
    runs = expand(spec)
    nominal = make_plant("rotorpy", VehicleParams(), 0.01)
    assert runs[0].controller_config() == preset_config("offset-free", nominal, name="cgmres")
    smc = runs[2].controller_config()
    assert smc.name == "smc" and smc.rate == 100.0 and smc.estimator is None
    assert spec.update_period == 0.01 and runs[0].identity()["preset"] == "offset-free"
    runner = CliRunner()
    for args, option in ((["--rate", "100"], "--rate"), (["--estimator"], "--estimator"),
                         (["--discretization", "rk4"], "--discretization"), (["--offset-free"], "--offset-free"),
                         (["--controllers", "smc"], "--preset"), (["--preset", "slow"], "--preset")):
        out = tmp_path / "never"
        cmd = ["sweep", "--serial", "--out", str(out)] + (["--preset", "offset-free"] if "--preset" not in args else [])
        if "--controllers" not in args:
            cmd += ["--controllers", "cgmres"]
        res = runner.invoke(cli, cmd + args)
        assert res.exit_code == 2 and option in res.output, (args, res.output)
        assert not out.exists()
