"""What the command line imports before any work: ``--help`` and a refused option load nothing numerical.

Timing a command is a benchmark, not a test (it depends on the machine's
load); what makes ``--help`` and a refusal fast is deterministic: CasADi,
scipy, matplotlib and Dask must not be imported until a command starts its
work. Each case runs the CLI in a fresh interpreter and reads its
``sys.modules`` afterwards.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from quadmpc.cli import COMMANDS

# Packages whose import costs a second or more and that no help text or option check needs.
HEAVY = ("casadi", "scipy", "matplotlib", "dask", "distributed", "rotorpy")

_PROBE = """
import json, sys
from quadmpc.cli import main
try:
    main(sys.argv[2:])
    code = 0
except SystemExit as exc:
    code = exc.code
with open(sys.argv[1], "w", encoding="utf-8") as f:
    json.dump({"code": code, "modules": sorted(sys.modules)}, f)
"""


def _run_cli(tmp_path, args):
    """Run ``quadmpc ARGS`` in a fresh interpreter: (exit status, stderr, imported top-level packages)."""
    report = tmp_path / "modules.json"
    # In tmp_path, so that a command that were to accept its options would write nothing into the checkout.
    proc = subprocess.run([sys.executable, "-c", _PROBE, str(report), *args], capture_output=True, text=True,
                          timeout=120, check=False, cwd=tmp_path)
    assert report.exists(), proc.stderr
    data = json.loads(report.read_text(encoding="utf-8"))
    return data["code"], proc.stderr, {name.split(".", 1)[0] for name in data["modules"]}


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_help_imports_nothing_numerical(tmp_path, command):
    args = ["--help"] if command is None else [command, "--help"]
    code, stderr, modules = _run_cli(tmp_path, args)
    assert code == 0, stderr
    assert not modules & set(HEAVY), sorted(modules & set(HEAVY))


# Options refused by click's own range and choice checks, one per command at least.
_REFUSALS = (
    ("track", "--N", "0"),
    ("track", "--kmax", "0"),
    ("track", "--trajectory", "spiral"),
    ("track", "--preset", "fast"),
    ("bench", "--N", "0"),
    ("bench", "--controllers", "pid"),
    ("compare", "--plant", "blimp"),
    ("compare", "--only", "everything"),
    ("sweep", "--runs", "0"),
    ("sweep", "--scenario", "meteor"),
    ("codegen", "--N", "0"),
    ("example", "pendulum"),
    ("export", "--controller", "ipopt"),
    ("track", "--N", "5", "--N", "10"),
)
# Refused by the commands' own checks that need no settings class: vector lengths, exclusive options,
# addresses, output paths ("FILE" stands for an existing file, which cannot be a folder).
_EARLY_REFUSALS = (
    ("track", "--x0", "1", "2"),
    ("compare", "--rotorpy-wind-mean", "1", "2"),
    ("sweep", "--serial", "--workers", "2"),
    ("sweep", "--scheduler", "localhost"),
    ("track", "--out", "FILE"),
    ("bench", "--out", "FILE"),
    ("example", "cartpole", "--out", "FILE"),
    ("codegen", "--out", "FILE"),
    ("export", "--out", "folder", "--json", "."),
)


# Refused by the settings classes (TrackSettings, Scenario, BenchSettings, CompareSettings, SweepSpec): their
# checks run before the references, plants and controllers are built, so they too load nothing heavy.
_SETTINGS_REFUSALS = (
    ("track", "--N", "1", "--kmax", "9"),
    ("track", "--rate", "7"),
    ("track", "--rate", "300"),
    ("track", "--dt", "0.0013"),
    ("track", "--duration", "0.01"),
    ("track", "--estimator", "--offset-free"),
    ("track", "--offset-free", "--controller", "ipopt"),
    ("track", "--estimator", "--estimator-bandwidth", "100"),
    ("track", "--estimator-bandwidth", "100"),
    ("track", "--preset", "offset-free", "--rate", "100"),
    ("track", "--rotorpy-wind", "dryden"),
    ("track", "--x0", "nan", "0", "0"),
    ("track", "--adaptive", "--N", "7"),
    ("track", "--adaptive", "--controller", "mcgmres"),
    ("track", "--controller", "se3"),
    ("track", "--compare", "improved"),
    ("track", "--duration", "1000000", "--rate", "1000"),
    ("bench", "--N", "1"),
    ("bench", "--dt", "0.0013"),
    ("bench", "--N", "5", "5"),
    ("bench", "--controllers", "smc", "smc"),
    ("bench", "--rotorpy-wind", "dryden"),
    ("bench", "--duration", "10000000"),
    ("compare", "--plant", "rotorpy", "--rotorpy-gust-sigma", "-1", "0", "0"),
    ("compare", "--rotorpy-wind", "dryden"),
    ("sweep", "--rate", "7"),
    ("sweep", "--N", "1", "--kmax", "9"),
    ("sweep", "--offset-free", "--controllers", "ipopt"),
    ("sweep", "--estimator", "--estimator-bandwidth", "100"),
    ("sweep", "--preset", "offset-free", "--rate", "100"),
    ("sweep", "--controllers", "ipopt", "ipopt"),
    ("sweep", "--duration", "1000000"),
    ("sweep", "--duration", "0.01"),
    ("export", "--N", "1", "--kmax", "9", "--out", "x"),
    ("export", "--prefix", "1bad", "--out", "x"),
    ("export", "--prefix", "Upper", "--float32", "--out", "x"),
)


@pytest.mark.parametrize("args", _REFUSALS + _EARLY_REFUSALS + _SETTINGS_REFUSALS, ids=" ".join)
def test_refused_option_imports_nothing_numerical(tmp_path, args):
    existing = tmp_path / "a-file"
    existing.write_text("", encoding="utf-8")
    code, stderr, modules = _run_cli(tmp_path, [str(existing) if a == "FILE" else a for a in args])
    assert code == 2, stderr
    assert stderr.startswith("Error: ") and len(stderr.strip().splitlines()) == 1, stderr
    assert not modules & set(HEAVY), sorted(modules & set(HEAVY))


def test_name_modules_import_nothing_numerical(tmp_path):
    code = ("import sys, quadmpc.engine.names, quadmpc.quadrotor.names, quadmpc.experiments.names, quadmpc.examples; "
            "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in ('numpy',) + %r)))" % (HEAVY,))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert proc.stdout.strip() == ""


def test_names_are_those_of_the_library():
    """The light name modules state each name once; the library's registries are built from them."""
    from quadmpc.experiments.compare import EXPERIMENTS
    from quadmpc.experiments.names import EXPERIMENT_KEYS
    from quadmpc.quadrotor.disturbances import GUST_PRESET_VECTORS, gust_preset
    from quadmpc.quadrotor.names import GUST_PRESET_NAMES, REFERENCE_NAMES
    from quadmpc.quadrotor.references import make_reference

    assert tuple(e.key for e in EXPERIMENTS) == EXPERIMENT_KEYS
    assert tuple(name for name, _ in GUST_PRESET_VECTORS) == GUST_PRESET_NAMES
    for name in GUST_PRESET_NAMES:
        gust_preset(name)
    for name in REFERENCE_NAMES:
        make_reference(name)


