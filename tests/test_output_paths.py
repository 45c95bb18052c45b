"""Output paths that cannot work are refused before any work; devices such as /dev/null are written in place."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from quadmpc.cli import cli
from quadmpc.engine.io import (
    OutputPathError,
    atomic_write_text,
    check_output_dir,
    check_output_file,
    staged_directory,
)

FAST = ["--plant", "pointmass", "--controller", "smc", "--duration", "1", "--no-progress"]
NAME_MAX = os.pathconf("/tmp", "PC_NAME_MAX") if hasattr(os, "pathconf") else 255
# tempfile's sibling of a target: "." + name + "." + 8 random characters + ".tmp" (+ the target's suffix).
SIBLING = 1 + 1 + 8 + 4

needs_dev_null = pytest.mark.skipif(not (os.path.exists("/dev/null") and stat.S_ISCHR(os.stat("/dev/null").st_mode)),
                                    reason="no /dev/null character device")


# ------------------------------------------------------------------ the checks
@pytest.mark.parametrize("check", [check_output_dir, check_output_file])
def test_an_empty_path_is_refused(check):
    with pytest.raises(OutputPathError, match="empty"):
        check("")


def test_the_longest_folder_name_that_staging_can_hold_is_accepted_and_one_more_is_refused(tmp_path):
    longest = tmp_path / ("a" * (NAME_MAX - SIBLING))
    check_output_dir(longest)
    with staged_directory(longest) as stage:  # the check's margin is what staging really needs
        (stage / "x.txt").write_text("x")
    assert (longest / "x.txt").is_file()
    with pytest.raises(OutputPathError, match=f"is {NAME_MAX - SIBLING + 1} bytes long, at most {NAME_MAX - SIBLING}"):
        check_output_dir(tmp_path / ("b" * (NAME_MAX - SIBLING + 1)))
    with pytest.raises(OutputPathError, match="bytes long"):
        check_output_dir(tmp_path / ("c" * 300) / "sub")  # a parent to create that cannot be
    assert sorted(p.name for p in tmp_path.iterdir()) == [longest.name]


def test_the_longest_file_name_that_an_atomic_write_can_hold_is_accepted(tmp_path):
    room = NAME_MAX - SIBLING - len(".json")
    target = tmp_path / ("a" * (room - len(".json")) + ".json")
    check_output_file(target)
    atomic_write_text(target, "{}\n")
    assert target.read_text() == "{}\n"
    with pytest.raises(OutputPathError, match="bytes long"):
        check_output_file(tmp_path / ("b" * (room - len(".json") + 1) + ".json"))


@needs_dev_null
def test_dev_null_is_accepted_and_written_in_place():
    assert check_output_file("/dev/null") == Path("/dev/null")
    atomic_write_text("/dev/null", "discarded\n")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)  # not replaced by a regular file


# ---------------------------------------------------------------- the commands
@pytest.mark.parametrize("args, option, fragment", [
    (["track", *FAST, "--out", ""], "--out", "empty"),
    (["track", *FAST, "--json", ""], "--json", "empty"),
    (["track", *FAST, "--out", "-"], "--out", "standard output"),
    (["bench", "--controllers", "smc", "--N", "5", "--markdown", "-"], "--markdown", "standard output"),
    (["sweep", "--serial", "--runs", "1", "--out", "-"], "--out", "standard output"),
    (["compare", "--quick", "--out", ""], "--out", "empty"),
    (["track", *FAST, "--out", "x" * 300], "--out", "300 bytes long"),
    (["track", *FAST, "--out", "d/" + "x" * 300 + "/e"], "--out", "300 bytes long"),
])
def test_unusable_output_paths_are_refused_before_any_work(runner, tmp_path, monkeypatch, args, option, fragment, one_line_error):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(tmp_path / "build"))
    (tmp_path / "earlier.txt").write_text("kept")
    result = runner.invoke(cli, args)
    assert result.exit_code == 2, result.output
    message = one_line_error(result)
    assert option in message and fragment in message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["earlier.txt"]  # nothing built or written


@needs_dev_null
def test_json_to_dev_null_is_accepted(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(cli, ["track", *FAST, "--out", "o", "--json", "/dev/null"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "o" / "summary.json").is_file()
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_a_folder_named_dash_is_still_possible(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(cli, ["track", *FAST, "--out", "./-"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "-" / "summary.json").is_file()
