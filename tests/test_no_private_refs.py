"""The code speaks to its users: no pointers a reader of the repository cannot follow.

The package's sources (``quadmpc/**/*.py``), the C templates (``codegen/templates/*``) and the ``--help``
of every command cite neither a private spec ("SPEC §N") nor the issue tracker ("issue N", "#N"), carry no
commit hashes or dated re-run diaries, and point at no README section (the README is an overview; the
details live in ``docs/*.md``, which those texts name instead). ``tests/test_docs_tables.py`` holds the
documentation pages to the same rules.
"""

from __future__ import annotations

from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from quadmpc.cli import cli

ROOT = Path(__file__).resolve().parents[1]

SOURCES = sorted((ROOT / "quadmpc").rglob("*.py")) + sorted(p for p in (ROOT / "codegen" / "templates").iterdir()
                                                             if p.is_file())

def _ids(paths):
    return [str(p.relative_to(ROOT)) for p in paths]


@pytest.mark.parametrize("path", SOURCES, ids=_ids(SOURCES))
def test_sources_cite_no_private_notes(path, find_history):
    """No spec sections, issue numbers, commit hashes, dated re-runs or README sections in the code's text."""
    found = find_history(path.read_text(encoding="utf-8"), readme_sections=True)
    assert not found, f"{path.relative_to(ROOT)}: {found}"


def _commands() -> list[list[str]]:
    ctx = click.Context(cli)
    return [[]] + [[name] for name in cli.list_commands(ctx)]


@pytest.mark.parametrize("args", _commands(), ids=lambda a: " ".join(["quadmpc", *a]))
def test_help_cites_no_private_notes(args, find_history):
    """``quadmpc [COMMAND] --help`` speaks in the words of the paper and the docs pages."""
    result = CliRunner().invoke(cli, [*args, "--help"], terminal_width=200)
    assert result.exit_code == 0, result.output
    # Words wrapped over two lines are one phrase to a reader ("issue\n10").
    found = find_history(" ".join(result.output.split()), readme_sections=True)
    assert not found, f"quadmpc {' '.join(args)} --help: {found}"


def test_the_rules_catch_what_they_ban(find_history):
    """Each rule fires on the kind of text it names and not on code that merely looks like it."""
    for text in ("SPEC §8", "issue 10's vehicle", "issue\n    10", "see #12", "main f1246d4", "re-run on 2026-12-14",
                 "measured 14:05", "README, \"Export\"", "(README)"):
        assert find_history(text, readme_sections=True), text
    for text in ("FIELD_SPECS", "x[9:12]", "period_out[:n, 7:10]", "README.md", "paper §4.1", "0x7f"):
        assert not find_history(text, readme_sections=True), text
