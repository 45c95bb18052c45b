"""Stage parameters as data: a CasADi SX function of time, run by a small interpreter inside the engine.

A reference trajectory (or any function ``t ↦ p_stage``) changes at run
time, so it must not be compiled. :func:`stage_program` turns the
instruction list of an SX ``casadi.Function`` of one scalar input (time, s)
into integer and constant arrays; the engine's C (``qe_program`` in
``engine.c``) evaluates them at every stage time t + iδ within the one fused
update. Each operation is evaluated exactly as CasADi's own virtual machine
evaluates it (the same C library calls), so the samples equal those of
:meth:`quadmpc.references.Reference.evaluate` bit for bit.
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


@dataclasses.dataclass(frozen=True, eq=False)
class StageProgram:
    """The arrays of one stage-parameter program.

    Attributes
    ----------
    code : (4 + 4 n_ins,) int64 array
        ``[n_ins, n_work, n_out, 0]`` then per instruction ``(op, dst, a, b)``
        (work indices; for an output ``dst`` is the column of the stage row or −1 to drop;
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
    code = np.zeros(4 + 4 * len(rows), dtype=np.int64)
    code[0:4] = (len(rows), max(int(fun.sz_w()), 1), n_ps, 0)
    if rows:
        code[4:] = np.asarray(rows, dtype=np.int64).reshape(-1)
    return StageProgram(code=code, consts=np.asarray(consts if consts else [0.0], dtype=float), n_ps=int(n_ps))
