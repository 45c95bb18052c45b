"""The ``quadmpc`` command line: options, files written, errors, configuration files.

Flights are short (1–2 s on the point-mass plant) so that each test takes a
few seconds at most; the native kernels come from the content-hash cache.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import click
import matplotlib
import pytest

matplotlib.use("Agg")

from quadmpc.cli import MultiValueCommand, MultiValueOption, _expand_multi_values, cli  # noqa: E402
from quadmpc.experiments.config import SettingError, TrackSettings  # noqa: E402
from quadmpc.experiments.config_file import load_config  # noqa: E402

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SUMMARY_FIELDS = (
    "status", "rmse_m", "rmse_after_5s_m", "closed_loop_cost", "bound_violations", "fallbacks",
    "fallback_rate", "median_update_us", "p99_update_us", "max_update_us", "sim_wall_s",
)  # fmt: skip
FAST = ["--plant", "pointmass", "--no-progress"]


def _error_line(result) -> str:
    """The error output, checked to be exactly one line."""
    text = result.stderr.strip()
    assert text, "expected an error message on stderr"
    assert len(text.splitlines()) == 1, f"error message is not one line:\n{text}"
    assert text.startswith("Error: ")
    return text


# ---------------------------------------------------------------------- help
@pytest.mark.parametrize("command", [[], ["track"], ["bench"], ["compare"], ["codegen"]])
def test_help_of_every_command(runner, command):
    result = runner.invoke(cli, command + ["--help"])
    assert result.exit_code == 0, result.output
    assert "Usage:" in result.output
    assert len(result.output.splitlines()) > 3


def test_python_dash_m_runs_the_cli():
    with pytest.raises(subprocess.CalledProcessError) as err:
        subprocess.run([sys.executable, "-m", "quadmpc", "track", "--N", "-5"], check=True, capture_output=True,
                       text=True, timeout=120)
    done = err.value
    assert done.returncode == 2
    assert done.stderr.strip().startswith("Error: Invalid value for '--N'")
    assert len(done.stderr.strip().splitlines()) == 1


# ----------------------------------------------------------- multi-value options
def test_expand_multi_values():
    flags = {"--N", "--compare"}
    assert _expand_multi_values(["--N", "5", "10", "15"], flags) == ["--N", "5", "--N", "10", "--N", "15"]
    assert _expand_multi_values(["--N", "5", "--kmax", "3"], flags) == ["--N", "5", "--kmax", "3"]
    # A negative number is a value (so that the range check reports it), an option is not.
    assert _expand_multi_values(["--N", "-5", "10"], flags) == ["--N", "-5", "--N", "10"]
    assert _expand_multi_values(["--compare", "a", "b", "--N=5"], flags) == ["--compare", "a", "--compare", "b", "--N=5"]
    assert _expand_multi_values(["--N"], flags) == ["--N"]
    assert _expand_multi_values(["--kmax", "5", "10"], flags) == ["--kmax", "5", "10"]


def _probe() -> click.Command:
    @click.command(cls=MultiValueCommand)
    @click.option("--N", "horizons", cls=MultiValueOption, type=click.IntRange(1, 100), default=(5, 10, 15))
    @click.option("--names", cls=MultiValueOption, type=click.Choice(["a", "b", "c"]), default=())
    @click.option("--kmax", type=int, default=5)
    def probe(horizons, names, kmax):
        click.echo(json.dumps({"N": list(horizons), "names": list(names), "kmax": kmax}))

    return probe


@pytest.mark.parametrize(
    "args, expected",
    [
        ([], {"N": [5, 10, 15], "names": [], "kmax": 5}),
        (["--N", "5", "10"], {"N": [5, 10], "names": [], "kmax": 5}),
        (["--N", "5", "10", "15", "--kmax", "3"], {"N": [5, 10, 15], "names": [], "kmax": 3}),
        (["--names", "a", "c", "--N", "7"], {"N": [7], "names": ["a", "c"], "kmax": 5}),
        (["--N", "5", "--N", "10"], {"N": [5, 10], "names": [], "kmax": 5}),
    ],
)
def test_multi_value_option_parsing(runner, args, expected):
    result = runner.invoke(_probe(), args)
    assert result.exit_code == 0, result.output
    assert json.loads(result.output) == expected


def test_multi_value_option_checks_every_value(runner):
    result = runner.invoke(_probe(), ["--N", "5", "-3"])
    assert result.exit_code != 0
    assert "--N" in result.output and "-3" in result.output


# --------------------------------------------------------------------- track
def test_track_writes_results_figures_and_json(runner, tmp_path):
    out, summary = tmp_path / "run", tmp_path / "summary.json"
    result = runner.invoke(cli, ["track", *FAST, "--duration", "2", "--out", str(out), "--json", str(summary)])
    assert result.exit_code == 0, result.output
    for name in ("improved.npz", "improved.csv", "improved.summary.json", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    for stem in ("trajectory_3d", "position_errors", "inputs", "velocities", "attitude", "update_times"):
        data = (out / f"{stem}.png").read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 1000, stem
    doc = json.loads(summary.read_text())
    for field in SUMMARY_FIELDS:
        assert field in doc, field
    assert doc["status"] == "ok"
    assert doc["bound_violations"] == 0
    assert doc["settings"]["N"] == 10 and doc["settings"]["plant"] == "pointmass"
    assert doc["median_update_us"] > 0
    assert json.loads((out / "summary.json").read_text()) == doc
    # The metrics table: a header and one row per controller.
    assert "improved" in result.stdout and "status: ok" in result.stdout
    # No staging directory left behind.
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_track_compare_draws_every_controller(runner, tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(cli, ["track", *FAST, "--duration", "1", "--compare", "smc", "cgmres",
                                 "--out", str(out), "--json", str(tmp_path / "s.json")])
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "s.json").read_text())
    assert list(doc["runs"]) == ["improved", "smc", "cgmres"]
    assert doc["settings"]["compare"] == ["smc", "cgmres"]
    for name in ("improved", "smc", "cgmres"):
        assert (out / f"{name}.npz").is_file()
        assert name in result.stdout


def test_track_into_existing_folder_replaces_files(runner, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("user file")
    result = runner.invoke(cli, ["track", *FAST, "--duration", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "keep.txt").read_text() == "user file"
    assert (out / "improved.npz").is_file()


def test_track_animate_writes_gif(runner, tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(cli, ["track", *FAST, "--duration", "0.3", "--animate", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "trajectory.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


@pytest.mark.parametrize(
    "args, option",
    [
        (["--N", "-5"], "--N"),
        (["--N", "0"], "--N"),
        (["--trajectory", "nope"], "--trajectory"),
        (["--controller", "nope"], "--controller"),
        (["--N", "5", "--kmax", "16"], "--kmax"),
        (["--duration", "-1"], "--duration"),
        (["--compare", "improved"], "--compare"),
        (["--compare", "bogus"], "--compare"),
        (["--wind", "hurricane"], "--wind"),
        (["--adaptive", "--controller", "ipopt"], "--adaptive"),
        (["--x0", "1", "2"], "--x0"),
        (["--mass-scale", "0"], "--mass-scale"),
        (["--config", "does-not-exist.toml"], "--config"),
        (["--reference-csv", "does-not-exist.csv"], "--reference-csv"),
        (["--nonsense"], "--nonsense"),
    ],
)
def test_track_bad_option_is_one_line_and_writes_nothing(runner, tmp_path, monkeypatch, args, option):
    monkeypatch.chdir(tmp_path)
    out, summary = tmp_path / "out", tmp_path / "summary.json"
    result = runner.invoke(cli, ["track", *FAST, *args, "--out", str(out), "--json", str(summary)])
    assert result.exit_code == 2, result.output
    line = _error_line(result)
    assert option in line
    assert not out.exists() and not summary.exists()
    assert list(tmp_path.iterdir()) == []


def test_track_bad_reference_csv_content(runner, tmp_path):
    csv = tmp_path / "ref.csv"
    csv.write_text("t,x,y,z\n0,0,0,1\n")  # a single waypoint: invalid
    out = tmp_path / "out"
    result = runner.invoke(cli, ["track", *FAST, "--reference-csv", str(csv), "--out", str(out)])
    assert result.exit_code == 2
    assert "--reference-csv" in _error_line(result)
    assert not out.exists()


def test_track_trajectory_and_csv_are_exclusive(runner, tmp_path):
    csv = tmp_path / "ref.csv"
    csv.write_text("t,x,y,z\n0,0,0,0.4\n5,0.5,0,0.4\n")
    result = runner.invoke(cli, ["track", *FAST, "--trajectory", "circle", "--reference-csv", str(csv),
                                 "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "--reference-csv" in _error_line(result)


def test_default_out_folder_is_timestamped_and_absent_on_error(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(cli, ["track", *FAST, "--N", "-1"])
    assert result.exit_code == 2
    assert not (tmp_path / "results").exists()
    result = runner.invoke(cli, ["track", *FAST, "--duration", "0.5"])
    assert result.exit_code == 0, result.output
    (folder,) = (tmp_path / "results").iterdir()
    assert folder.name.startswith("track-") and (folder / "improved.npz").is_file()


# ----------------------------------------------------------------- config files
def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_config_sets_values_and_command_line_overrides_it(runner, tmp_path):
    config = _write(tmp_path / "c.toml", 'plant = "pointmass"\nN = 5\nkmax = 3\nduration = 1.0\nprogress = false\n')
    result = runner.invoke(cli, ["track", "--config", str(config), "--out", str(tmp_path / "a"),
                                 "--json", str(tmp_path / "a.json")])
    assert result.exit_code == 0, result.output
    settings = json.loads((tmp_path / "a.json").read_text())["settings"]
    assert (settings["N"], settings["kmax"], settings["plant"], settings["duration"]) == (5, 3, "pointmass", 1.0)
    # The command line wins over the file, the file over the defaults.
    result = runner.invoke(cli, ["track", "--config", str(config), "--N", "10", "--out", str(tmp_path / "b"),
                                 "--json", str(tmp_path / "b.json")])
    assert result.exit_code == 0, result.output
    settings = json.loads((tmp_path / "b.json").read_text())["settings"]
    assert (settings["N"], settings["kmax"], settings["plant"]) == (10, 3, "pointmass")


def test_config_track_table_and_out_key(runner, tmp_path):
    out = tmp_path / "from-config"
    config = _write(tmp_path / "c.toml", f'[track]\nplant = "pointmass"\nduration = 0.5\nprogress = false\n'
                                         f'compare = ["smc"]\nout = "{out.as_posix()}"\n')
    result = runner.invoke(cli, ["track", "--config", str(config)])
    assert result.exit_code == 0, result.output
    assert (out / "improved.npz").is_file() and (out / "smc.npz").is_file()


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("N = [1\n", "not valid TOML"),
        ("bogus = 1\n", "bogus"),
        ("N = -3\n", "'N'"),
        ("kmax = 2.5\n", "'kmax'"),
        ('plant = "submarine"\n', "'plant'"),
        ('adaptive = "yes"\n', "'adaptive'"),
        ("N = 5\nkmax = 40\n", "'kmax' in config"),
        ("[track]\nN = 5\n[other]\nx = 1\n", "other"),
        ('[trajectory_params]\nradius = "big"\n', "trajectory_params"),
    ],
)
def test_invalid_config_is_one_line_and_writes_nothing(runner, tmp_path, text, fragment):
    prefix = "" if text.startswith(("[", "plant")) else 'plant = "pointmass"\n'
    config = _write(tmp_path / "c.toml", prefix + text)
    out = tmp_path / "out"
    result = runner.invoke(cli, ["track", "--no-progress", "--config", str(config), "--out", str(out)])
    assert result.exit_code == 2, result.output
    line = _error_line(result)
    assert fragment in line
    assert not out.exists()


def test_unreadable_config(runner, tmp_path):
    config = tmp_path / "c.toml"
    config.write_bytes(b"\xff\xfe\x00 not utf-8")
    result = runner.invoke(cli, ["track", "--config", str(config), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "--config" in _error_line(result)
    assert not (tmp_path / "out").exists()


def test_load_config_and_settings_library_errors(tmp_path):
    path = _write(tmp_path / "c.toml", 'mass-scale = 1.2\nn = 15\n')
    assert load_config(path) == {"mass_scale": 1.2, "N": 15}
    with pytest.raises(SettingError) as err:
        load_config(_write(tmp_path / "d.toml", "nope = 1\n"))
    assert err.value.key == "config" and "nope" in str(err.value)
    with pytest.raises(SettingError) as err:
        TrackSettings.from_keys(horizon=5, kmax=16)
    assert err.value.key == "kmax"
    with pytest.raises(SettingError) as err:
        TrackSettings.from_keys(trajectory="spiral")
    assert err.value.key == "trajectory"
    # kmax is irrelevant to controllers without GMRES.
    assert TrackSettings.from_keys(controller="ipopt", horizon=5, kmax=40).flight.kmax == 40


# --------------------------------------------------------------- bench, compare, codegen
def test_bench_command_json_and_markdown(runner, tmp_path):
    js, md = tmp_path / "bench.json", tmp_path / "bench.md"
    result = runner.invoke(cli, ["bench", "--N", "5", "10", "--controllers", "improved", "ipopt", "--duration", "1",
                                 "--repeat", "1", "--deadline-us", "1000", "--json", str(js), "--markdown", str(md),
                                 "--no-progress"])
    assert result.exit_code == 0, result.output
    doc = json.loads(js.read_text())
    assert [(r["controller"], r["N"]) for r in doc["rows"]] == [("improved", 5), ("ipopt", 5), ("improved", 10), ("ipopt", 10)]
    for key in ("cpu", "cores", "python", "casadi", "numpy", "compiler", "date"):
        assert key in doc["machine"]
    for row in doc["rows"]:
        assert row["n_updates"] == 10 and row["median_us"] > 0 and 0.0 <= row["over_deadline"] <= 1.0
    assert "| improved | 5 |" in md.read_text()


def test_bench_out_folder(runner, tmp_path):
    """--out writes bench.json and bench.md into the (created) folder; --json still wins for the JSON."""
    out = tmp_path / "b" / "c"
    result = runner.invoke(cli, ["bench", "--N", "5", "--controllers", "smc", "--duration", "0.5", "--repeat", "1",
                                 "--out", str(out), "--no-progress"])
    assert result.exit_code == 0, result.output
    assert [r["controller"] for r in json.loads((out / "bench.json").read_text())["rows"]] == ["smc"]
    assert "| smc | 5 |" in (out / "bench.md").read_text()
    js = tmp_path / "other.json"
    result = runner.invoke(cli, ["bench", "--N", "5", "--controllers", "smc", "--duration", "0.5", "--repeat", "1",
                                 "--out", str(tmp_path / "d"), "--json", str(js), "--no-progress"])
    assert result.exit_code == 0, result.output
    assert js.exists() and (tmp_path / "d" / "bench.md").exists() and not (tmp_path / "d" / "bench.json").exists()


@pytest.mark.parametrize(
    "args, option",
    [
        (["--N", "0", "5"], "--N"),
        (["--N", "5", "--kmax", "16"], "--kmax"),
        (["--controllers", "improved", "bogus"], "--controllers"),
        (["--repeat", "0"], "--repeat"),
        (["--updates", "0"], "--updates"),
        (["--deadline-us", "-3"], "--deadline-us"),
    ],
)
def test_bench_bad_option(runner, tmp_path, args, option):
    js = tmp_path / "bench.json"
    result = runner.invoke(cli, ["bench", *args, "--json", str(js)])
    assert result.exit_code == 2, result.output
    assert option in _error_line(result)
    assert not js.exists()


def test_compare_quick_writes_report(runner, tmp_path):
    out = tmp_path / "cmp"
    result = runner.invoke(cli, ["compare", "--quick", "--plant", "pointmass", "--only", "grid", "--out", str(out),
                                 "--no-progress"])
    assert result.exit_code == 0, result.output
    report = (out / "report.md").read_text()
    assert "| improved N=5 kmax=1 |" in report and "mcgmres N=5 kmax=10" in report
    doc = json.loads((out / "compare.json").read_text())
    assert [e["key"] for e in doc["experiments"]] == ["grid"]
    assert len(doc["experiments"][0]["runs"]) == 8
    for name in doc["experiments"][0]["figures"]:
        assert (out / name).read_bytes().startswith(PNG_SIGNATURE)


def test_compare_bad_option(runner, tmp_path):
    out = tmp_path / "cmp"
    result = runner.invoke(cli, ["compare", "--duration", "0", "--out", str(out)])
    assert result.exit_code == 2
    assert "--duration" in _error_line(result)
    result = runner.invoke(cli, ["compare", "--only", "everything", "--out", str(out)])
    assert result.exit_code == 2
    assert "--only" in _error_line(result)
    assert not out.exists()


def test_codegen_reports_every_kernel(runner, tmp_path):
    js = tmp_path / "kernels.json"
    result = runner.invoke(cli, ["codegen", "--N", "10", "--json", str(js)])
    assert result.exit_code == 0, result.output
    kernels = json.loads(js.read_text())["kernels"]
    labels = [k["kernel"] for k in kernels]
    assert labels == ["improved/cgmres N=10", "mcgmres N=10", "smc", "plant rigid body", "plant point mass",
                      "offset-free N=10", "offset-free rotorpy", "plant rigid body 100Hz", "plant point mass 100Hz",
                      "plant rotorpy", "plant rotorpy 100Hz", "compiled step entry"]
    assert all(k["action"] in ("built", "reused") for k in kernels)
    assert len([line for line in result.stdout.splitlines() if line.startswith(("built", "reused"))]) == 12


def test_codegen_out_builds_into_that_cache(runner, tmp_path, monkeypatch):
    """--out is the kernel cache codegen builds into: pointed at the session's populated cache while
    QUADMPC_BUILD_DIR names an empty folder, every kernel is reused from --out and nothing lands in the other."""
    from quadmpc.engine.native import default_build_dir

    cache = default_build_dir()
    runner.invoke(cli, ["codegen", "--N", "10"])  # make sure the session's cache holds every default kernel
    empty = tmp_path / "elsewhere"
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(empty))
    js = tmp_path / "kernels.json"
    result = runner.invoke(cli, ["codegen", "--N", "10", "--out", str(cache), "--json", str(js)])
    assert result.exit_code == 0, result.output
    kernels = json.loads(js.read_text())["kernels"]
    assert len(kernels) == 12 and all(k["action"] == "reused" for k in kernels), kernels
    assert all(Path(k["library"]).parent == Path(cache) for k in kernels)
    assert not empty.exists() or not any(empty.rglob("*.so"))


# --------------------------------------------------------------- options shared by several commands
def test_shared_plant_option_lists_every_plant():
    """``--plant`` is one definition (quadmpc.cli.options.plant_option) whose choices are the library's
    plants (quadmpc.quadrotor.names, light for ``--help``); every command that flies has it."""
    from quadmpc.quadrotor.names import PLANT_NAMES

    for command in ("track", "bench", "compare", "sweep"):
        (opt,) = [p for p in cli.get_command(click.Context(cli), command).params if "--plant" in p.opts]
        assert tuple(opt.type.choices) == PLANT_NAMES


# --------------------------------------------------------------- the horizon range of every command
_HORIZON_COMMANDS = ("track", "bench", "export", "codegen", "sweep")


@pytest.mark.parametrize("command", _HORIZON_COMMANDS)
def test_every_horizon_option_has_the_engine_range(command):
    # Reference: the engine's own range (quadmpc.engine.names.HORIZON_RANGE), which Ocp.horizon,
    # BenchSettings.horizons and Scenario.horizon (track, sweep) use too.
    from quadmpc.experiments.bench import BenchSettings
    from quadmpc.cli.options import MAX_HORIZON
    from quadmpc.engine.names import HORIZON_RANGE
    from quadmpc.quadrotor.ocp import Ocp
    from quadmpc.experiments.scenario import Scenario
    from quadmpc.experiments.sweep_spec import SweepSpec

    assert (1, MAX_HORIZON) == HORIZON_RANGE == (1, 500)
    (opt,) = [p for p in cli.get_command(click.Context(cli), command).params if "--N" in p.opts]
    assert (opt.type.min, opt.type.max) == HORIZON_RANGE
    assert Ocp(horizon=500).horizon == 500
    assert BenchSettings(horizons=(5, 500), controllers=("smc",)).horizons == (5, 500)
    assert SweepSpec(flight=Scenario(horizon=500)).flight.horizon == 500
    for bad in (lambda: Ocp(horizon=501), lambda: BenchSettings(horizons=(501,), controllers=("smc",)),
                lambda: Scenario(horizon=501)):
        with pytest.raises(ValueError, match=r"horizon.*500"):
            bad()


@pytest.mark.parametrize("command", _HORIZON_COMMANDS)
def test_horizon_above_the_range_is_rejected_before_any_work(runner, tmp_path, command):
    js = tmp_path / "x.json"
    args = {"track": ["--out", str(tmp_path / "o")], "bench": ["--controllers", "smc"],
            "export": ["--out", str(tmp_path / "o")], "codegen": [], "sweep": ["--out", str(tmp_path / "o")]}[command]
    result = runner.invoke(cli, [command, "--N", "501", *args, "--json", str(js)])
    assert result.exit_code == 2, result.output
    line = _error_line(result)
    assert "--N" in line and "501" in line and "500" in line
    assert not js.exists() and not (tmp_path / "o").exists()


def test_codegen_and_export_at_the_largest_horizon(runner, tmp_path):
    # N = 500, the top of the range: the engine's C does not depend on N (reused from the cache), the
    # export writes its N.
    js = tmp_path / "kernels.json"
    result = runner.invoke(cli, ["codegen", "--N", "500", "--json", str(js)])
    assert result.exit_code == 0, result.output
    labels = [k["kernel"] for k in json.loads(js.read_text())["kernels"]]
    assert labels[:2] == ["improved/cgmres N=500", "mcgmres N=500"]
    out = tmp_path / "exp"
    result = runner.invoke(cli, ["export", "--N", "500", "--controller", "cgmres", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert json.loads((out / "export.json").read_text())["horizon"] == 500
    assert "#define QMPC_N 500 " in (out / "qmpc.h").read_text()


def test_progress_bar_and_build_messages_on_stderr(runner, tmp_path, monkeypatch):
    # A fresh kernel cache: the (small) smc and point-mass kernels are built
    # here, and the build is announced by the "quadmpc" logger on stderr.
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(tmp_path / "build"))
    out = tmp_path / "run"
    result = runner.invoke(cli, ["track", "--plant", "pointmass", "--controller", "smc", "--duration", "1",
                                 "--progress", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "building native kernel" in result.stderr
    assert "upd" in result.stderr  # the tqdm bar
    assert "building native kernel" not in result.stdout
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(tmp_path / "build-quiet"))
    result = runner.invoke(cli, ["--quiet", "track", "--plant", "pointmass", "--controller", "smc",
                                 "--duration", "1", "--no-progress", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "building native kernel" not in result.stderr
