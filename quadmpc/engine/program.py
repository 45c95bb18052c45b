"""Stage parameters as data: a CasADi SX function of time, run by a small interpreter inside the engine.

A reference trajectory (or any function ``t ↦ p_stage``) changes at run
time, so it must not be compiled. :func:`stage_program` turns the
instruction list of an SX ``casadi.Function`` of one scalar input (time, s)
into integer and constant arrays; the engine's C (``qe_program`` in
``engine.c``) evaluates them at every stage time t + iδ within the one fused
update. Each operation is evaluated exactly as CasADi's own virtual machine
evaluates it (the same C library calls), with one exception: the sine and
cosine of a value affine in the time, ω t + φ with ω a constant of the
program (every periodic reference has them), are computed once per 16
stages and rotated by ω(t_{i+1} − t_i) in between when the horizon has more
than 16 stages (:data:`OP_SINCOS_AFFINE`; they were ~15 % of an update at
N = 50–100). Up to 16 stages, and for outputs that use no such value, the
samples equal those of :meth:`quadmpc.quadrotor.references.Reference.evaluate` bit for
bit; the others agree to a few ulp (≤ 1e-14 relative, tested).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

#: CasADi operations the interpreter implements (by CasADi's op code).
SUPPORTED_OPS = frozenset(getattr(ca, n) for n in (
    "OP_ASSIGN", "OP_ADD", "OP_SUB", "OP_MUL", "OP_DIV", "OP_NEG", "OP_EXP", "OP_LOG", "OP_POW", "OP_CONSTPOW",
    "OP_SQRT", "OP_SQ", "OP_TWICE", "OP_SIN", "OP_COS", "OP_TAN", "OP_ASIN", "OP_ACOS", "OP_ATAN", "OP_LT",
    "OP_LE", "OP_EQ", "OP_NE", "OP_NOT", "OP_AND", "OP_OR", "OP_FLOOR", "OP_CEIL", "OP_FMOD", "OP_FABS",
    "OP_SIGN", "OP_COPYSIGN", "OP_IF_ELSE_ZERO", "OP_FMIN", "OP_FMAX", "OP_INV", "OP_SINH", "OP_COSH", "OP_TANH",
    "OP_ATAN2", "OP_CONST", "OP_INPUT", "OP_OUTPUT"))


#: The interpreter's own operation: ``(OP_SINCOS, d_sin, a, d_cos)`` sets w[d_sin] = sin(w[a]) and
#: w[d_cos] = cos(w[a]) next to each other (so that the compiler makes them one sincos call).
OP_SINCOS = 100

#: ``(OP_SINCOS_AFFINE, d_sin, a, d_cos)`` then the data row ``(OP_SLOPE, k, 0, 0)``: w[d_sin], w[d_cos] =
#: sin, cos of w[a], where w[a] = ω t_i + φ is affine in the stage time with the slope ω = consts[k]: by a
#: sincos at stages 0, 1 and every 16th, by rotating the previous stage's pair by ω (t_{i+1} − t_i) in between
#: (with more than 16 stages; otherwise every pair by a sincos, as OP_SINCOS).
OP_SINCOS_AFFINE = 101
#: The data row of :data:`OP_SINCOS_AFFINE` (consumed by it, never executed alone).
OP_SLOPE = 102

_BINARY = frozenset(getattr(ca, n) for n in (
    "OP_ADD", "OP_SUB", "OP_MUL", "OP_DIV", "OP_POW", "OP_CONSTPOW", "OP_LT", "OP_LE", "OP_EQ", "OP_NE", "OP_AND",
    "OP_OR", "OP_FMOD", "OP_COPYSIGN", "OP_IF_ELSE_ZERO", "OP_FMIN", "OP_FMAX", "OP_ATAN2"))


def _optimise(rows, consts):
    """Rewrite CasADi's instruction rows into fewer, equivalent ones.

    Every value gets its own work slot (single assignment), so that repeated
    operations on one value (CasADi's SX instructions compute e.g. sin(ω t)
    once per output that uses it) are evaluated once, equal constants are
    loaded once, assignments become aliases, values no output needs are
    dropped, and a sin and a cos of one value become one ``OP_SINCOS``. Each
    remaining operation is the same C call on the same operands, so every
    output keeps its bits.

    Returns
    -------
    rows : list of (op, dst, a, b)
    n_work : int
        Work doubles the rewritten rows need.
    """
    slot = {}      # CasADi work index -> value id
    values = []    # value id -> (op, a, b) on value ids (a = constant index for OP_CONST)
    key_of = {}    # (op, operands) -> value id
    outputs = []   # (column or -1, value id)
    for op, dst, a, b in rows:
        if op == ca.OP_OUTPUT:
            if dst >= 0:  # an output the row keeps
                outputs.append((dst, slot[a]))
            continue
        if op == ca.OP_ASSIGN:
            slot[dst] = slot[a]
            continue
        if op == ca.OP_CONST:
            key = (op, np.float64(consts[a]).tobytes())
            operands = (a, 0)
        elif op == ca.OP_INPUT:
            key = (op,)
            operands = (0, 0)
        else:
            operands = (slot[a], slot[b] if op in _BINARY else 0)
            key = (op, *operands)
        if key not in key_of:
            key_of[key] = len(values)
            values.append((op, *operands))
        slot[dst] = key_of[key]
    live = [False] * len(values)
    for _, v in outputs:
        live[v] = True
    for v in range(len(values) - 1, -1, -1):
        op, a, b = values[v]
        if live[v] and op not in (ca.OP_CONST, ca.OP_INPUT):
            live[a] = True
            if op in _BINARY:
                live[b] = True
    cos_of = {a: v for v, (op, a, _) in enumerate(values) if live[v] and op == ca.OP_COS}
    sin_of = {a: v for v, (op, a, _) in enumerate(values) if live[v] and op == ca.OP_SIN}
    slope = _slopes(values, consts)
    out_rows, done = [], set()
    n_work = len(values)
    for v, (op, a, b) in enumerate(values):
        if not live[v] or v in done:
            continue
        if op in (ca.OP_SIN, ca.OP_COS) and slope[a] not in (None, 0.0):
            # The pair of an affine argument by rotation; a lone sin or cos gets a scratch slot for the other.
            d_sin, d_cos = sin_of.get(a), cos_of.get(a)
            if d_sin is None:
                d_sin, n_work = n_work, n_work + 1
            if d_cos is None:
                d_cos, n_work = n_work, n_work + 1
            consts.append(slope[a])
            out_rows.append((OP_SINCOS_AFFINE, d_sin, a, d_cos))
            out_rows.append((OP_SLOPE, len(consts) - 1, 0, 0))
            done.update(k for k in (sin_of.get(a), cos_of.get(a)) if k is not None)
        elif op in (ca.OP_SIN, ca.OP_COS) and a in sin_of and a in cos_of:
            out_rows.append((OP_SINCOS, sin_of[a], a, cos_of[a]))
            done.update((sin_of[a], cos_of[a]))
        else:
            out_rows.append((op, v, a, b))
    out_rows.extend((ca.OP_OUTPUT, col, v, 0) for col, v in outputs)
    return out_rows, n_work


def _slopes(values, consts) -> list:
    """For every value of :func:`_optimise`'s list, its slope dv/dt when the value is affine in the time
    with a slope known here (a float), else None. Constant values have slope 0; only the exact IEEE
    operations (+, −, ×, ÷, negation, doubling) are folded, on constants whose value is known."""
    slope, cval = [], []  # slope (float or None); value of a constant (float or None)
    for op, a, b in values:
        s = c = None
        if op == ca.OP_CONST:
            s, c = 0.0, float(consts[a])
        elif op == ca.OP_INPUT:
            s = 1.0
        elif op in (ca.OP_ADD, ca.OP_SUB):
            sign = 1.0 if op == ca.OP_ADD else -1.0
            if slope[a] is not None and slope[b] is not None:
                s = slope[a] + sign * slope[b]
            if cval[a] is not None and cval[b] is not None:
                c = cval[a] + sign * cval[b]
        elif op == ca.OP_MUL:
            if cval[a] is not None and cval[b] is not None:
                s, c = 0.0, cval[a] * cval[b]
            elif cval[a] is not None and slope[b] is not None:
                s = cval[a] * slope[b]
            elif cval[b] is not None and slope[a] is not None:
                s = cval[b] * slope[a]
        elif op == ca.OP_DIV:
            if cval[b] is not None and cval[b] != 0.0 and slope[a] is not None:
                s = slope[a] / cval[b]
                c = None if cval[a] is None else cval[a] / cval[b]
        elif op in (ca.OP_NEG, ca.OP_TWICE):
            k = -1.0 if op == ca.OP_NEG else 2.0
            s = None if slope[a] is None else k * slope[a]
            c = None if cval[a] is None else k * cval[a]
        slope.append(s if s is None or np.isfinite(s) else None)
        cval.append(c)
    return slope


@dataclasses.dataclass(frozen=True, eq=False)
class StageProgram:
    """The arrays of one stage-parameter program.

    Attributes
    ----------
    code : (4 + 4 n_ins,) int64 array
        ``[n_ins, n_work, n_out, 0]`` then per instruction ``(op, dst, a, b)``
        (CasADi's op codes, :data:`OP_SINCOS` and :data:`OP_SINCOS_AFFINE` with its
        :data:`OP_SLOPE` row, after :func:`_optimise`; work indices; for an output ``dst`` is the column of the stage row or −1 to drop;
        structural zeros of the outputs are written as zeros by the engine).
    consts : (n_const,) float64 array
        Constants referenced by ``OP_CONST`` instructions (``a`` = index).
    n_ps : int
        Length of the row the program writes.
    """

    code: np.ndarray
    consts: np.ndarray
    n_ps: int

    @property
    def n_work(self) -> int:
        """Work doubles the interpreter needs."""
        return int(self.code[1])


def stage_program(fun: ca.Function, columns=None) -> StageProgram:
    """Compile the SX function ``fun(t) -> outputs`` into a :class:`StageProgram`.

    Parameters
    ----------
    fun : casadi.Function
        SX function of one scalar input (time, s).
    columns : sequence of int or None, optional
        For every output of ``fun``, the column of the stage row where its
        first entry goes, or None to drop that output; default: all outputs
        concatenated in order.

    Raises
    ------
    ValueError
        If ``fun`` is not an SX function of one scalar, or uses an operation
        the interpreter does not implement (the caller then samples in Python).
    """
    if not isinstance(fun, ca.Function) or not fun.is_a("SXFunction"):
        raise ValueError("stage_program needs an SX casadi.Function of the time")
    if fun.n_in() != 1 or fun.nnz_in(0) != 1:
        raise ValueError(f"stage_program needs a function of one scalar (time), {fun.name()} has inputs "
                         f"{[fun.size_in(i) for i in range(fun.n_in())]}")
    sizes = [fun.numel_out(i) for i in range(fun.n_out())]
    # Output entries are nonzeros of (possibly sparse) outputs: place each at its dense index.
    dense_index = [fun.sparsity_out(i).find() for i in range(fun.n_out())]
    if columns is None:
        columns = list(np.cumsum([0] + sizes[:-1]))
    if len(columns) != fun.n_out():
        raise ValueError(f"columns must have one entry per output ({fun.n_out()}), got {len(columns)}")
    n_ps = max([c + s for c, s in zip(columns, sizes) if c is not None], default=0)
    rows, consts = [], []
    for k in range(fun.n_instructions()):
        op = int(fun.instruction_id(k))
        if op not in SUPPORTED_OPS:
            raise ValueError(f"stage_program: CasADi operation {op} of {fun.name()} is not supported")
        ins = list(fun.instruction_input(k))
        outs = list(fun.instruction_output(k))
        if op == ca.OP_CONST:
            consts.append(float(fun.instruction_constant(k)))
            rows.append((op, outs[0], len(consts) - 1, 0))
        elif op == ca.OP_INPUT:
            rows.append((op, outs[0], 0, 0))
        elif op == ca.OP_OUTPUT:
            col = columns[outs[0]]
            rows.append((op, -1 if col is None else int(col) + int(dense_index[outs[0]][outs[1]]), ins[0], 0))
        else:
            rows.append((op, outs[0], ins[0], ins[1] if len(ins) > 1 else 0))
    rows, n_work = _optimise(rows, consts)
    code = np.zeros(4 + 4 * len(rows), dtype=np.int64)
    code[0:4] = (len(rows), max(n_work, 1), n_ps, 0)
    if rows:
        code[4:] = np.asarray(rows, dtype=np.int64).reshape(-1)
    return StageProgram(code=code, consts=np.asarray(consts if consts else [0.0], dtype=float), n_ps=int(n_ps))
