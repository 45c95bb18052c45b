"""Code generation, compilation, the content-hash cache and native calls."""

from __future__ import annotations

import json
import os
import pathlib
import stat
import subprocess
import sys
import textwrap

import casadi as ca
import numpy as np
import pytest

from quadmpc.engine import codegen, native
from quadmpc.engine.codegen import CompilerError, KernelSpec, Toolchain
from quadmpc.quadrotor.model import rigid_body_function
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.params import VehicleParams


def _small_function(scale=2.0):
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y", 2)
    return ca.Function("f", [x, y], [ca.sin(x) * y[0] * scale, ca.jacobian(ca.cos(x) * y[1], x)])


def test_compiled_equals_symbolic_rigid_body_and_residual(tmp_path):
    """Reference: the same casadi.Function evaluated by CasADi's VM; tolerance 1e-12 (absolute on O(1) values)."""
    rb = rigid_body_function(VehicleParams())
    F = Ocp(horizon=3).residual_function()
    lib = native.build(KernelSpec("sym_vs_native", (rb, F)), build_dir=tmp_path)
    rng = np.random.default_rng(0)
    nrb = lib.function("rigid_body")
    for _ in range(5):
        x = rng.normal(size=12) * 0.3
        f, tau, fe = 12.0 + rng.normal(), rng.normal(size=3) * 0.01, rng.normal(size=3)
        np.testing.assert_allclose(nrb(x, f, tau, fe)[0], np.array(rb(x, f, tau, fe)).ravel(), rtol=0, atol=1e-12)
    nF = lib.function("F")
    for _ in range(5):
        U = np.tile([0.0, 0.0, 11.0], 3) + rng.normal(size=9)
        x0 = rng.normal(size=6) * 0.1
        t0, up, eps = rng.uniform(0, 10), np.array([0, 0, 11.0]) + rng.normal(size=3), 1e-3
        ref = np.array(F(U, x0, t0, up, eps)).ravel()
        np.testing.assert_allclose(nF(U, x0, t0, up, eps)[0], ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))


def test_dense_output_of_sparse_jacobian(tmp_path):
    """Structural zeros of a Jacobian come back as explicit zeros, column-major; reference CasADi, 1e-14."""
    f = _small_function()
    lib = native.build(KernelSpec("dense_out", (f,)), build_dir=tmp_path)
    out = lib.function("f")([0.1, 0.2, 0.3], [2.0, 3.0])
    np.testing.assert_allclose(out[1], np.array(f([0.1, 0.2, 0.3], [2.0, 3.0])[1]), atol=1e-14)


def test_strict_function_without_null_tests_same_values(tmp_path):
    """A ``strict`` function's C reads and writes its pointers without CasADi's null tests, with the
    same values: reference the non-strict build of the same function, bit for bit; the hash differs;
    an unknown name is refused."""
    f = _small_function()
    src = codegen.generate_source(KernelSpec("strict_f", (f,), strict=("f",)), tmp_path / "s.c").read_text()
    body = src[src.index("static int casadi_f0("):]
    body = body[: body.index("\n}\n")]
    assert "arg[0][0]" in body and "? arg[" not in body and "!=0)" not in body
    plain = native.build(KernelSpec("plain_f", (f,)), build_dir=tmp_path).function("f")
    strict = native.build(KernelSpec("strict_f", (f,), strict=("f",)), build_dir=tmp_path).function("f")
    args = ([0.1, -0.2, 0.3], [2.0, 3.0])
    for a, b in zip(plain(*args), strict(*args)):
        np.testing.assert_array_equal(a, b)
    tc = Toolchain()
    assert codegen.content_hash(KernelSpec("h", (f,), strict=("f",)), tc) != codegen.content_hash(KernelSpec("h", (f,)), tc)
    with pytest.raises(ValueError, match="strict"):
        KernelSpec("h", (f,), strict=("g",))