def test_far_csv_start_is_refused_from_the_rows(tmp_path):
    # The first waypoint 100 m from the default --x0 is refused from the parsed rows: neither CasADi nor
    # scipy.interpolate (the spline) is loaded for it.
    far = tmp_path / "far.csv"
    far.write_text("t,x,y,z\n0,100,0,1\n5,100,1,1\n10,100,2,1\n", encoding="utf-8")
    code, stderr, modules = _run_cli(tmp_path, ["track", "--reference-csv", str(far), "--out", "x"])
    assert code == 2, stderr
    assert "its first waypoint (data row 1)" in stderr and "pass --x0 100 0 1" in stderr, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert not modules & set(HEAVY), sorted(modules & set(HEAVY))


# A latency or mocap noise out of range: one line naming the option, before any numerical library loads.
@pytest.mark.parametrize("args, option", [
    (("track", "--latency", "1"), "--latency"),
    (("track", "--latency", "-0.01"), "--latency"),
    (("track", "--N", "5", "--latency", "0.5"), "--latency"),
    (("track", "--compensate-latency", "2"), "--compensate-latency"),
    (("track", "--mocap-noise", "0.001"), "--mocap-noise"),
    (("compare", "--latency", "1"), "--latency"),
    (("sweep", "--latency", "1"), "--latency"),
])
def test_cli_refuses_a_bad_latency_fast_naming_the_option(tmp_path, args, option):
    code, stderr, modules = _run_cli(tmp_path, list(args))
    assert code == 2, stderr
    assert stderr.startswith("Error: ") and f"'{option}'" in stderr, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert not modules & set(HEAVY)
