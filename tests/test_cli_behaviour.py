"""The command line as a new user meets it: outputs, hopeless inputs, flags, figures, reports.

Every check here is one that failed before the fix it names. Runs are short
(≤ 1 s on the point-mass plant) or stand-ins (``compare`` with a fake flight),
and a fresh ``QUADMPC_BUILD_DIR`` shows that a rejected command built nothing.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from quadmpc.cli import cli  # noqa: E402
from quadmpc.quadrotor.results import ExitStatus, SimResult, UpdateRecords  # noqa: E402

FAST = ["--plant", "pointmass", "--no-progress"]
CHECKOUT = Path(__file__).resolve().parent.parent


# -------------------------------------------------------------- output paths, before any work
@pytest.mark.parametrize(
    "args, option",
    [
        (["track", *FAST, "--out", "/proc/quadmpc-x"], "--out"),
        (["track", *FAST, "--out", "afile/sub"], "--out"),
        (["track", *FAST, "--json", "/proc/quadmpc-x.json"], "--json"),
        (["track", *FAST, "--json", "afile/sub.json"], "--json"),
        (["bench", "--controllers", "smc", "--N", "5", "--markdown", "/proc/quadmpc-x.md"], "--markdown"),
        (["bench", "--controllers", "smc", "--N", "5", "--json", "/proc/quadmpc-x.json"], "--json"),
        (["bench", "--controllers", "smc", "--N", "5", "--out", "/proc/quadmpc-x"], "--out"),
        (["compare", "--quick", "--out", "afile/sub"], "--out"),
        (["compare", "--quick", "--json", "/proc/quadmpc-x.json"], "--json"),
        (["sweep", "--serial", "--runs", "1", "--out", "/proc/quadmpc-x"], "--out"),
        (["codegen", "--N", "5", "--json", "/proc/quadmpc-x.json"], "--json"),
        (["codegen", "--N", "5", "--out", "/proc/quadmpc-x"], "--out"),
    ],
)
def test_unwritable_output_fails_in_one_line_before_any_work(runner, tmp_path, monkeypatch, args, option, one_line_error):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(tmp_path / "build"))
    Path("afile").write_text("a regular file")
    result = runner.invoke(cli, args)
    assert result.exit_code == 2, result.output
    assert option in one_line_error(result)
    # Nothing built, nothing written (the regular file is the only entry).
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_failing_json_leaves_out_as_it_was(runner, tmp_path, monkeypatch):
    import quadmpc.experiments.track

    out, js = tmp_path / "out", tmp_path / "summary.json"
    real = quadmpc.experiments.track.atomic_write_text

    def failing(path, text, **kw):
        if Path(path) == js:
            raise OSError(28, "No space left on device")
        return real(path, text, **kw)

    monkeypatch.setattr(quadmpc.experiments.track, "atomic_write_text", failing)
    result = runner.invoke(cli, ["track", *FAST, "--duration", "0.5", "--out", str(out), "--json", str(js)])
    assert result.exit_code == 1, result.output
    assert "No space left" in result.stderr.strip().splitlines()[-1]
    assert not out.exists() and not js.exists()
    assert list(tmp_path.iterdir()) == []


def test_json_dash_writes_the_summary_to_stdout(runner, tmp_path):
    result = runner.invoke(cli, ["track", *FAST, "--duration", "0.5", "--out", str(tmp_path / "o"), "--json", "-"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)  # stdout holds the JSON only; the table went to stderr
    assert doc["status"] == "ok" and doc["settings"]["plant"] == "pointmass"
    assert "controller" in result.stderr
    assert not (tmp_path / "-").exists() and not Path("-").exists()


def test_reused_out_drops_the_files_of_an_earlier_compare(runner, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    first = runner.invoke(cli, ["track", *FAST, "--duration", "0.5", "--compare", "smc", "--out", str(out)])
    assert first.exit_code == 0, first.output
    assert (out / "smc.npz").is_file()
    second = runner.invoke(cli, ["track", *FAST, "--duration", "0.5", "--out", str(out)])
    assert second.exit_code == 0, second.output
    names = {p.name for p in out.iterdir()}
    assert not any(n.startswith("smc.") for n in names)
    assert "notes.txt" in names and "improved.npz" in names
    assert set(json.loads((out / "summary.json").read_text())["runs"]) == {"improved"}


# ------------------------------------------------------------------ hopeless inputs, early
@pytest.mark.parametrize(
    "args, option, fragment",
    [
        (["--x0", "1e308", "0", "0"], "--x0", "start within 5 m"),
        (["--x0", "100", "0", "0.4"], "--x0", "100 m from the reference start"),
        (["--reference-csv", "big.csv"], "--reference-csv", "not finite"),
        (["--reference-csv", "far.csv"], "--reference-csv", "outside the input box"),
    ],
)
def test_hopeless_inputs_are_rejected_before_any_build(runner, tmp_path, monkeypatch, args, option, fragment, one_line_error):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(tmp_path / "build"))
    Path("big.csv").write_text("t,x,y,z\n0,0,0,0.4\n5,1e308,0,0.4\n10,-1e308,0,0.4\n")
    Path("far.csv").write_text("t,x,y,z\n0,0,0,0.4\n5,1e6,0,0.4\n10,0,0,0.4\n")
    result = runner.invoke(cli, ["track", *FAST, "--duration", "10", *args, "--out", "o"])
    assert result.exit_code == 2, result.output
    line = one_line_error(result)
    assert option in line and fragment in line
    assert not (tmp_path / "build").exists() and not (tmp_path / "o").exists()


def test_csv_with_byte_order_mark_is_accepted(runner, tmp_path):
    csv = tmp_path / "wp.csv"
    csv.write_bytes("\ufefft,x,y,z\n0,0.1,0.01,0.4\n0.5,0.12,0.01,0.4\n1,0.15,0.0,0.4\n".encode("utf-8"))
    result = runner.invoke(cli, ["track", *FAST, "--duration", "1", "--x0", "0.1", "0.01", "0.4",
                                 "--reference-csv", str(csv), "--out", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output


def test_csv_error_names_the_file_once_with_plain_numbers(runner, tmp_path, one_line_error):
    csv = tmp_path / "dup.csv"
    csv.write_text("t,x,y,z\n0,0,0,1\n3,0,0,1\n3,1,0,1\n")
    result = runner.invoke(cli, ["track", *FAST, "--reference-csv", str(csv), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    line = one_line_error(result)
    assert line.count("dup.csv") == 1, line
    assert "np.float64" not in line and "= 3 follows" in line


def test_relative_reference_csv_in_a_config_resolves_against_its_folder(runner, tmp_path, monkeypatch):
    scenario = tmp_path / "scenario"
    scenario.mkdir()
    (scenario / "wp.csv").write_text("t,x,y,z\n0,0.1,0.01,0.4\n1,0.15,0.0,0.4\n")
    (scenario / "s.toml").write_text('reference_csv = "wp.csv"\nplant = "pointmass"\nduration = 1.0\n'
                                     "x0 = [0.1, 0.01, 0.4]\nprogress = false\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    result = runner.invoke(cli, ["track", "--config", str(scenario / "s.toml"), "--out", "o", "--json", "s.json"])
    assert result.exit_code == 0, result.output
    assert Path(json.loads(Path("s.json").read_text())["settings"]["reference_csv"]).resolve() == \
        (scenario / "wp.csv").resolve()


# ------------------------------------------------------------------------------ flags
@pytest.mark.parametrize(
    "args, fragment",
    [
        (["track", "--N", "5", "--N", "10"], "--N given more than once"),
        (["track", "--progress", "--no-progress"], "more than once"),
        (["track", "--json", "a.json", "--json", "b.json"], "--json given more than once"),
        (["bench", "--kmax", "3", "--kmax=4"], "--kmax"),
        (["sweep", "--serial", "--workers", "2"], "--serial and --workers"),
        (["sweep", "--serial", "--scheduler", "tcp://127.0.0.1:1"], "--serial and --scheduler"),
    ],
)
def test_conflicting_and_repeated_options_are_rejected(runner, tmp_path, monkeypatch, args, fragment, one_line_error):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(cli, args)
    assert result.exit_code == 2, result.output
    assert fragment in one_line_error(result)
    assert list(tmp_path.iterdir()) == []


def test_multi_value_options_may_still_repeat(runner, tmp_path):
    result = runner.invoke(cli, ["track", *FAST, "--duration", "0.3", "--compare", "smc", "--compare", "cgmres",
                                 "--out", str(tmp_path / "o"), "--json", str(tmp_path / "s.json")])
    assert result.exit_code == 0, result.output
    assert list(json.loads((tmp_path / "s.json").read_text())["runs"]) == ["improved", "smc", "cgmres"]


def test_sweep_default_scenario_is_random_and_a_deterministic_one_warns(runner, tmp_path):
    from quadmpc.cli.sweep import sweep
    from quadmpc.experiments.names import RANDOM_FAULT_NAMES

    default = next(p.default for p in sweep.params if p.name == "scenario")
    assert default in RANDOM_FAULT_NAMES
    result = runner.invoke(cli, ["sweep", "--serial", "--scenario", "nominal", "--runs", "2", "--controllers", "smc",
                                 "--duration", "0.3", "--plant", "pointmass", "--no-progress",
                                 "--out", str(tmp_path / "s")])
    assert result.exit_code == 0, result.output
    assert "deterministic" in result.stderr


def test_sweep_json_dash_is_stdout(runner, tmp_path):
    result = runner.invoke(cli, ["sweep", "--serial", "--runs", "1", "--controllers", "smc", "--duration", "0.3",
                                 "--plant", "pointmass", "--no-progress", "--out", str(tmp_path / "s"),
                                 "--json", "-"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["controllers"]["smc"]["runs"] == 1


# ---------------------------------------------------------- compare: expected divergence
def _fake_result(name: str, status: ExitStatus = ExitStatus.OK, K: int = 40, spike: float = 0.0,
                 scale: float = 1.0) -> SimResult:
    t = np.arange(K) * 0.1
    ref_p = np.column_stack([0.5 * np.sin(0.3 * t), 0.3 * np.sin(0.6 * t), np.full(K, 0.4)])
    x = np.zeros((K, 12))
    x[:, 0:3] = ref_p + 0.01 * scale * np.sin(t)[:, None]
    u = np.tile([0.0, 0.0, 11.0], (K, 1)) + 0.1 * np.sin(t)[:, None]
    u[:3] += spike
    records = UpdateRecords(t=t, residual_norm=np.full(K, 1e-4), iterations=np.full(K, 5),
                            fallback=np.zeros(K, int), horizon=np.full(K, 10),
                            update_ns=np.full(K, 5_000), solver_ns=np.full(K, 3_000))
    return SimResult(t=t, x=x, u=u, ref_p=ref_p, ref_v=np.zeros((K, 3)), ref_a=np.zeros((K, 3)),
                     records=records, status=status, message="" if status is ExitStatus.OK else "fake",
                     info={"controller": name}, u_min=np.array([-8.0, -8.0, 2.0]),
                     u_max=np.array([8.0, 8.0, 22.0]))


@pytest.mark.parametrize("diverging, code", [({("mcgmres", 1)}, 0), ({("mcgmres", 1), ("improved", 5)}, 1)])
def test_compare_exits_0_when_only_expected_runs_diverge(runner, tmp_path, monkeypatch, diverging, code):
    import quadmpc.experiments.compare

    def fake_fly(scenario, name, **kw):
        bad = (name, scenario.flight.kmax) in diverging
        return _fake_result(name, ExitStatus.DIVERGED if bad else ExitStatus.OK, scale=100.0 if bad else 1.0)

    monkeypatch.setattr(quadmpc.experiments.compare, "fly", fake_fly)
    out = tmp_path / "c"
    result = runner.invoke(cli, ["compare", "--quick", "--only", "grid", "--no-progress", "--out", str(out)])
    assert result.exit_code == code, result.output
    assert "as the experiment expects" in result.stderr
    doc = json.loads((out / "compare.json").read_text())
    assert doc["ok"] is (code == 0)
    report = (out / "report.md").read_text()
    assert "mcgmres N=5 kmax=1: **diverged** (expected" in report


def test_compare_reused_out_drops_figures_of_experiments_not_flown(runner, tmp_path, monkeypatch):
    import quadmpc.experiments.compare

    monkeypatch.setattr(quadmpc.experiments.compare, "fly", lambda scenario, name, **kw: _fake_result(name))
    out = tmp_path / "c"
    assert runner.invoke(cli, ["compare", "--quick", "--only", "grid", "--no-progress", "--out", str(out)]).exit_code == 0
    assert (out / "grid_inputs.png").is_file()
    assert runner.invoke(cli, ["compare", "--quick", "--only", "gust_small", "--no-progress",
                               "--out", str(out)]).exit_code == 0
    assert not (out / "grid_inputs.png").exists() and (out / "gust_small_inputs.png").is_file()


# ----------------------------------------------------------------------------- figures
def test_track_figures_have_titles_distinct_styles_and_settled_input_range():
    from quadmpc.experiments.plotting import FIGURE_TITLES, FIGURES

    runs = {"improved": _fake_result("improved", spike=30.0), "mcgmres": _fake_result("mcgmres")}
    for name, make in FIGURES.items():
        fig = make(runs, title=FIGURE_TITLES[name])
        assert fig._suptitle is not None and fig._suptitle.get_text() == FIGURE_TITLES[name]
    fig = FIGURES["inputs"](runs)
    ax = fig.axes[0]
    lines = [line for line in ax.get_lines() if line.get_label() in runs]
    assert len({(line.get_linestyle(), line.get_linewidth()) for line in lines}) == 2
    # The 30 N spike of the first 0.3 s does not set the range: the settled inputs (±0.1 N) do.
    low, high = ax.get_ylim()
    assert high - low < 1.0
    # Said above the axes, not over the data.
    assert not ax.texts and any("clipped" in text.get_text() for text in fig.texts)


def test_a_diverged_run_does_not_set_the_scale():
    from quadmpc.experiments.plotting import plot_position_errors

    runs = {"ok": _fake_result("ok"), "gone": _fake_result("gone", ExitStatus.DIVERGED, scale=1000.0)}
    fig = plot_position_errors(runs)
    low, high = fig.axes[0].get_ylim()
    assert high - low < 0.1  # the ok run's ±0.01 m, not the diverged run's ±10 m


def test_csv_waypoints_are_marked(runner, tmp_path):
    from quadmpc.experiments.plotting import plot_trajectory_3d

    fig = plot_trajectory_3d({"a": _fake_result("a")}, waypoints=[[0, 0, 0.4], [0.5, 0.3, 0.4]])
    labels = [c.get_label() for c in fig.axes[0].collections]
    assert "waypoints" in labels


def test_animation_reports_progress_and_writes_every_frame(tmp_path):
    from PIL import Image

    from quadmpc.experiments.animation import animate_trajectory

    calls = []
    path = animate_trajectory(_fake_result("a"), tmp_path / "a.gif", max_frames=12,
                              progress=lambda k, n: calls.append((k, n)))
    assert calls[0] == (1, 12) and calls[-1] == (12, 12) and len(calls) == 12
    with Image.open(path) as im:
        assert im.n_frames == 12


# ----------------------------------------------------------------------- reports and CI
def test_bench_report_keeps_quoted_figures_apart_with_their_source():
    from quadmpc.experiments.bench import PEERS_SOURCE, BenchReport, BenchSettings, render_markdown

    report = BenchReport(settings=BenchSettings(horizons=(5,), controllers=("smc",)),
                         machine={"cpu": "Some CPU", "cores": 2}, rows=())
    text = render_markdown(report)
    measured, quoted = text.split("## Quoted figures")
    assert "## Measured by this run" in measured and "Machine: Some CPU" in measured
    assert "acados" not in measured and "Zen 4" not in measured
    assert "not measured by this run" in quoted and "design reference" in quoted and "2026-12-14" in quoted
    assert report.to_dict()["quoted_sources"]["peers_us"] == dict(PEERS_SOURCE)


def test_ci_publishes_the_timing_table_into_the_job_summary(tmp_path):
    report = tmp_path / "bench.md"
    report.write_text("# quadmpc bench\n\nMachine: Some CPU, 2 cores\n\n| controller | N |\n|---|---|\n")
    summary = tmp_path / "summary.md"
    env = dict(os.environ, GITHUB_STEP_SUMMARY=str(summary))
    done = subprocess.run(["bash", str(CHECKOUT / ".ci" / "publish-report"), str(report)], env=env, check=True,
                          capture_output=True, text=True)
    assert "Machine: Some CPU" in done.stdout
    assert "Machine: Some CPU" in summary.read_text() and "| controller | N |" in summary.read_text()
    env.pop("GITHUB_STEP_SUMMARY")
    done = subprocess.run(["bash", str(CHECKOUT / ".ci" / "publish-report"), str(report)], env=env, check=True,
                          capture_output=True, text=True)
    assert "| controller | N |" in done.stdout


def test_top_level_help_lists_sweep(runner):
    result = runner.invoke(cli, ["--help"])
    assert result.exit_code == 0
    assert "\n  sweep " in result.output




@pytest.mark.parametrize(
    "args, key",
    [
        (["bench", "--N", "5", "--controllers", "smc", "--duration", "0.5", "--repeat", "1", "--no-progress"], "rows"),
        (["codegen", "--N", "5"], "kernels"),
    ],
)
def test_json_dash_is_stdout_for_bench_and_codegen(runner, tmp_path, monkeypatch, args, key):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(cli, [*args, "--json", "-"])
    assert result.exit_code == 0, result.output
    assert key in json.loads(result.stdout)
    assert list(tmp_path.iterdir()) == []
