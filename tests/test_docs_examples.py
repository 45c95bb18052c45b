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
    """The block executes without an exception (the blocks assert what they show where it matters)."""
    if "rotorpy" in code and re.search(r"^from rotorpy|^import rotorpy", code, re.M):
        pytest.importorskip("rotorpy")
    exec(compile(code, f"{page.name} block", "exec"), {"__name__": "__docs__"})
    # Every block prints what it shows; an empty output would mean the block did nothing visible.
    assert capsys.readouterr().out.strip()


def test_own_ocp_block_matches_ipopt(capsys):
    """The README's own-OCP block: C/GMRES and IPOPT both end ok, at a closed-loop cost within 1 % of each other."""
    code = next(b.values[1] for b in BLOCKS if b.values[0].name == "README.md" and "OcpDescription(" in b.values[1])
    ns: dict = {"__name__": "__docs__"}
    exec(compile(code, "README own OCP", "exec"), ns)
    lines = [ln.split() for ln in capsys.readouterr().out.strip().splitlines()]
    costs = {ln[0]: float(ln[2]) for ln in lines}
    assert [ln[1] for ln in lines] == ["ok", "ok"]
    assert abs(costs["cgmres"] / costs["ipopt"] - 1.0) < 0.01
