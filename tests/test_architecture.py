"""The layer rules of the package (pyproject.toml's import-linter contracts), checked on every test run.

Reference: import-linter's own analysis of the import graph (``lint-imports``),
and, independently of it, the modules Python actually loads when every engine
module is imported in a fresh interpreter.
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import quadmpc.engine

PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"


def test_import_linter_contracts_are_kept():
    """Every contract of pyproject.toml holds (cli > experiments > examples > quadrotor > engine)."""
    code = ("import sys; from importlinter.cli import lint_imports; "
            f"sys.exit(lint_imports(config_filename={str(PYPROJECT)!r}, no_cache=True, no_logo=True))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=PYPROJECT.parent)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


def test_engine_loads_no_application_module():
    """Importing every engine module loads nothing of quadmpc.quadrotor, examples, experiments or cli."""
    names = sorted(m.name for m in pkgutil.walk_packages(quadmpc.engine.__path__, "quadmpc.engine."))
    assert "quadmpc.engine.solver" in names and "quadmpc.engine.native" in names
    code = (
        "import importlib, json, sys\n"
        f"for n in {names!r}: importlib.import_module(n)\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('quadmpc.'))))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = json.loads(proc.stdout)
    outside = [m for m in loaded if not (m.startswith("quadmpc.engine") or m == "quadmpc.templates")]
    assert outside == []


#: The longest a Python module of the package may be: one idea per module.
MAX_MODULE_LINES = 600


def test_no_module_over_the_line_limit():
    """Every module of quadmpc/ holds one idea: at most MAX_MODULE_LINES lines (counted like ``wc -l``)."""
    root = Path(quadmpc.engine.__file__).resolve().parents[1]
    sizes = {str(p.relative_to(root)): len(p.read_text().splitlines()) for p in sorted(root.rglob("*.py"))}
    assert len(sizes) > 50
    assert {name: n for name, n in sizes.items() if n > MAX_MODULE_LINES} == {}


def test_engine_package_exports_its_public_api():
    """``from quadmpc.engine import Engine, ...`` gives the objects of their home modules (reference: those modules)."""
    import quadmpc.engine as engine
    from quadmpc.engine.closed_loop import ClosedLoopProblem, run_closed_loop
    from quadmpc.engine.settings import EngineSettings
    from quadmpc.engine.solver import Engine

    assert engine.Engine is Engine and engine.EngineSettings is EngineSettings
    assert engine.ClosedLoopProblem is ClosedLoopProblem and engine.run_closed_loop is run_closed_loop
    for name in engine.__all__:
        assert getattr(engine, name) is not None
    try:
        engine.NoSuchThing
    except AttributeError as exc:
        assert "NoSuchThing" in str(exc)
    else:
        raise AssertionError("an unknown name must raise AttributeError")
