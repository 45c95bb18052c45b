"""Every refusal names what the user typed: the option, the TOML file and key, the CSV file and row.

Each case is a usage error (exit status 2) in one line, before anything is
built or written; none names a settings class, a field spelled with an
underscore where an option was typed, or offers ``None`` as a value.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from quadmpc.cli import cli
from quadmpc.cli.messages import FIELD_OPTIONS, config_words, option_words

FAST = ["--plant", "pointmass", "--no-progress"]
# What a message in the user's words never holds: a settings class or spec (BenchSettings.horizons,
# SweepSpec.flight.kmax, Scenario.rate, RigidBodyPlant.inner_dt) or None offered as a value.
_INTERNAL = re.compile(r"[A-Z][A-Za-z]*(Settings|Spec|Plant)\b|\bScenario\.|None or|at None")


@pytest.fixture
def sandbox(tmp_path, monkeypatch) -> Path:
    """A working folder and an empty build folder: a refused command leaves both as they were."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(tmp_path / "build"))
    return tmp_path


def _refusal(result) -> str:
    """The one-line error of a usage error, checked free of internal names."""
    assert result.exit_code == 2, result.output
    text = result.stderr.strip()
    assert len(text.splitlines()) == 1, text
    assert text.startswith("Error: Invalid value for "), text
    assert _INTERNAL.search(text) is None, text
    return text


def _nothing_written(folder: Path, *keep: str) -> None:
    assert sorted(p.name for p in folder.iterdir()) == sorted(keep)


# ------------------------------------------------------------------------- CSV references
def test_far_first_waypoint_blames_the_csv_when_x0_was_not_given(runner, sandbox):
    Path("far.csv").write_text("t,x,y,z\n0,100,0,1\n5,100,1,1\n")
    line = _refusal(runner.invoke(cli, ["track", *FAST, "--reference-csv", "far.csv", "--out", "o"]))
    assert "'--reference-csv'" in line and "far.csv" in line and "data row 1" in line
    assert "the default --x0 0.1 0.01 0.01" in line and "pass --x0 100 0 1" in line
    _nothing_written(sandbox, "far.csv")


def test_far_start_blames_x0_when_it_was_given(runner, sandbox):
    Path("far.csv").write_text("t,x,y,z\n0,100,0,1\n5,100,1,1\n")
    line = _refusal(runner.invoke(cli, ["track", *FAST, "--reference-csv", "far.csv", "--x0", "1", "0", "1",
                                        "--out", "o"]))
    assert "'--x0'" in line and "99 m from the reference start" in line


def test_binary_csv_names_the_file(runner, sandbox):
    Path("blob.csv").write_bytes(bytes(range(128, 256)) * 2)
    line = _refusal(runner.invoke(cli, ["track", *FAST, "--reference-csv", "blob.csv", "--out", "o"]))
    assert "'--reference-csv'" in line and "blob.csv: not a text CSV file" in line
    assert "codec" not in line
    _nothing_written(sandbox, "blob.csv")


def test_csv_errors_name_the_data_row_and_the_file_line(runner, sandbox):
    Path("wp.csv").write_text("t,x,y,z\n# a comment\n0,0,0,1\n\n3,0,0,1\n3,1,0,1\n")
    line = _refusal(runner.invoke(cli, ["track", *FAST, "--reference-csv", "wp.csv", "--out", "o"]))
    assert "wp.csv: data row 3 (line 6): t = 3 follows t = 3 of data row 2 (line 5)" in line
    Path("wp.csv").write_text("t,x,y,z\n0,0,0,1\n\n3,one,0,1\n")
    line = _refusal(runner.invoke(cli, ["track", *FAST, "--reference-csv", "wp.csv", "--out", "o"]))
    assert "wp.csv: data row 2 (line 4): column x is not a number: 'one'" in line


# ------------------------------------------------------------------- small horizons, k_max
def test_track_with_n_1_flies_with_kmax_3(runner, tmp_path):
    summary = tmp_path / "s.json"
    result = runner.invoke(cli, ["track", *FAST, "--N", "1", "--duration", "0.3", "--out", str(tmp_path / "o"),
                                 "--json", str(summary)])
    assert result.exit_code == 0, result.output
    settings = json.loads(summary.read_text())["settings"]
    assert (settings["N"], settings["kmax"]) == (1, 3)


def test_default_kmax_is_5_from_n_2(runner, tmp_path):
    summary = tmp_path / "s.json"
    result = runner.invoke(cli, ["track", *FAST, "--N", "2", "--duration", "0.3", "--out", str(tmp_path / "o"),
                                 "--json", str(summary)])
    assert result.exit_code == 0, result.output
    assert json.loads(summary.read_text())["settings"]["kmax"] == 5


