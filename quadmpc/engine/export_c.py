"""The C texts of an export: templates of ``codegen/templates`` filled with one export's values.

An export (:mod:`quadmpc.engine.export`) writes ``<prefix>.h``, ``<prefix>.c``
and an example ``main.c``. Their hand-written C lives in template files beside
``engine.c`` (``export.h``, ``export_controller_head.c``, ``export_api.c``,
``export_main_head.c``, ``export_main.c``, and for an application's own example
e.g. ``export_main_pointmass*.c``) with ``@name@`` markers; :func:`fill`
replaces every marker by its value and refuses a missing or an unused one, so
a template and its caller cannot drift apart silently.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import tempfile
from pathlib import Path
from types import MappingProxyType

from quadmpc.engine.records import FALLBACK_DIVERGED, FALLBACK_LYAPUNOV, FALLBACK_NONE, FALLBACK_NONFINITE

__all__ = ["REAL_FMT", "EngineView", "api_c", "c_list", "c_real", "casadi_c", "controller_c", "fill",
           "generic_main", "header", "sizeof"]

_MARKER = re.compile(r"@([A-Za-z_][A-Za-z0-9_]*)@")
_NOTE = re.compile(r"\A(?://@[^\n]*\n)+")

#: C real type and printf format of each precision of an export.
REAL_FMT = MappingProxyType({"double": ("double", "%.17g"), "float32": ("float", "%.9g")})


def fill(name: str, **values) -> str:
    """The template ``name`` with every ``@key@`` replaced by ``str(values[key])``.

    Leading ``//@`` lines (notes about the template) are dropped.

    Raises
    ------
    ValueError
        If the template has a marker without a value, or a value is given
        for no marker.
    """
    # Imported here: codegen loads CasADi, which a refused export (a bad --prefix) must not wait for.
    from quadmpc.engine.codegen import template_text

    text = _NOTE.sub("", template_text(name), count=1)
    used = set(_MARKER.findall(text))
    missing, unused = sorted(used - set(values)), sorted(set(values) - used)
    if missing or unused:
        raise ValueError(f"template {name!r}: markers without a value {missing}, values without a marker {unused}")
    return _MARKER.sub(lambda m: str(values[m.group(1)]), text)


def c_real(v: float) -> str:
    """A C literal of the double ``v`` (round-trip exact; NAN / INFINITY for the non-finite)."""
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    return repr(float(v))


def c_list(values) -> str:
    """A C brace list of doubles."""
    return "{" + ", ".join(c_real(float(v)) for v in values) + "}"


def casadi_c(functions, name: str) -> str:
    """The C text CasADi generates for ``functions`` (no header, no main), unmodified."""
    import casadi as ca

    from quadmpc.engine.codegen import densify

    with tempfile.TemporaryDirectory(prefix="quadmpc-export-") as tmpdir:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for f in functions:
            gen.add(densify(f))
        gen.generate(tmpdir + os.sep)
        return (Path(tmpdir) / f"{name}.c").read_text()


def work_sizes(function) -> dict:
    """``SZ_ARG``, ``SZ_RES``, ``SZ_IW``, ``SZ_W``: the work arrays a C caller of ``function`` declares (each ≥ 1)."""
    return {"SZ_ARG": max(1, int(function.sz_arg())), "SZ_RES": max(1, int(function.sz_res())),
            "SZ_IW": max(1, int(function.sz_iw())), "SZ_W": max(1, int(function.sz_w()))}


@dataclasses.dataclass(frozen=True)
class EngineView:
    """What an export needs from one configured :class:`quadmpc.engine.Engine`.

    Attributes
    ----------
    source : str
        The engine's C (CasADi part and loops), generated without the clock.
    nx, nu, n_ps, n_pg, nz : int
        Sizes of the description: state, input, stage and global parameters, aux-law state.
    horizon, nmax, kcap : int
        Horizon N, its capacity N_max, the GMRES capacity k_max.
    dt, delta : float
        Update period and shooting interval, s.
    settings : tuple of float
        The engine's settings vector, exactly as the Python engine holds it
        (:data:`quadmpc.engine.layout.SETTINGS`).
    p_global : tuple of float
        Default global parameters.
    n_real, n_int : int
        Reals and ints of the state struct ``<prefix>_t``.
    describe : dict
        Configuration, for the manifest and the README.md.
    """

    source: str
    nx: int
    nu: int
    n_ps: int
    n_pg: int
    nz: int
    horizon: int
    nmax: int
    kcap: int
    dt: float
    delta: float
    settings: tuple
    p_global: tuple
    n_real: int
    n_int: int
    describe: dict


def sizeof(view: EngineView, precision: str) -> int:
    """``sizeof(<prefix>_t)`` of the export, bytes: the reals and ints of ``view``, padded to the alignment."""
    real = 8 if precision == "double" else 4
    raw = view.n_real * real + view.n_int * 4
    align = max(real, 4)
    return -(-raw // align) * align


def api_c(view: EngineView, prefix: str) -> str:
    """The exported API, appended after the engine's loops (the roots of the dead-code pass)."""
    return fill("export_api.c", prefix=prefix, PREFIX=prefix.upper(), NMAX=view.nmax, KMAX=view.kcap,
                SETTINGS=c_list(view.settings), P_GLOBAL=c_list(view.p_global))


