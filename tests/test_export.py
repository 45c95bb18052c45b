"""`quadmpc export`: the exported C controller.

Every test compiles the export in a temporary folder. References and
tolerances:

- double export vs the Python fused controller (quadmpc.quadrotor.sim.simulate on the
  point-mass plant, the paper's lissajous, N = 10, k_max = 5, 3 s): applied
  inputs to 1e-12 N (measured: identical bits);
- aarch64 (qemu) vs x86-64 runs of the same export: inputs to 1e-12 N;
- float32 export vs the double export, 10 s: input RMSE <= 1e-3 N, max
  |du| <= 5e-2 N, positions <= 1e-3 m, median ||F|| within 5 % (measured
  1.7e-5 N, 1.2e-4 N, 3e-6 m; over 30 s 2.5e-3 N RMSE, see docs/export.md);
- every build under -std=c99 -Wall -Wextra -Werror -pedantic, no diagnostic.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from quadmpc.engine import crossbuild
from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.estimation import EstimatorSettings
from quadmpc.engine.export import MANIFEST, ExportError, ExportSettings, write_folder
from quadmpc.quadrotor.export import LISSAJOUS_SAMPLES_C, export_controller
from quadmpc.quadrotor.plants import PointMassPlant
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.sim import simulate

CONFIG = ControllerConfig(name="improved", horizon=10, kmax=5)
SHORT = 30  # updates (3 s) for the exact comparisons


def _rows(text):
    return np.array([[float(v) for v in line.split()] for line in text.splitlines() if not line.startswith("#")])


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    double = export_controller(CONFIG, root / "double", ExportSettings(example_duration=3.0))
    single = export_controller(CONFIG, root / "float32", ExportSettings(precision="float32", example_duration=3.0))
    return {"double": double.path, "float32": single.path}


def _example(target, folder, out, flags=("-O2",)):
    out.mkdir(parents=True, exist_ok=True)
    exe = out / f"example-{target}"
    diag = crossbuild.link_executable(target, [folder / "qmpc.c", folder / "main.c"], exe, flags=flags)
    assert diag == ""
    return exe


def test_layout_and_manifest(exported):
    folder = exported["double"]
    assert sorted(os.listdir(folder)) == sorted(["qmpc.c", "qmpc.h", "main.c", "README.md", MANIFEST])
    manifest = json.loads((folder / MANIFEST).read_text())
    assert manifest["precision"] == "double" and manifest["horizon"] == 10
    header = (folder / "qmpc.h").read_text()
    assert f"#define QMPC_SIZEOF {manifest['sizeof_bytes']}" in header
    assert "typedef double qmpc_real;" in header
    assert "typedef float qmpc_real;" in (exported["float32"] / "qmpc.h").read_text()
    source = (folder / "qmpc.c").read_text()
    includes = [line.strip() for line in source.splitlines() if line.strip().startswith("#include")]
    assert set(includes) == {"#include <math.h>", '#include "qmpc.h"'}
    assert "clock_gettime" not in source and "malloc" not in source


@pytest.mark.parametrize("target", ["host", "clang"])
@pytest.mark.parametrize("precision", ["double", "float32"])
def test_strict_build_without_a_diagnostic(exported, tmp_path, target, precision, need_target):
    need_target(target)
    folder = exported[precision]
    for name in ("qmpc.c", "main.c"):
        assert crossbuild.compile_object(target, folder / name, tmp_path / f"{name}.o", flags=("-O2",)) == ""


def test_closed_loop_equals_python_fused_controller(exported, tmp_path, need_target):
    need_target("host")
    exe = _example("host", exported["double"], tmp_path)
    c = _rows(crossbuild.run_executable("host", exe, [str(SHORT)]))
    ctrl = make_controller(CONFIG)
    py = simulate(ctrl, Lissajous(), PointMassPlant(), duration=SHORT * CONFIG.dt)
    u_py = np.asarray(py.u)[:SHORT]
    x_py = np.asarray(py.x)[:SHORT, :6]
    assert c.shape[0] == SHORT
    np.testing.assert_allclose(c[:, 8:11], u_py, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c[:, 2:8], x_py, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(c[:, 11].astype(int), np.asarray(py.records.fallback)[:SHORT])
    assert 0 < np.count_nonzero(c[:, 11] == 1) < SHORT  # both laws fly: the Lyapunov check is exercised


def test_float32_within_its_stated_tolerance(exported, tmp_path, need_target):
    need_target("host")
    n = 100
    d = _rows(crossbuild.run_executable("host", _example("host", exported["double"], tmp_path / "d"), [str(n)]))
    f = _rows(crossbuild.run_executable("host", _example("host", exported["float32"], tmp_path / "f"), [str(n)]))
    du = f[:, 8:11] - d[:, 8:11]
    assert np.sqrt(np.mean(du**2)) <= 1e-3
    assert np.max(np.abs(du)) <= 5e-2
    assert np.max(np.abs(f[:, 2:5] - d[:, 2:5])) <= 1e-3
    assert abs(np.median(f[:, 12]) - np.median(d[:, 12])) <= 0.05 * np.median(d[:, 12])


def test_aarch64_under_qemu_equals_x86(exported, tmp_path, need_target):
    need_target("host")
    need_target("aarch64")
    x86 = _rows(crossbuild.run_executable("host", _example("host", exported["double"], tmp_path), [str(SHORT)]))
    arm = _rows(crossbuild.run_executable("aarch64", _example("aarch64", exported["double"], tmp_path), [str(SHORT)]))
    np.testing.assert_allclose(arm[:, 8:11], x86[:, 8:11], rtol=0, atol=1e-12)


@pytest.mark.parametrize("precision", ["double", "float32"])
def test_cortex_m7_build_and_sizes(exported, tmp_path, precision, record_property, need_target):
    need_target("cortex-m7")
    folder = exported[precision]
    obj = tmp_path / "qmpc.o"
    # The build also proves sizeof(qmpc_t) == QMPC_SIZEOF on the target (a compile-time check in qmpc.c).
    assert crossbuild.compile_object("cortex-m7", folder / "qmpc.c", obj, flags=("-O2",)) == ""
    sizes = crossbuild.section_sizes("cortex-m7", obj)
    state = json.loads((folder / MANIFEST).read_text())["sizeof_bytes"]
    record_property("cortex_m7_text_data_bss_state", (sizes.text, sizes.data, sizes.bss, state))
    print(f"Cortex-M7 {precision}: .text {sizes.text} .data {sizes.data} .bss {sizes.bss} state {state} bytes")
    assert sizes.data == 0 and sizes.bss == 0  # no file-scope mutable state
    assert 0 < sizes.text


DRIVER = r"""
#include <math.h>
#include <stdio.h>
#include "qmpc.h"
""" + LISSAJOUS_SAMPLES_C + r"""int main(void) {
  static qmpc_t a, b, c;
  static qmpc_real ps[QMPC_NREF];
  qmpc_real x[6] = {0.1, 0.01, 0.01, 0, 0, 0}, ua[10][3], u[3], ub[3];
  qmpc_status_t st;
  int k, j, bad = 0;
  qmpc_init(&a); qmpc_init(&b); qmpc_init(&c);
  samples(0, ps);
  qmpc_reset(&a, 0, x, ps, 0);
  for (k = 0; k < 10; ++k) { samples(0.1 * k, ps); qmpc_update(&a, 0.1 * k, x, ps, ua[k], 0); }
  /* two controllers side by side, interleaved: each must equal the one run alone */
  samples(0, ps);
  qmpc_reset(&b, 0, x, ps, 0); qmpc_reset(&c, 0, x, ps, 0);
  for (k = 0; k < 10; ++k) {
    samples(0.1 * k, ps);
    qmpc_update(&b, 0.1 * k, x, ps, u, 0);
    qmpc_update(&c, 0.1 * k, x, ps, ub, 0);
    for (j = 0; j < 3; ++j) bad += (u[j] != ua[k][j]) + (ub[j] != ua[k][j]);
  }
  printf("side_by_side_mismatches %d\n", bad);
  /* a NaN state never reaches the actuators */
  x[0] = NAN;
  qmpc_update(&b, 1.0, x, ps, u, &st);
  printf("nan_state %d %d %d %d\n", isfinite(u[0]) && isfinite(u[1]) && isfinite(u[2]), st.fallback,
         u[2] >= 2.0 && u[2] <= 22.0, qmpc_reset(&b, 0, x, ps, 0));
  /* bad global parameters are refused and change nothing */
  {
    qmpc_real pg[QMPC_NP_GLOBAL];
    for (j = 0; j < QMPC_NP_GLOBAL; ++j) pg[j] = 1;
    pg[3] = INFINITY;
    printf("set_global_inf %d\n", qmpc_set_global(&b, pg));
  }
  return 0;
}
"""


def test_reentrant_and_safe(exported, tmp_path, need_target):
    need_target("host")
    folder = exported["double"]
    driver = tmp_path / "driver.c"
    driver.write_text(DRIVER)
    exe = tmp_path / "driver"
    assert crossbuild.link_executable("host", [folder / "qmpc.c", driver], exe, flags=("-O1", f"-I{folder}")) == ""
    out = dict(line.split(" ", 1) for line in crossbuild.run_executable("host", exe).splitlines())
    assert out["side_by_side_mismatches"] == "0"
    assert out["nan_state"] == "1 2 1 -1"  # finite, fallback 2 (non-finite state), inside the box; reset refuses
    assert out["set_global_inf"] == "-1"


# ---------------------------------------------------------------- bad input, nothing written


@pytest.mark.parametrize(
    "config, match",
    [
        (ControllerConfig(name="ipopt"), "cannot be exported"),
        (ControllerConfig(name="improved-python"), "cannot be exported"),
        (ControllerConfig(name="improved", adaptive=True), "adaptive horizon"),
        (ControllerConfig(name="improved", offset_free=True), "offset_free"),
        (ControllerConfig(name="improved", estimator=EstimatorSettings()), "estimator"),
        (ControllerConfig(name="improved", first_interval="update", rate=20.0), "first_interval"),
    ],
)
def test_unsupported_configuration_writes_nothing(tmp_path, config, match):
    with pytest.raises(ExportError, match=match):
        export_controller(config, tmp_path / "out")
    assert os.listdir(tmp_path) == []


def test_folder_with_other_files_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ExportError, match="holds other files"):
        export_controller(CONFIG, out)
    assert os.listdir(out) == ["notes.txt"] and (out / "notes.txt").read_text() == "mine"


def test_unwritable_location_is_refused(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ExportError, match="not a directory"):
        export_controller(CONFIG, blocker / "out")
    monkeypatch.setattr("quadmpc.engine.export.os.access", lambda path, mode: False)  # root ignores chmod
    with pytest.raises(ExportError, match="not writable"):
        export_controller(CONFIG, tmp_path / "out")
    assert sorted(os.listdir(tmp_path)) == ["file"]


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="precision"):
        ExportSettings(precision="half")
    with pytest.raises(ExportError, match="prefix"):
        ExportSettings(prefix="9lives")


def test_previous_export_replaced_only_with_overwrite(exported, tmp_path):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(exported["double"], out)
    with pytest.raises(ExportError, match="previous export"):
        export_controller(CONFIG, out, ExportSettings(example_duration=3.0))
    result = export_controller(CONFIG, out, ExportSettings(example_duration=3.0, overwrite=True))
    assert sorted(os.listdir(out)) == sorted(result.files)
    assert [p for p in os.listdir(tmp_path) if p.startswith(".")] == []


def test_failed_write_leaves_nothing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(OSError):
        write_folder(out, {"ok.txt": "x", "sub/missing.txt": "y"}, overwrite=False)
    assert os.listdir(tmp_path) == []


def test_cli_export(tmp_path):
    from click.testing import CliRunner

    from quadmpc.cli import cli

    runner = CliRunner()
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "x.c").write_text("")
    bad = runner.invoke(cli, ["export", "--out", str(taken)])
    assert bad.exit_code == 2 and "holds other files" in bad.output
    out = tmp_path / "qmpc32"
    ok = runner.invoke(cli, ["export", "--N", "5", "--float32", "--out", str(out), "--json", str(tmp_path / "m.json")])
    assert ok.exit_code == 0, ok.output
    manifest = json.loads((tmp_path / "m.json").read_text())
    assert manifest["precision"] == "float32" and manifest["horizon"] == 5
    assert sorted(os.listdir(out)) == sorted(manifest["files"] + [MANIFEST])


def test_general_ocp_export_equals_engine(tmp_path, need_target):
    """Any OCP the engine solves: the cart-pole example (no stage parameters, 1 input, RK4 model).

    Reference: the Python engine (quadmpc.engine.Engine, one fused call per
    update) fed with the states the exported closed loop printed (exact
    %.17g); applied inputs to 1e-12 N.
    """
    need_target("host")
    from quadmpc.engine.settings import EngineSettings
    from quadmpc.engine.solver import Engine
    from quadmpc.examples import cartpole
    from quadmpc.engine.export import export_problem

    s = cartpole.CartPoleSettings(horizon=10)
    problem = cartpole.problem(s)
    es = EngineSettings(kmax=5)
    res = export_problem(problem, es, tmp_path / "cartpole", example_steps=40)
    folder = res.path
    for target in ("host", "clang"):
        if need_target(target, optional=True):
            for name in ("qmpc.c", "main.c"):
                assert crossbuild.compile_object(target, folder / name, tmp_path / f"{target}-{name}.o",
                                                 flags=("-O2",)) == ""
    rows = _rows(crossbuild.run_executable("host", _example("host", folder, tmp_path), ["40"]))
    assert rows.shape == (40, 1 + 1 + 4 + 1 + 3)
    eng = Engine(problem.description, es.replace(dt=problem.dt))
    eng.p_global[:] = problem.p_global
    eng.reset(0.0, np.asarray(problem.x0), p_stage=np.zeros((eng.N + 1, 0)))
    u_py = np.array([eng.update(r[1], r[2:6])[eng.oi["u"]].copy() for r in rows])
    np.testing.assert_allclose(rows[:, 6:7], u_py, rtol=0, atol=1e-12)
    assert np.all(np.abs(rows[:, 6]) <= s.force_max)


def test_readme_states_only_this_exports_sizes(exported):
    """Every byte count in an export's README.md is the one computed for it (no typed numbers)."""
    import re

    for folder in exported.values():
        state = json.loads((folder / MANIFEST).read_text())["sizeof_bytes"]
        numbers = {int(n) for n in re.findall(r"(\d+) bytes", (folder / "README.md").read_text())}
        assert numbers == {state}


def test_overwrite_with_another_prefix_leaves_no_old_file(exported, tmp_path):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(exported["double"], out)
    result = export_controller(CONFIG, out, ExportSettings(example_duration=3.0, overwrite=True, prefix="abc"))
    assert sorted(os.listdir(out)) == sorted(result.files) == sorted(["abc.c", "abc.h", "main.c", "README.md", MANIFEST])


def test_template_markers_must_match_their_values():
    from quadmpc.engine.export_c import fill

    with pytest.raises(ValueError, match="without a value"):
        fill("export_controller_head.c", prefix="qmpc")
    with pytest.raises(ValueError, match="without a marker"):
        fill("export_controller_head.c", prefix="qmpc", ABOUT="x", EXTRA=1)
    assert "@" not in fill("export_controller_head.c", prefix="qmpc", ABOUT="x")