def test_explicit_kmax_over_3n_is_still_refused(runner, sandbox):
    line = _refusal(runner.invoke(cli, ["track", *FAST, "--N", "1", "--kmax", "5", "--out", "o"]))
    assert line.startswith("Error: Invalid value for '--kmax': must be an integer in [1, 3N] = [1, 3], got 5")


def test_bench_with_n_1_says_which_kmax_would_do(runner, sandbox):
    line = _refusal(runner.invoke(cli, ["bench", "--N", "1", "5", "--json", "b.json"]))
    assert "'--kmax': --kmax 5 (the default) exceeds 3·N = 3 for --N 1; pass --kmax 3 or less" in line
    _nothing_written(sandbox)


def test_example_with_a_short_horizon_names_n_before_any_build(runner, sandbox):
    line = _refusal(runner.invoke(cli, ["example", "cartpole", "--N", "1", "--out", "o"]))
    assert "'--N': --N 1 is too short for example cartpole's C/GMRES solver" in line
    assert "pass --N 5 or more (or --solver ipopt)" in line and "kmax" not in line.replace("k_max", "")
    _nothing_written(sandbox)


# ------------------------------------------------------------------------------ TOML files
@pytest.mark.parametrize(
    "text, hint, fragment",
    [
        ("N = 1\nkmax = 10\n", "'kmax' in config c.toml", "must be an integer in [1, 3N] = [1, 3], got 10"),
        ("rate = 7\n", "'rate' in config c.toml", "must be a finite number of Hz >= 1/δ = 10 Hz"),
        ("kmax = 0\n", "'kmax' in config c.toml", "must be an integer >= 1, got 0"),
        ("n = 0\n", "'n' in config c.toml", "must be an integer in [1, 500], got 0"),
        ("x0 = [100, 0, 0.4]\n", "'x0' in config c.toml", "from the reference start"),
        ('rotorpy_wind = "dryden"\n', "'rotorpy_wind' in config c.toml", "applies to plant = rotorpy only"),
        ('preset = "offset-free"\nrate = 100\n', "'rate' in config c.toml", "sets it itself (leave it out)"),
        ("mass_scale = 50\n", "'mass_scale' in config c.toml", "choose a smaller mass_scale"),
        ('[trajectory_params]\nradius = 2\n', "'trajectory_params' in config c.toml", "unknown parameter"),
        ('x0 = [1, "a", 0]\n', "'x0' in config c.toml", "value 2 must be a finite number"),
        ("dt = 0.0013\n", "'dt' in config c.toml", "must be a whole number of the plant's inner steps of 0.001 s"),
        ("mass-scale = 0\n", "'mass-scale' in config c.toml", "must be a finite number in (0, 100], got 0"),
    ],
)
def test_a_bad_value_of_a_config_file_names_its_key_and_the_file(runner, sandbox, text, hint, fragment):
    Path("c.toml").write_text(text)
    line = _refusal(runner.invoke(cli, ["track", "--no-progress", "--config", "c.toml", "--out", "o"]))
    assert line.startswith(f"Error: Invalid value for {hint}: "), line
    assert fragment in line
    _nothing_written(sandbox, "c.toml")


def test_the_command_line_value_is_named_by_its_option_despite_a_config(runner, sandbox):
    Path("c.toml").write_text("N = 1\n")
    line = _refusal(runner.invoke(cli, ["track", *FAST, "--config", "c.toml", "--kmax", "4", "--out", "o"]))
    assert line.startswith("Error: Invalid value for '--kmax': must be an integer in [1, 3N] = [1, 3], got 4")