def header(view: EngineView, prefix: str, precision: str, about: str) -> str:
    """``<prefix>.h``: the API, the sizes and the real type of the export."""
    return fill("export.h", prefix=prefix, PREFIX=prefix.upper(), ABOUT=about, SIZEOF=sizeof(view, precision),
                REAL=REAL_FMT[precision][0], NX=view.nx, NU=view.nu, N=view.horizon, NP_STAGE=view.n_ps,
                NP_GLOBAL=view.n_pg, DT=c_real(view.dt), DELTA=c_real(view.delta), FALLBACK_NONE=FALLBACK_NONE,
                FALLBACK_LYAPUNOV=FALLBACK_LYAPUNOV, FALLBACK_NONFINITE=FALLBACK_NONFINITE,
                FALLBACK_DIVERGED=FALLBACK_DIVERGED, NREAL=view.n_real, NINT=view.n_int)


def controller_c(view: EngineView, prefix: str, about: str) -> str:
    """``<prefix>.c``: the engine's C made embeddable (its layout header inlined, no clock), then the API."""
    from quadmpc.engine.embed import check_embeddable, embeddable, inline_include, resolve_conditional
    from quadmpc.engine.layout import HEADER, layout_body

    api = api_c(view, prefix)
    engine = inline_include(view.source, HEADER, layout_body())  # one file: the layout where engine.c includes it
    engine = resolve_conditional(engine, "QM_WITH_CLOCK", None)  # the export never reads a clock
    has_aux = re.search(r"^#define QE_HAS_AUX (\d+)", engine, re.M)
    if has_aux:
        engine = resolve_conditional(engine, "QE_HAS_AUX", int(has_aux.group(1)))
    body = embeddable(engine, api)
    text = fill("export_controller_head.c", prefix=prefix, ABOUT=about) + body + api
    check_embeddable(text, own_headers=(f"{prefix}.h",))
    return text


def generic_main(prefix: str, precision: str, desc, problem, view: EngineView, table) -> str:
    """``main.c`` of a general OCP: the closed loop against the description's own model (RK4).

    Parameters
    ----------
    desc : quadmpc.engine.description.OcpDescription
    problem : quadmpc.engine.closed_loop.ClosedLoopProblem
        x0, plant substeps of the example flight.
    view : EngineView
    table : numpy.ndarray, shape (steps, (N+1) n_ps)
        The stage parameters of every update of the example flight (computed
        in Python from the problem's stage parameters).
    """
    import casadi as ca

    from quadmpc.engine.embed import embeddable

    fmt = REAL_FMT[precision][1]
    f = ca.Function("example_f", [desc.x, desc.u, desc.stage_symbols, desc.p_global], [desc.f])
    nx, nu, n_ps = desc.nx, desc.nu, desc.n_ps
    steps = table.shape[0]
    flat = [float(v) for v in table.reshape(-1)] or [0.0]
    body = fill(
        "export_main.c", prefix=prefix, PREFIX=prefix.upper(), N_TABLE=len(flat), TABLE=c_list(flat),
        SUBSTEPS=problem.substeps, DT=repr(view.dt), NX=nx, NU=nu, N_PS_BUF=max(1, (view.horizon + 1) * n_ps),
        N_PG_BUF=max(1, view.n_pg), P_GLOBAL=c_list(view.p_global or (0.0,)), X0=c_list(problem.x0), STEPS=steps,
        N_PS=(view.horizon + 1) * n_ps, FMT=fmt, X_FMT=" ".join([fmt] * nx), U_FMT=" ".join([fmt] * nu),
        X_ARGS=", ".join(f"x[{j}]" for j in range(nx)), U_ARGS=", ".join(f"(double)u[{j}]" for j in range(nu)),
        **work_sizes(f))
    generated = embeddable(casadi_c([f], "example_f"), body)
    return fill("export_main_head.c", prefix=prefix) + generated + body