def test_split_build_same_values_two_translation_units(tmp_path, counting_compiler):
    """``KernelSpec.split`` builds two translation units into one library (one compiler step counted):
    both functions give the values of the one-unit build, bit for bit; the hash differs; bad names
    are refused."""
    f = _small_function()
    x = ca.SX.sym("x", 2)
    g = ca.Function("g", [x], [ca.exp(x) * x[1]])
    one = native.build(KernelSpec("one_tu", (f, g)), build_dir=tmp_path / "a")
    two = native.build(KernelSpec("two_tu", (f, g), split=("g",)), build_dir=tmp_path / "b")
    assert len(two.manifest["sources"]) == 2 and len(one.manifest["sources"]) == 1
    assert len(counting_compiler) == 2
    for name, args in (("f", ([0.1, -0.2, 0.3], [2.0, 3.0])), ("g", ([0.3, -1.5],))):
        for a, b in zip(one.function(name)(*args), two.function(name)(*args)):
            np.testing.assert_array_equal(a, b)
    tc = Toolchain()
    assert codegen.content_hash(KernelSpec("h", (f, g), split=("g",)), tc) != codegen.content_hash(
        KernelSpec("h", (f, g)), tc)
    with pytest.raises(ValueError, match="split"):
        KernelSpec("h", (f, g), split=("nope",))
    with pytest.raises(ValueError, match="split"):
        KernelSpec("h", (f, g), split=("f", "g"))


def test_unchanged_description_is_not_rebuilt(tmp_path, counting_compiler):
    """A cache hit runs no compiler at all (counted), and reports 'reused'."""
    spec = KernelSpec("cache_hit", (_small_function(),))
    first = native.build(spec, build_dir=tmp_path)
    assert first.report.action == "built"
    again = native.build(KernelSpec("cache_hit", (_small_function(),)), build_dir=tmp_path)
    assert again.report.action == "reused" and again.report.reason == "cache hit"
    assert len(counting_compiler) == 1


def test_changed_description_or_flags_rebuild(tmp_path, counting_compiler):
    native.build(KernelSpec("changes", (_small_function(2.0),)), build_dir=tmp_path)
    other = native.build(KernelSpec("changes", (_small_function(3.0),)), build_dir=tmp_path)
    assert other.report.action == "built"
    flags = native.build(KernelSpec("changes", (_small_function(2.0),)), build_dir=tmp_path,
                         toolchain=Toolchain(flags=("-O2", "-fPIC", "-shared")))
    assert flags.report.action == "built"
    assert len(counting_compiler) == 3
    manifests = sorted(p.name for p in tmp_path.glob("changes-*.json"))
    assert len(manifests) == 3


