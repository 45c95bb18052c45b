"""The CasADi → embeddable-C pass (quadmpc.engine.embed) and the cross toolchains (quadmpc.engine.crossbuild).

References: CasADi's own numeric evaluation of the same function; tolerance
1e-14 relative (the pass changes linkage only, so the arithmetic is the same
up to the libm of this machine).
"""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np
import pytest

from quadmpc.engine import crossbuild
from quadmpc.engine.embed import EmbedError, embeddable

ROOT = """
int demo_eval(const casadi_real* x, const casadi_real* u, casadi_real* out) {
  const casadi_real* arg[4];
  casadi_real* res[2];
  casadi_int iw[8];
  casadi_real w[64];
  arg[0] = x; arg[1] = u; res[0] = out; res[1] = out + 6;
  return demo_f(arg, res, iw, w, 0);
}
"""


def _demo_function(name: str) -> ca.Function:
    """The demo's ``(x (6), u (3)) -> (point-mass ẋ (6), a scalar with sqrt, fmax and sin)``, named ``name``."""
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 3)
    return ca.Function(
        name,
        [x, u],
        [ca.vertcat(x[3:6], u / 1.12 - ca.vertcat(0, 0, 9.81)), ca.sqrt(ca.dot(x, x)) + ca.fmax(u[0], 0) + ca.sin(u[1]) ** 2],
    )


def _generated(tmp_path, real="double") -> str:
    f = _demo_function("demo_f")
    x = ca.SX.sym("x", 6)
    unused = ca.Function("demo_unused", [x], [ca.exp(x)])
    gen = ca.CodeGenerator("demo.c", {"with_header": False, "casadi_real": real})
    gen.add(f)
    gen.add(unused)
    gen.generate(str(tmp_path) + "/")
    return (tmp_path / "demo.c").read_text()


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("embed")
    text = _generated(tmp)
    return embeddable(text, ROOT) + ROOT


def test_unused_functions_and_api_are_removed(source):
    assert "demo_unused" not in source
    assert "demo_f_sparsity_in" not in source and "demo_f_checkout" not in source
    assert "CASADI_SYMBOL_EXPORT int" not in source


@pytest.mark.parametrize("name", ["host", "clang", "cortex-m7", "aarch64"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_strict_build_without_a_diagnostic(tmp_path, source, name, real, need_target):
    need_target(name)
    c = tmp_path / "demo.c"
    c.write_text(source)
    diag = crossbuild.compile_object(name, c, tmp_path / "demo.o", flags=("-O2", f"-Dcasadi_real={real}"))
    assert diag == ""
    if crossbuild.target(name).size_tool:
        sizes = crossbuild.section_sizes(name, tmp_path / "demo.o")
        assert sizes.text > 0 and sizes.bss == 0  # no file-scope mutable storage


def test_values_equal_casadi(tmp_path, source, need_target):
    need_target("host")
    c = tmp_path / "demo.c"
    c.write_text(source)
    lib = tmp_path / "libdemo.so"
    crossbuild.link_executable("host", [c], lib, flags=("-O2", "-fPIC", "-shared"))
    dll = ctypes.CDLL(str(lib))
    rng = np.random.default_rng(3)
    x = rng.normal(size=6)
    u = rng.normal(size=3)
    out = np.zeros(7)
    ptr = ctypes.POINTER(ctypes.c_double)
    assert dll.demo_eval(x.ctypes.data_as(ptr), u.ctypes.data_as(ptr), out.ctypes.data_as(ptr)) == 0
    a, b = _demo_function("r")(x, u)
    expect = np.concatenate([np.array(a).ravel(), np.array(b).ravel()])
    np.testing.assert_allclose(out, expect, rtol=1e-14, atol=0)


def test_mutable_global_is_refused():
    with pytest.raises(EmbedError, match="mutable file-scope variable"):
        embeddable("static double counter[2] = {0, 0};\n", "void f(void) { counter[0] += 1; }")


def test_other_headers_are_refused():
    with pytest.raises(EmbedError, match="only <math.h>"):
        embeddable("#include <math.h>\n#include <string.h>\n", "")


def test_missing_target_is_named():
    with pytest.raises(ValueError, match="target must be one of"):
        crossbuild.target("avr")


def test_resolve_conditional_keeps_the_selected_branch():
    from quadmpc.engine.embed import resolve_conditional

    text = "a\n#if FLAG\nyes\n#else\nno\n#endif\n#ifdef CLOCK\n#include <time.h>\n#endif\nb\n"
    assert resolve_conditional(resolve_conditional(text, "FLAG", 1), "CLOCK", None) == "a\nyes\nb\n"
    assert resolve_conditional(text, "FLAG", 0).startswith("a\nno\n")
    with pytest.raises(EmbedError, match="nested"):
        resolve_conditional("#if FLAG\n#if X\n#endif\n#endif\n", "FLAG", 1)
