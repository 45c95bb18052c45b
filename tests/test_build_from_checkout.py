"""The package used from a plain checkout, concurrent kernel builds, and a light ``quadmpc --help``.

Each test runs Python in a subprocess, because what is checked is how the
package is found and imported (no editable install, another process holding
the build lock, which modules a command imports).
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parent.parent


def _plain_python_env(tmp_path: Path) -> dict[str, str]:
    """Environment of a ``python -S`` that sees the checkout and the dependencies, not the install.

    ``-S`` skips ``site`` and therefore every ``.pth`` file, the editable
    install's import hook included: ``quadmpc`` can only come from the
    checkout on ``PYTHONPATH``, as for a user who never ran pip on it.
    """
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(CHECKOUT), sysconfig.get_paths()["purelib"],
                                         sysconfig.get_paths()["platlib"]])
    env["QUADMPC_BUILD_DIR"] = str(tmp_path / "build")
    return env


def test_checkout_on_pythonpath_builds_a_templated_kernel(tmp_path):
    # The C/GMRES engine is the kernel that appends a C template (engine.c).
    code = textwrap.dedent("""
        import json, sys
        import quadmpc
        from quadmpc.quadrotor.ocp import Ocp
        from quadmpc.quadrotor.solvers.cgmres import CgmresSettings, build_kernels
        lib = build_kernels(CgmresSettings(ocp=Ocp(horizon=2)).with_engine(kmax=2))["engine"]
        print(json.dumps({"package": quadmpc.__file__, "action": lib.report.action,
                          "editable_hook": any("editable" in type(f).__name__.lower() or
                                               "editable" in getattr(f, "__name__", "").lower()
                                               for f in sys.meta_path)}))
    """)
    done = subprocess.run([sys.executable, "-S", "-c", code], env=_plain_python_env(tmp_path), check=True,
                          capture_output=True, text=True, timeout=300)
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert Path(out["package"]).resolve() == CHECKOUT / "quadmpc" / "__init__.py"
    assert not out["editable_hook"], "the editable install's hook must not be active in this test"
    assert out["action"] == "built"
    assert list((tmp_path / "build").glob("libqm_cgmres*.so")) or list((tmp_path / "build").glob("lib*.so"))


def test_two_processes_building_the_same_kernel_compile_it_once(tmp_path):
    # A compiler wrapper that logs each call and is slow, so the two builds surely overlap.
    log = tmp_path / "compiles.log"
    wrapper = tmp_path / "slowcc"
    wrapper.write_text(f"#!/bin/sh\necho compile >> {log}\nsleep 1.5\nexec cc \"$@\"\n")
    wrapper.chmod(wrapper.stat().st_mode | stat.S_IXUSR)
    code = textwrap.dedent(f"""
        import os, sys, time
        from pathlib import Path
        import casadi as ca
        from quadmpc.engine import native
        from quadmpc.engine.codegen import KernelSpec, Toolchain
        x = ca.SX.sym("x", 3)
        spec = KernelSpec("locked", (ca.Function("h", [x], [ca.sin(x) * 2]),))
        toolchain = Toolchain(compiler={str(wrapper)!r})
        toolchain.identity  # asks the compiler its version before the barrier
        barrier = Path({str(tmp_path)!r})
        (barrier / f"ready-{{sys.argv[1]}}").touch()
        while len(list(barrier.glob("ready-*"))) < 2:
            time.sleep(0.01)
        lib = native.build(spec, build_dir=barrier / "build", toolchain=toolchain)
        print(lib.report.action, float(lib.function("h")([1.0, 2.0, 3.0])[0][2]))
    """)
    procs = [subprocess.Popen([sys.executable, "-c", code, str(i)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for i in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    actions = sorted(o[0].split()[0] for o in outs)
    assert actions == ["built", "reused"], outs
    # Reference: 2 sin(3); both processes load the same, complete library (tolerance 1e-12).
    import math

    for out, _ in outs:
        assert abs(float(out.split()[1]) - 2 * math.sin(3.0)) < 1e-12
    # One `--version` per process (the toolchain identity), one compile in all.
    assert log.read_text().count("compile") == 3, log.read_text()
    assert not list((tmp_path / "build").glob(".*tmp*")), "no temporary files left behind"


def test_top_level_help_imports_no_numerics_and_lists_every_command():
    code = textwrap.dedent("""
        import contextlib, io, json, sys
        from quadmpc.cli import COMMANDS, main
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            try:
                main(["--help"])
            except SystemExit as exc:
                code = exc.code
        heavy = sorted(m for m in ("casadi", "numpy", "scipy", "matplotlib") if m in sys.modules)
        print(json.dumps({"code": code, "heavy": heavy, "help": buf.getvalue(), "commands": list(COMMANDS)}))
    """)
    done = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, timeout=120)
    out = json.loads(done.stdout)
    assert out["code"] == 0
    assert out["heavy"] == []
    section = out["help"].split("Commands:")[1]
    listed = [line.split()[0] for line in section.splitlines() if line.startswith("  ") and line[2:3] != " "]
    assert listed == out["commands"]
    assert {"track", "bench", "compare", "sweep", "codegen"} <= set(listed)


def test_every_listed_command_loads():
    import click

    from quadmpc.cli import COMMANDS, cli

    for name in COMMANDS:
        command = cli.get_command(click.Context(cli), name)
        assert isinstance(command, click.Command) and command.name == name