def _fake_compiler(path, version_line):
    """An executable that answers ``--version`` like a compiler (first line ``version_line``)."""
    path.write_text(f"#!/bin/sh\necho '{version_line}'\necho 'second line is not hashed'\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def test_hash_covers_casadi_version_compiler_and_templates(monkeypatch, tmp_path):
    spec = KernelSpec("h", (_small_function(),), templates=("engine.c",))
    tc = Toolchain()
    base = codegen.content_hash(spec, tc)
    # Deterministic: the same description and toolchain give the same hash.
    assert base == codegen.content_hash(KernelSpec("h", (_small_function(),), templates=("engine.c",)), Toolchain())
    # CasADi version.
    monkeypatch.setattr(ca, "__version__", "0.0.0-test")
    assert codegen.content_hash(spec, tc) != base
    monkeypatch.undo()
    # Compiler identity: another compiler, and the same compiler path after an upgrade.
    fake = _fake_compiler(tmp_path / "cc", "fakecc 1.0.0")
    first = codegen.content_hash(spec, Toolchain(compiler=str(fake)))
    assert first != base
    assert Toolchain(compiler=str(fake)).identity == f"{fake}|fakecc 1.0.0"
    _fake_compiler(fake, "fakecc 1.0.1")
    assert codegen.content_hash(spec, Toolchain(compiler=str(fake))) not in (first, base)
    # Compiler flags, and their order (the command line differs).
    assert codegen.content_hash(spec, Toolchain(flags=("-O2", "-fPIC", "-shared"))) != base
    reordered = Toolchain(flags=tuple(reversed(tc.flags)))
    assert codegen.content_hash(spec, reordered) != base
    # Template text: the hash reads the template the build appends, so one
    # changed character of engine.c changes it.
    real = codegen.template_text("engine.c")
    assert real == (codegen.checkout_templates() / "engine.c").read_text()
    monkeypatch.setattr(codegen, "template_text", lambda name: real + " " if name == "engine.c" else real)
    assert codegen.content_hash(spec, tc) != base
    monkeypatch.undo()
    assert codegen.content_hash(spec, tc) == base
    # Macros, and a template added to the spec.
    assert codegen.content_hash(KernelSpec("h", (_small_function(),), templates=("engine.c",),
                                           defines=(("QM_X", "1"),)), tc) != base
    assert codegen.content_hash(KernelSpec("h", (_small_function(),)), tc) != base


def test_corrupted_library_is_detected_and_rebuilt(tmp_path):
    spec = KernelSpec("corrupt", (_small_function(),))
    lib = native.build(spec, build_dir=tmp_path)
    path = lib.path
    # Replace (not overwrite in place) so the copy already mapped in this process stays valid.
    bad = path.with_name("garbage.tmp")
    bad.write_bytes(b"not a shared library")
    os.replace(bad, path)
    again = native.build(spec, build_dir=tmp_path)
    assert again.report.action == "built"
    assert "corrupted" in again.report.reason
    manifest = json.loads(next(tmp_path.glob("corrupt-*.json")).read_text())
    assert manifest["library_sha256"] == native.sha256_file(path)


def test_unreadable_manifest_is_rebuilt(tmp_path):
    spec = KernelSpec("badmanifest", (_small_function(),))
    native.build(spec, build_dir=tmp_path)
    next(tmp_path.glob("badmanifest-*.json")).write_text("{ truncated")
    assert native.build(spec, build_dir=tmp_path).report.reason == "unreadable manifest"


def test_missing_compiler_names_it(tmp_path):
    with pytest.raises(CompilerError, match="no-such-cc-quadmpc"):
        native.build(KernelSpec("nocc", (_small_function(),)), build_dir=tmp_path,
                     toolchain=Toolchain(compiler="no-such-cc-quadmpc"))


def test_failing_compiler_shows_its_message(tmp_path):
    fake = tmp_path / "fakecc"
    fake.write_text(textwrap.dedent("""\
        #!/bin/sh
        if [ "$1" = "--version" ]; then echo "fakecc 1.0"; exit 0; fi
        echo "fakecc: error: something is wrong with line 42" >&2
        exit 1
    """))
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    with pytest.raises(CompilerError) as err:
        native.build(KernelSpec("failcc", (_small_function(),)), build_dir=tmp_path / "b",
                     toolchain=Toolchain(compiler=str(fake)))
    assert "fakecc" in str(err.value) and "something is wrong with line 42" in str(err.value)
    assert not list((tmp_path / "b").glob("*.so")), "a failed build leaves no library behind"


def test_two_processes_building_at_once(tmp_path):
    """Both builders succeed and the cache entry is valid afterwards (atomic renames).

    Reference: numpy's Σ sin²(0..3) for the value each process prints; tolerance 1e-12 absolute.
    """
    code = textwrap.dedent(f"""
        import casadi as ca, numpy as np
        from quadmpc.engine import native
        from quadmpc.engine.codegen import KernelSpec
        x = ca.SX.sym("x", 4)
        f = ca.Function("g", [x], [ca.cumsum(ca.sin(x) ** 2)])
        lib = native.build(KernelSpec("race", (f,)), build_dir={str(tmp_path)!r})
        print(float(lib.function("g")(np.arange(4.0))[0][-1]))
    """)
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    expected = float(np.sum(np.sin(np.arange(4.0)) ** 2))
    for out, _ in outs:
        assert abs(float(out.strip()) - expected) < 1e-12
    x = ca.SX.sym("x", 4)
    spec = KernelSpec("race", (ca.Function("g", [x], [ca.cumsum(ca.sin(x) ** 2)]),))
    assert native.build(spec, build_dir=tmp_path).report.action == "reused"
    assert not list(tmp_path.glob(".*tmp")), "no temporary files left behind"


def test_build_dir_override(monkeypatch, tmp_path):
    monkeypatch.setenv("QUADMPC_BUILD_DIR", str(tmp_path / "elsewhere"))
    assert native.default_build_dir() == tmp_path / "elsewhere"
    assert native.default_source_dir(native.default_build_dir()) == tmp_path / "elsewhere" / "generated"


def test_call_validates_arity(tmp_path):
    lib = native.build(KernelSpec("arity", (_small_function(),)), build_dir=tmp_path)
    with pytest.raises(ValueError, match="takes 2 inputs"):
        lib.function("f")([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="no function"):
        lib.function("nope")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(name="bad name", functions=(_small_function(),)), "C identifier"),
        (dict(name="ok", functions=()), "at least one"),
        (dict(name="ok", functions=("not a function",)), "casadi.Function"),
        (dict(name="ok", functions=(_small_function(), _small_function())), "appears twice"),
        (dict(name="ok", functions=(_small_function(),), templates=("missing.c",)), "not found"),
    ],
)
def test_bad_kernel_spec(kwargs, match):
    with pytest.raises(ValueError, match=match):
        KernelSpec(**kwargs)


def test_bad_toolchain():
    with pytest.raises(ValueError, match="-shared"):
        Toolchain(flags=("-O3",))
    with pytest.raises(ValueError, match="compiler"):
        Toolchain(compiler=" ")
