"""Split a CasADi SX function at the nodes that depend only on some of its inputs.

The engine calls its per-stage gradient ``qe_grad`` seven times per update at
every stage (k_max + 2 residual sweeps), with the same stage parameters,
global parameters, ε and δ each time: only x, u, u_prev and λ change between
the sweeps. The part of the function that depends on the unchanging inputs
alone (e.g. Q·δ/2, ε·δ, the feed-forward m(a_r + g) − m d) is therefore the
same in every sweep. :func:`split_invariant` cuts the function's expression
graph there: ``pre(invariant inputs) -> c`` computes those values once per
update and stage, ``main(all inputs, c) -> outputs`` the rest.

The two functions perform exactly the operations of the original on the same
operands (the graph is rebuilt instruction by instruction), so ``main(…,
pre(…))`` gives the original's bits; :func:`split_invariant` checks that
numerically and falls back to no split (an empty ``c``) if it is ever not so.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np


@dataclasses.dataclass(frozen=True)
class InvariantSplit:
    """``f`` cut at its invariant nodes.

    Attributes
    ----------
    pre : casadi.Function
        ``pre(invariant inputs, in f's order) -> c`` (nc,).
    main : casadi.Function
        ``main(f's inputs..., c) -> f's outputs``.
    nc : int
        Number of values handed from ``pre`` to ``main`` (0: nothing to hoist,
        or the split was not possible; ``main`` then ignores ``c``).
    """

    pre: ca.Function
    main: ca.Function
    nc: int


def _rebuild(f: ca.Function, invariant: frozenset):
    """f's graph rebuilt instruction by instruction on fresh symbols, as two graphs: the invariant
    values that feed a varying operation or an output (the boundary, on the invariant inputs) and the
    outputs with a symbol c_j in place of each boundary value. None if f holds an operation this
    cannot rebuild (e.g. a call node)."""
    ins = [ca.SX.sym(f.name_in(k), f.sparsity_in(k)) for k in range(f.n_in())]
    inv = {k for k in range(f.n_in()) if f.name_in(k) in invariant}
    # Per work slot: its kind ("c" constant, "i" invariant input entry, "p" invariant computed,
    # "v" varying) and its expression (for "p": on the invariant inputs).
    work, kind = {}, {}
    outs = [[ca.SX(0.0)] * f.nnz_out(k) for k in range(f.n_out())]
    boundary, symbols, by_hash = [], [], {}

    def operand(w):
        """The main graph's view of slot w: a "p" value becomes (once) a symbol of c."""
        if kind[w] != "p":
            return work[w]
        key = work[w].element_hash()
        if key not in by_hash:
            by_hash[key] = ca.SX.sym(f"c_{len(boundary)}")
            boundary.append(work[w])
            symbols.append(by_hash[key])
        return by_hash[key]

    for k in range(f.n_instructions()):
        op, o, i = f.instruction_id(k), f.instruction_output(k), f.instruction_input(k)
        if op == ca.OP_INPUT:
            work[o[0]] = ins[i[0]].nz[i[1]]
            kind[o[0]] = "i" if i[0] in inv else "v"
        elif op == ca.OP_OUTPUT:
            outs[o[0]][o[1]] = operand(i[0])
        elif op == ca.OP_CONST:
            work[o[0]] = ca.SX(f.instruction_constant(k))
            kind[o[0]] = "c"
        elif len(i) in (1, 2) and len(o) == 1:
            kinds = [kind[w] for w in i]
            if "v" in kinds:
                args = [operand(w) for w in i]
                kind[o[0]] = "v"
            else:
                args = [work[w] for w in i]
                kind[o[0]] = "p" if ("i" in kinds or "p" in kinds) else "c"
            work[o[0]] = ca.SX.unary(op, args[0]) if len(i) == 1 else ca.SX.binary(op, args[0], args[1])
        else:
            return None
    outputs = [ca.SX(f.sparsity_out(k), ca.vertcat(*outs[k]) if outs[k] else ca.SX(0, 1)) for k in range(f.n_out())]
    c = ca.vertcat(*symbols) if symbols else ca.SX.sym("c", 0)
    return ins, sorted(inv), outputs, boundary, c


def _same_bits(f: ca.Function, pre: ca.Function, main: ca.Function, inv: list, rng: np.random.Generator) -> bool:
    """Whether main(args, pre(invariant args)) equals f(args) bit for bit on a few random arguments."""
    for _ in range(3):
        args = [ca.DM(f.sparsity_in(k), rng.uniform(-2.0, 2.0, f.sparsity_in(k).nnz())) for k in range(f.n_in())]
        ref = f.call(args)
        got = main.call(args + [pre.call([args[k] for k in inv])[0]])
        for a, b in zip(ref, got):
            if not np.array_equal(np.asarray(a.nonzeros()), np.asarray(b.nonzeros()), equal_nan=True):
                return False
    return True


def split_invariant(f: ca.Function, invariant, name_pre: str, name_main: str) -> InvariantSplit:
    """Cut the SX function ``f`` where its values stop depending only on the inputs ``invariant``.

    Parameters
    ----------
    f : casadi.Function
        An SX function.
    invariant : iterable of str
        Names of f's inputs that stay fixed over many calls.
    name_pre, name_main : str
        Names of the two functions.

    Returns
    -------
    InvariantSplit
        ``main(f's inputs, pre(invariant inputs))`` equals ``f`` bit for bit.
    """
    invariant = frozenset(invariant)
    unknown = invariant - set(f.name_in())
    if unknown:
        raise ValueError(f"split_invariant: {f.name()} has no inputs {sorted(unknown)}")
    names_in = list(f.name_in())
    c_name = "c"  # the name of main's extra input and pre's output, unique among f's names
    while c_name in names_in or c_name in f.name_out():
        c_name += "_"
    built = _rebuild(f, invariant)
    if built is not None:
        ins, inv, outputs, boundary, c_sym = built
        pre = ca.Function(name_pre, [ins[k] for k in inv], [ca.vertcat(*boundary) if boundary else ca.SX(0, 1)],
                          [names_in[k] for k in inv], [c_name])
        main = ca.Function(name_main, ins + [c_sym], outputs, names_in + [c_name], list(f.name_out()))
        if _same_bits(f, pre, main, inv, np.random.default_rng(0)):
            return InvariantSplit(pre=pre, main=main, nc=len(boundary))
    # No split: main is f with an unused empty c, pre returns nothing.
    ins = f.sx_in()
    inv = [k for k in range(f.n_in()) if names_in[k] in invariant]
    c_sym = ca.SX.sym("c", 0)
    pre = ca.Function(name_pre, [ins[k] for k in inv], [ca.SX(0, 1)], [names_in[k] for k in inv], [c_name])
    main = ca.Function(name_main, ins + [c_sym], f.call(ins), names_in + [c_name], list(f.name_out()))
    return InvariantSplit(pre=pre, main=main, nc=0)
