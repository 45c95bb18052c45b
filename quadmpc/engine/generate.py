"""Generate the engine's C from a description: per-stage CasADi functions + the hand-written loops.

:func:`engine_spec` turns an :class:`~quadmpc.engine.description.OcpDescription`
into a :class:`~quadmpc.engine.codegen.KernelSpec`: the per-stage functions of
:meth:`OcpDescription.engine_functions`, the template ``engine.c`` and the
macros of the description's sizes and bounds, and the generated header
``qe_layout.h`` (:mod:`quadmpc.engine.layout`) that ``engine.c`` includes. Nothing depends on the horizon
N, the step δ or any runtime parameter, so the compiled library serves every
N ≤ N_max, every reference and every weight/mass value. :func:`engine_source`
returns the same C text without compiling (for ``quadmpc export``).
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from quadmpc.engine.codegen import KernelSpec, generate_source
from quadmpc.engine.description import OcpDescription
from quadmpc.engine.layout import HEADER, layout_header

#: Name of the C template of the loops.
TEMPLATE = "engine.c"

#: The functions the loops of ``engine.c`` always call with every argument and result (the sweeps'
#: qe_step, qe_grad_pre, qe_grad_c, qe_phix and the update's qe_lyap): generated without null-pointer tests.
STRICT = ("qe_step", "qe_grad_pre", "qe_grad_c", "qe_phix", "qe_lyap")
#: Generated into a second translation unit that the native build compiles at the same time as the
#: loops and the other functions (KernelSpec.split): the directional derivatives (the largest functions;
#: called through a pointer-checked interface, never inlined) and the functions of the fallback paths
#: and the reset. qe_misc and qe_xdot (every update) stay with the loops.
SPLIT = ("qe_step_jvp", "qe_grad_jvp", "qe_phix_jvp", "qe_h", "qe_aux", "qe_vdot", "qe_zinit", "qe_uinit", "qe_derive")


def _c_float(v: float) -> str:
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    return repr(float(v))


def _c_array(values) -> str:
    return "{" + ", ".join(_c_float(v) for v in values) + "}"


def interior_margins(desc: OcpDescription) -> tuple:
    """Distance kept from each bound by the iterate, (n_unknown,): 1e-6 of the box width,
    or 1e-6·max(1, |bound|) for a one-sided entry (the unit of the input); 0 for an unbounded entry
    (the fb multipliers among them)."""
    out = []
    for lo, hi in zip(*desc.unknown_bounds):
        if math.isfinite(lo) and math.isfinite(hi):
            out.append(1e-6 * (hi - lo))
        elif math.isfinite(lo) or math.isfinite(hi):
            b = lo if math.isfinite(lo) else hi
            out.append(1e-6 * max(1.0, abs(b)))
        else:
            out.append(0.0)
    return tuple(out)


def engine_defines(desc: OcpDescription, functions, with_clock: bool = True, hoist: bool = True) -> tuple:
    """The macros of the template: sizes, work sizes of the (densified) functions, bounds."""
    sz = {"QE_ARG": 1, "QE_RES": 1, "QE_IW": 1, "QE_W": 1}
    for f in functions:
        sz["QE_ARG"] = max(sz["QE_ARG"], int(f.sz_arg()))
        sz["QE_RES"] = max(sz["QE_RES"], int(f.sz_res()))
        sz["QE_IW"] = max(sz["QE_IW"], int(f.sz_iw()))
        sz["QE_W"] = max(sz["QE_W"], int(f.sz_w()))
    defines = [
        ("QE_NX", str(desc.nx)), ("QE_NU", str(desc.n_unknown)), ("QE_NPS", str(desc.n_ps)), ("QE_NPG", str(desc.n_pg)),
        ("QE_NPD", str(desc.n_derived)), ("QE_NZ", str(desc.nz)), ("QE_NC", str(desc.n_grad_invariant)), ("QE_HAS_AUX", "1" if desc.lyapunov is not None else "0"),
        *((k, str(v)) for k, v in sz.items()),
        ("QE_UMIN_INIT", _c_array(desc.unknown_bounds[0])), ("QE_UMAX_INIT", _c_array(desc.unknown_bounds[1])),
        ("QE_MARGIN_INIT", _c_array(interior_margins(desc))),
    ]
    if with_clock:
        defines.append(("QM_WITH_CLOCK", "1"))
    if not hoist:
        defines.append(("QE_HOIST", "0"))
    return tuple(defines)


def engine_spec(desc: OcpDescription, with_clock: bool = True, hoist: bool = True) -> KernelSpec:
    """The kernel description of ``desc`` (compiles nothing).

    Parameters
    ----------
    desc : OcpDescription
    with_clock : bool
        Define ``QM_WITH_CLOCK`` (the update measures its own time with
        ``clock_gettime``), default True; the export leaves it out.
    hoist : bool
        Keep qe_grad_pre's values of every stage in the work for all the
        sweeps of an update (default True); False evaluates them at each stage
        call instead (``QE_HOIST 0``: the same bits, 2 N_max n_c doubles less
        work, slower; the export, for a flight computer's RAM).
    """
    if not isinstance(desc, OcpDescription):
        raise ValueError(f"engine_spec needs an OcpDescription, got {type(desc).__name__}")
    spec = KernelSpec(name=f"engine_{desc.name}", functions=desc.engine_functions(), templates=(TEMPLATE,))
    # The work sizes are those of the densified functions the spec holds.
    return KernelSpec(name=spec.name, functions=spec.functions, templates=spec.templates,
                      defines=engine_defines(desc, spec.functions, with_clock, hoist), strict=STRICT,
                      split=SPLIT, headers=((HEADER, layout_header()),))


def engine_source(desc: OcpDescription, with_clock: bool = False, hoist: bool = True) -> str:
    """The complete C source of the engine of ``desc`` (CasADi part, macros, loops), without compiling
    (``with_clock``, ``hoist``: as :func:`engine_spec`). It includes ``qe_layout.h``
    (:func:`quadmpc.engine.layout.layout_header`; an export inlines :func:`~quadmpc.engine.layout.layout_body`)."""
    spec = engine_spec(desc, with_clock=with_clock, hoist=hoist)
    with tempfile.TemporaryDirectory(prefix="quadmpc-engine-") as tmp:
        path = generate_source(spec, Path(tmp) / f"{spec.name}.c")
        return path.read_text()
