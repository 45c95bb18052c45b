"""The code blocks of README.md and the documentation pages that are marked runnable run as written.

A block marked ``<!-- runnable -->`` on the line before its opening fence is executed here in a fresh
namespace, so an API change that breaks the documentation fails the suite instead of rotting the README.
The blocks fly at most one second of simulated time.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RUNNABLE = re.compile(r"<!-- runnable -->\n```python\n(?P<code>.*?)```", re.S)


def runnable_blocks() -> list:
    """(page, index, code) of every block marked runnable in README.md and docs/*.md."""
    found = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for i, m in enumerate(RUNNABLE.finditer(page.read_text(encoding="utf-8"))):
            found.append(pytest.param(page, m.group("code"), id=f"{page.relative_to(ROOT)}[{i}]"))
    return found


BLOCKS = runnable_blocks()


def test_readme_has_runnable_blocks():
    """The README's API, own-OCP and own-vehicle examples are all marked runnable (three blocks)."""
    readme = [b for b in BLOCKS if b.values[0].name == "README.md"]
    assert len(readme) >= 3


@pytest.mark.parametrize(("page", "code"), BLOCKS)
def test_block_runs(page, code, capsys):
    """The block executes without an exception and prints what it shows.

    The README's own-OCP block is also held to what its text claims: C/GMRES and IPOPT both end ok, at a
    closed-loop cost within 1 % of each other.
    """
    if re.search(r"^from rotorpy|^import rotorpy", code, re.M):
        pytest.importorskip("rotorpy")
    exec(compile(code, f"{page.name} block", "exec"), {"__name__": "__docs__"})
    out = capsys.readouterr().out.strip()
    assert out, "a runnable block prints what it shows"
    if "OcpDescription(" in code:
        lines = [ln.split() for ln in out.splitlines()]
        assert [ln[:2] for ln in lines] == [["cgmres", "ok"], ["ipopt", "ok"]]
        cost = {ln[0]: float(ln[2]) for ln in lines}
        assert abs(cost["cgmres"] / cost["ipopt"] - 1.0) < 0.01
