"""The CI cannot pass with the export and cross tests skipped.

Two halves: the tests' guard (tests/conftest.py) fails a "toolchain missing" test when
``QUADMPC_REQUIRE_TOOLCHAINS=1`` (which .ci/run exports for its whole run) and skips it otherwise;
``.ci/install-toolchains.sh`` exits 1 when the toolchains are required and it cannot install them.
The script runs here with ``PATH`` limited to a folder of stand-ins (``id`` printing the user id to
simulate a non-root user or root, a recording ``apt-get``, fake cross tools), so no package is
installed and the result does not depend on what this machine has.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / ".ci" / "install-toolchains.sh"
TOOLS = ("clang", "arm-none-eabi-size", "aarch64-linux-gnu-gcc", "qemu-aarch64")


def _stub(folder: Path, name: str, body: str) -> None:
    path = folder / name
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(0o755)


def _machine(tmp_path: Path, *, uid: int, apt: str | None, tools: bool = False) -> Path:
    """A ``PATH`` folder: ``id -u`` prints ``uid``; ``apt-get`` (absent when ``apt`` is None) appends its
    arguments to ``apt.log`` and exits 0 (``apt="ok"``) or 100 (``apt="fail"``); with ``tools`` every cross
    tool, newlib's specs and a python3 with a Python.h are there."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    _stub(bin_dir, "id", f"echo {uid}")
    include = tmp_path / "include"
    include.mkdir()
    if tools:
        (include / "Python.h").write_text("")
        (tmp_path / "nosys.specs").write_text("")
        for tool in TOOLS:
            _stub(bin_dir, tool, "exit 0")
        _stub(bin_dir, "arm-none-eabi-gcc", f"echo {tmp_path / 'nosys.specs'}")
    _stub(bin_dir, "python3", f"echo {include}")
    if apt is not None:
        _stub(bin_dir, "apt-get", f'echo "$@" >> {tmp_path / "apt.log"}; exit {0 if apt == "ok" else 100}')
    return bin_dir


def _install(bin_dir: Path, required: bool) -> subprocess.CompletedProcess:
    env = {"PATH": str(bin_dir), "HOME": str(bin_dir.parent)}
    if required:
        env["QUADMPC_REQUIRE_TOOLCHAINS"] = "1"
    # The shell by absolute path: PATH holds only the stand-ins.
    return subprocess.run(["/bin/sh", str(SCRIPT)], env=env, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize(
    ("uid", "apt", "why"),
    [
        (1000, "ok", "not root"),
        (0, None, "no apt-get"),
        (0, "fail", "apt-get install failed"),
        (0, "ok", "still missing"),  # apt-get "succeeds" but the tools are still not there
    ],
)
def test_install_script_fails_when_required_and_it_cannot_install(tmp_path, uid, apt, why):
    bin_dir = _machine(tmp_path, uid=uid, apt=apt)
    res = _install(bin_dir, required=True)
    assert res.returncode == 1, res.stdout + res.stderr
    assert why in res.stderr and "QUADMPC_REQUIRE_TOOLCHAINS=1" in res.stderr
    assert "clang" in res.stdout + res.stderr  # names what is missing
    log = tmp_path / "apt.log"
    if uid != 0:
        assert not log.exists()  # a non-root user never tries apt-get
    elif apt is not None:
        assert log.read_text().splitlines()[0].startswith("update")


@pytest.mark.parametrize(("uid", "apt"), [(1000, "ok"), (0, None), (0, "fail")])
def test_install_script_only_reports_when_not_required(tmp_path, uid, apt):
    """A local ``make test`` where nothing can be installed goes on: the tests that need a tool skip."""
    res = _install(_machine(tmp_path, uid=uid, apt=apt), required=False)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "skip" in res.stdout and "missing: clang" in res.stdout


@pytest.mark.parametrize("uid", [0, 1000])
def test_install_script_passes_when_everything_is_there(tmp_path, uid):
    bin_dir = _machine(tmp_path, uid=uid, apt="fail", tools=True)
    res = _install(bin_dir, required=True)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "all present" in res.stdout
    assert not (tmp_path / "apt.log").exists()


def test_ci_run_requires_the_toolchains_for_the_whole_run():
    """.ci/run exports the variable (not only for the install step), so the test run's guard sees it."""
    lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    export = lines.index("export QUADMPC_REQUIRE_TOOLCHAINS=1")
    tests = next(i for i, line in enumerate(lines) if line.startswith("make test"))
    assert export < tests


def test_guard_fails_when_required_and_skips_otherwise(toolchain_missing, monkeypatch):
    monkeypatch.setenv("QUADMPC_REQUIRE_TOOLCHAINS", "1")
    with pytest.raises(pytest.fail.Exception, match="cc-from-nowhere"):
        toolchain_missing("cc-from-nowhere not found")
    with pytest.raises(pytest.fail.Exception):
        toolchain_missing("cc-from-nowhere not found", optional=True)
    monkeypatch.delenv("QUADMPC_REQUIRE_TOOLCHAINS")
    with pytest.raises(pytest.skip.Exception, match="cc-from-nowhere"):
        toolchain_missing("cc-from-nowhere not found")
    assert toolchain_missing("cc-from-nowhere not found", optional=True) is None


@pytest.mark.parametrize(("required", "outcome"), [(True, "1 failed"), (False, "1 skipped")])
def test_missing_compiler_fails_a_cross_test_when_required(tmp_path, required, outcome):
    """A real cross test (test_embed's host build) with the host compiler pointed at a missing program:
    with the variable set it fails, naming the compiler; without, it skips."""
    env = {k: v for k, v in os.environ.items() if k != "QUADMPC_REQUIRE_TOOLCHAINS"}
    env["CC"] = str(tmp_path / "no-such-cc")
    if required:
        env["QUADMPC_REQUIRE_TOOLCHAINS"] = "1"
    res = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfs",
         "tests/test_embed.py::test_values_equal_casadi"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )
    assert outcome in res.stdout, res.stdout + res.stderr
    assert "no-such-cc not found" in res.stdout
    assert res.returncode == (1 if required else 0)
