"""The layout of the engine's settings, inputs, state and outputs: one table for C and Python.

The C loops of ``engine.c`` index the caller's double arrays through the
``QE_S_*`` (settings), ``QE_I_*`` (inputs), ``QE_ST_*`` (state) and ``QE_O_*``
(outputs) macros of the header ``qe_layout.h``; :class:`quadmpc.engine.Engine`
indexes the same arrays through :data:`SETTINGS_INDEX` and :func:`output_index`.
Both come from the tables below, so they cannot disagree: the code
generation writes :func:`layout_header` beside every engine source (the
header is part of the content hash), and the export inlines
:func:`layout_body` into its single C file.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = [
    "HEADER",
    "OUTPUTS",
    "SETTINGS",
    "SETTINGS_INDEX",
    "SETTINGS_SIZE",
    "layout_body",
    "layout_header",
    "output_index",
    "output_size",
]

#: File name of the generated header, as ``engine.c`` includes it.
HEADER = "qe_layout.h"

#: Settings vector (casadi_real array): (Python name, C suffix of ``QE_S_``, comment or "") in order.
SETTINGS = (
    ("dt", "DT", "update period (continuation step, aux-law integral), s"),
    ("zeta", "ZETA", "continuation gain, 1/s"),
    ("fd_step", "FD_STEP", "forward-difference step h"),
    ("gmres_tol", "GMRES_TOL", "relative GMRES tolerance"),
    ("kmax", "KMAX", "GMRES iterations per update"),
    ("jvp_ad", "JVP_AD", "1: exact forward-mode products, 0: forward differences"),
    ("predictor", "PREDICTOR", "1: parameter-rate terms in the right-hand side"),
    ("lyapunov", "LYAPUNOV", "0 off, 1 strict, 2 ball"),
    ("vmin", "VMIN", "ball radius of rule 2"),
    ("tau", "TAU", "fraction to the boundary"),
    ("precond", "PRECOND", "1: right Jacobi preconditioner"),
    ("diverge", "DIVERGE", "||F|| above which the iterate restarts"),
    ("N", "N", "horizon N (<= nmax)"),
    ("step", "STEP", "fixed shooting interval delta, s (when QE_S_TF == 0)"),
    ("tf", "TF", "T_f of the growing horizon T(t) = T_f (1 - exp(-alpha t)), s; 0: fixed step"),
    ("alpha", "ALPHA", "alpha of the growing horizon, 1/s"),
    ("barrier", "BARRIER", "1: the box is enforced through the barrier (and the fraction-to-boundary rule)"),
    ("newton_tol", "NEWTON_TOL", "Newton tolerance on ||F||"),
    ("newton_max", "NEWTON_MAX", "Newton iterations per eps"),
    ("eps0", "EPS0", ""),
    ("eps_min", "EPS_MIN", ""),
    ("omega", "OMEGA", ""),
    ("refresh", "REFRESH", "recompute diag(F_U) every this many updates (0: at reset only)"),
    ("step0", "STEP0", "length of the first interval delta_0, s (0: delta, the uniform grid)"),
    ("shift", "SHIFT", "shift U and Udot by this many stages before each update (0: none)"),
    ("init", "INIT", "1: qe_reset starts from the description's initial input at every stage"),
)

#: Output array: (Python name, C suffix of ``QE_O_``, width "nu" or 1, comment or "") in order.
OUTPUTS = (
    ("u", "U", "nu", "applied input (NU)"),
    ("u_star", "USTAR", "nu", "C/GMRES input (NU)"),
    ("u_aux", "UAUX", "nu", "auxiliary law, clipped (NU)"),
    ("residual_norm", "RES", 1, "||F|| at the start of the update"),
    ("iterations", "ITERS", 1, ""),
    ("gmres_residual", "GMRES_RES", 1, ""),
    ("fallback", "FALLBACK", 1, "0 none, 1 Lyapunov, 2 non-finite state, 3 diverged"),
    ("V", "V", 1, ""),
    ("Vdot_star", "VDOT_STAR", 1, ""),
    ("Vdot_aux", "VDOT_AUX", 1, ""),
    ("kernel_ns", "KERNEL_NS", 1, ""),
    ("error", "ERR", 1, "tracking error of the description"),
    ("newton_iterations", "NEWTON_ITERS", 1, ""),
    ("newton_residual", "NEWTON_RES", 1, ""),
    ("newton_converged", "NEWTON_OK", 1, ""),
    ("delta", "DELTA", 1, "shooting interval used, s"),
)

#: Position of every setting in the settings vector.
SETTINGS_INDEX = MappingProxyType({name: k for k, (name, _, _) in enumerate(SETTINGS)})
#: Length of the settings vector.
SETTINGS_SIZE = len(SETTINGS)

# The state (persistent between updates) for a capacity nm: (C suffix of QE_ST_, C expression).
# Python reads these offsets from the library (qe_layout), so only C needs the expressions.
_STATE = (
    ("U(nm)", "0"),
    ("W(nm)", "((nm) * QE_NU)"),
    ("UPREV(nm)", "(2 * (nm) * QE_NU)"),
    ("Z(nm)", "(2 * (nm) * QE_NU + QE_NU)"),
    ("EPS(nm)", "(2 * (nm) * QE_NU + QE_NU + QE_NZ)"),
    ("COUNT(nm)", "(2 * (nm) * QE_NU + QE_NU + QE_NZ + 1)"),
    ("D0(nm)", "(2 * (nm) * QE_NU + QE_NU + QE_NZ + 2)"),
    ("SIZE(nm)", "(3 * (nm) * QE_NU + QE_NU + QE_NZ + 2)"),
)


def _output_offsets() -> tuple:
    """(a, b) of every output's offset a·nu + b, and of the size (last)."""
    a = b = 0
    offsets = []
    for _, _, width, _ in OUTPUTS:
        offsets.append((a, b))
        if width == "nu":
            a += 1
        else:
            b += int(width)
    return tuple(offsets) + ((a, b),)


