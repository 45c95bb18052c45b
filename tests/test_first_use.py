"""``make build`` leaves nothing for a first ``quadmpc track`` of a documented command to compile.

``quadmpc codegen`` (what ``make build`` runs) builds :func:`quadmpc.quadrotor.kernels.default_kernels`
into a fresh kernel cache; then every ``quadmpc track`` command of the command-line block of README.md and
of docs/experiments.md, and ``track --preset offset-free``, flies 1 s from that cache. Every kernel it
loads (each :func:`quadmpc.engine.native.build` and the compiled step entry's
:func:`quadmpc.engine.pystep.load`) must report "reused", must be a library codegen listed, and nothing
may log "building native kernel": a command that needs a kernel default_kernels does not list fails here.
"""

from __future__ import annotations

import json
import logging
import re
import shlex
from pathlib import Path

import pytest
from click.testing import CliRunner

from quadmpc.cli import cli

ROOT = Path(__file__).resolve().parents[1]
#: Commands asked of the first use beyond the documented ones.
EXTRA = ("track --preset offset-free",)


def _sh_blocks(text: str) -> list[str]:
    return re.findall(r"```sh\n(.*?)```", text, flags=re.S)


def _track_commands(text: str) -> list[str]:
    """``track ...`` (without ``quadmpc``, comments and ``--out``) of every ``quadmpc track`` line of ``text``'s
    sh blocks."""
    found = []
    for block in _sh_blocks(text):
        # A command continued with a backslash is one command.
        for line in block.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            if words[:2] != ["quadmpc", "track"]:
                continue
            if "--out" in words:
                i = words.index("--out")
                del words[i:i + 2]
            found.append(shlex.join(words[1:]))
    return found


def _documented() -> list[str]:
    readme = (ROOT / "README.md").read_text()
    command_line = readme.split("## Command line", 1)[1].split("\n## ", 1)[0]
    commands = _track_commands(command_line) + _track_commands((ROOT / "docs" / "experiments.md").read_text())
    return list(dict.fromkeys(commands + list(EXTRA)))


COMMANDS = _documented()


def test_documented_track_commands_are_found():
    """The parse above finds README.md's two track commands (so the test below cannot pass on none)."""
    assert "track --trajectory lissajous --compare mcgmres ipopt" in COMMANDS
    assert "track --plant rotorpy --controller cgmres --preset offset-free" in COMMANDS


@pytest.fixture(scope="module")
def fresh_cache(tmp_path_factory):
    """(folder, libraries): ``quadmpc codegen`` into an empty kernel cache, and the libraries it listed."""
    cache = tmp_path_factory.mktemp("first-use") / "build"
    listing = cache.parent / "kernels.json"
    res = CliRunner().invoke(cli, ["codegen", "--out", str(cache), "--json", str(listing)])
    assert res.exit_code == 0, res.output
    kernels = json.loads(listing.read_text())["kernels"]
    assert all(k["action"] == "built" or k["action"] == "reused" for k in kernels), kernels
    return cache, {Path(k["library"]).name for k in kernels}


@pytest.fixture
def loaded(monkeypatch):
    """(name, action, library file name) of every kernel loaded from here on."""
    from quadmpc.engine import native, pystep

    seen = []
    build, load = native.build, pystep.load

    def spy_build(spec, *args, **kwargs):
        lib = build(spec, *args, **kwargs)
        seen.append((spec.name, lib.report.action, lib.path.name))
        return lib

    def spy_load(*args, **kwargs):
        entry = load(*args, **kwargs)
        seen.append((pystep.MODULE, entry.reason, Path(getattr(entry.module, "__file__", "")).name))
        return entry

    monkeypatch.setattr(native, "build", spy_build)
    monkeypatch.setattr(pystep, "load", spy_load)
    return seen


@pytest.mark.parametrize("command", COMMANDS)
def test_first_track_compiles_nothing(fresh_cache, loaded, command, tmp_path, monkeypatch, caplog):
    if "rotorpy" in command:
        pytest.importorskip("rotorpy")
    cache, libraries = fresh_cache
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(cache))
    caplog.set_level(logging.INFO, logger="quadmpc")
    args = [*shlex.split(command), "--duration", "1", "--no-progress", "--out", str(tmp_path / "out")]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    assert loaded, "no kernel was loaded: the spies missed the build path"
    assert [k for k in loaded if k[1] != "reused"] == [], loaded
    assert {k[2] for k in loaded} <= libraries, loaded
    assert "building native kernel" not in caplog.text
    assert re.search(r"\bbuilt \S+ in [0-9.]+ s", caplog.text) is None, caplog.text