# --------------------------------------------------------- every command, deliberately bad
@pytest.mark.parametrize(
    "args, start",
    [
        (["track", *FAST, "--rate", "7"], "'--rate': must be a finite number of Hz >= 1/δ"),
        (["track", *FAST, "--preset", "offset-free", "--rate", "100"], "'--rate': the preset 'offset-free' sets it"),
        (["track", *FAST, "--estimator", "--offset-free"], "'--estimator': --estimator and --offset-free are"),
        (["track", *FAST, "--offset-free", "--controller", "ipopt"], "'--offset-free': --offset-free is available"),
        (["track", *FAST, "--estimator", "--estimator-bandwidth", "100"],
         "'--estimator-bandwidth': must be in (0, 0.2/Δt] = (0, 2] rad/s at the update period Δt = 0.1 s"),
        (["track", *FAST, "--estimator-bandwidth", "100"],
         "'--estimator-bandwidth': applies with --estimator only (the Kalman filter), got 100.0 without it"),
        (["track", *FAST, "--rotorpy-wind", "dryden"], "'--rotorpy-wind': applies to --plant rotorpy only"),
        (["track", *FAST, "--x0", "nan", "0", "0"], "'--x0': --x0 (value 1) must be a finite number"),
        (["track", "--no-progress", "--mass-scale", "50"], "'--mass-scale': at --mass-scale 50, the lissajous"),
        (["track", *FAST, "--preset", "offset-free", "--estimator"], "'--estimator': the preset 'offset-free' "
                                                                     "sets it itself (leave it out)"),
        (["track", *FAST, "--dt", "0.0013"], "'--dt': must be a whole number of the plant's inner steps of 0.001 s, "
                                             "got 0.0013 s = 1.3 steps"),
        (["bench", "--plant", "rigid", "--dt", "0.0013"], "'--dt': must be a whole number of the plant's inner"),
        (["bench", "--dt", "0.0005"], "'--dt': must be at least the plant's inner step 0.001 s, got 0.0005 s"),
        (["bench", "--N", "5", "5"], "'--N': must be a sequence of 1 or more distinct items"),
        (["bench", "--controllers", "smc", "smc"], "'--controllers': must be a sequence"),
        (["bench", "--rotorpy-wind", "dryden"], "'--rotorpy-wind': applies to --plant rotorpy only, not 'pointmass'"),
        (["compare", "--plant", "rotorpy", "--rotorpy-gust-sigma", "-1", "0", "0"],
         "'--rotorpy-gust-sigma': --rotorpy-gust-sigma (value 1) must be"),
        (["sweep", "--serial", "--rate", "7"], "'--rate': must be a finite number of Hz"),
        (["sweep", "--serial", "--offset-free", "--controllers", "ipopt"],
         "'--offset-free': applies to the C/GMRES controllers"),
        (["sweep", "--serial", "--estimator", "--estimator-bandwidth", "100"],
         "'--estimator-bandwidth': must be in (0, 0.2/Δt] = (0, 2] rad/s"),
        (["sweep", "--serial", "--estimator-bandwidth", "3"], "'--estimator-bandwidth': applies with --estimator only"),
        (["sweep", "--serial", "--preset", "offset-free", "--rate", "100"], "'--rate': the preset 'offset-free'"),
        (["sweep", "--serial", "--controllers", "ipopt", "ipopt"], "'--controllers': must be a sequence"),
    ],
)
def test_settings_errors_name_the_option(runner, sandbox, args, start):
    line = _refusal(runner.invoke(cli, [*args, "--out", "o"]))
    assert line.startswith(f"Error: Invalid value for {start}"), line
    assert not re.search(r"\b(offset_free|estimator_bandwidth|rotorpy_[a-z_]+)\b", line), line
    _nothing_written(sandbox)


def test_sweep_with_n_1_is_accepted(runner, tmp_path):
    result = runner.invoke(cli, ["sweep", "--serial", "--N", "1", "--runs", "1", "--controllers", "smc",
                                 "--duration", "0.2", "--plant", "pointmass", "--no-progress",
                                 "--out", str(tmp_path / "o"), "--json", str(tmp_path / "s.json")])
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "s.json").read_text())["spec"]["kmax"] == 3


# ----------------------------------------------------------------------- the rewriting
def test_option_words_spell_fields_as_options():
    options = dict(FIELD_OPTIONS, kmax="--kmax", rate="--rate", plant="--plant", rotorpy_inner="--rotorpy-inner")
    assert option_words("BenchSettings.flight.kmax must be an integer in [1, 3N] = [1, 3], got 5", options,
                        "--kmax") == "must be an integer in [1, 3N] = [1, 3], got 5"
    assert option_words("BenchSettings.horizons[1] must be an integer", options, "--N") == \
        "--N (value 2) must be an integer"
    assert option_words("Scenario.rate: rate must be None or a number", options, "--rate") == "must be a number"
    assert option_words("it needs rotorpy_inner = 'rotorpy' on plant = rotorpy", options) == \
        "it needs --rotorpy-inner rotorpy on --plant rotorpy"
    # A word with an underscore that is no option of the command stays; prose stays.
    assert option_words("the inner_dt divides the rate", options) == "the inner_dt divides the rate"


def test_config_words_keep_the_keys():
    assert config_words("'kmax' must be an integer >= 1, got 0", "kmax") == "must be an integer >= 1, got 0"
    assert config_words("Scenario.rotorpy_wind applies to plant rotorpy only", "rotorpy_wind") == \
        "applies to plant rotorpy only"


def test_export_names_kmax_and_prefix_apart_and_flies_n_1(runner, tmp_path):
    line = _refusal(runner.invoke(cli, ["export", "--N", "2", "--kmax", "10", "--out", str(tmp_path / "a")]))
    assert line.startswith("Error: Invalid value for '--kmax': must be an integer in [1, 3N] = [1, 6], got 10")
    line = _refusal(runner.invoke(cli, ["export", "--prefix", "9bad", "--out", str(tmp_path / "b")]))
    assert line.startswith("Error: Invalid value for '--prefix': must be a lower-case C identifier")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    result = runner.invoke(cli, ["export", "--N", "1", "--out", str(tmp_path / "c"), "--json", str(tmp_path / "m.json")])
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "m.json").read_text())["horizon"] == 1