def output_index(nu: int) -> MappingProxyType:
    """Positions in the output array of ``engine.c`` for an input size nu: a slice (width nu) or an int."""
    index = {}
    for (name, _, width, _), (a, b) in zip(OUTPUTS, _output_offsets()):
        start = a * nu + b
        index[name] = slice(start, start + nu) if width == "nu" else start
    return MappingProxyType(index)


def output_size(nu: int) -> int:
    """Length of the output array for an input size nu."""
    a, b = _output_offsets()[-1]
    return a * nu + b


def _c_offset(a: int, b: int) -> str:
    if a == 0:
        return str(b)
    term = "QE_NU" if a == 1 else f"{a} * QE_NU"
    return f"({term})" if b == 0 else f"({term} + {b})"


def _define(name: str, value: str, comment: str, column: int) -> str:
    line = f"#define {name} {value}"
    return f"{line.ljust(column - 1)} /* {comment} */\n" if comment else line + "\n"


def layout_body() -> str:
    """The macros of ``qe_layout.h`` without its include guard (what the export inlines)."""
    parts = ["/* Settings (casadi_real array). */\n"]
    # The comments start in one column per block (27 for the settings, 42 for the outputs).
    parts += [_define(f"QE_S_{c}", str(k), comment, 27) for k, (_, c, comment) in enumerate(SETTINGS)]
    parts.append(f"#define QE_S_SIZE {SETTINGS_SIZE}\n")
    parts.append("\n/* Inputs: [t, x (NX)]. */\n#define QE_I_SIZE (1 + QE_NX)\n")
    parts.append("\n/* State (persistent between updates), for a capacity nmax. */\n")
    parts += [f"#define QE_ST_{c} {expr}\n" for c, expr in _STATE]
    parts.append("\n/* Outputs. */\n")
    offsets = _output_offsets()
    parts += [_define(f"QE_O_{c}", _c_offset(*ab), comment, 42) for (_, c, _, comment), ab in zip(OUTPUTS, offsets)]
    parts.append(f"#define QE_O_SIZE {_c_offset(*offsets[-1])}\n")
    return "".join(parts)


def layout_header() -> str:
    """The text of ``qe_layout.h``: :func:`layout_body` inside an include guard."""
    return ("/* qe_layout.h - generated by quadmpc.engine.layout (do not edit): the indices of the engine's\n"
            " * settings, inputs, state and outputs, the same table as quadmpc.engine.layout's. */\n"
            "#ifndef QE_LAYOUT_H\n#define QE_LAYOUT_H\n\n" + layout_body() + "\n#endif /* QE_LAYOUT_H */\n")
