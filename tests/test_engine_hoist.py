"""qe_grad cut at its invariant nodes (quadmpc.engine.hoist): main(…, pre(…)) against the uncut function.

Reference: the uncut CasADi function on the same inputs; tolerance: none (the same bits, compared with
numpy.array_equal), as the cut functions perform the same operations on the same operands.
"""

import casadi as ca
import numpy as np
import pytest

from quadmpc.engine.hoist import split_invariant
from quadmpc.quadrotor.description import quadrotor_description
from quadmpc.examples import cartpole, quadrotor, unicycle
from quadmpc.quadrotor.ocp import Ocp

INVARIANT = ("p_stage", "p_global", "eps", "delta")


def _composed_equals(f, sp, rng, draws=20):
    names = list(f.name_in())
    pre_names = list(sp.pre.name_in())
    for _ in range(draws):
        args = {n: rng.uniform(-3.0, 3.0, f.sparsity_in(k).nnz()) for k, n in enumerate(names)}
        ref = f.call([args[n] for n in names])
        c = sp.pre.call([args[n] for n in pre_names])[0]
        got = sp.main.call([args[n] for n in names] + [c])
        for a, b in zip(ref, got):
            if not np.array_equal(np.asarray(a).ravel(), np.asarray(b).ravel(), equal_nan=True):
                return False
    return True


@pytest.mark.parametrize("which", ["quadrotor", "quadrotor-rk4", "cartpole", "quadrotor12", "unicycle"])
def test_cut_gradient_has_the_same_bits(which):
    if which.startswith("quadrotor") and which != "quadrotor12":
        desc = quadrotor_description(Ocp(discretization="rk4" if which.endswith("rk4") else "euler"))
    else:
        desc = {"cartpole": cartpole, "quadrotor12": quadrotor, "unicycle": unicycle}[which].description()
    fs = desc.functions()
    assert desc.n_grad_invariant == fs["qe_grad_pre"].nnz_out(0)
    sp = split_invariant(fs["qe_grad"], INVARIANT, "pre", "main")
    assert _composed_equals(fs["qe_grad"], sp, np.random.default_rng(1))
    # The description's own pair, as the engine calls it.
    pair = type(sp)(pre=fs["qe_grad_pre"], main=fs["qe_grad_c"], nc=desc.n_grad_invariant)
    assert _composed_equals(fs["qe_grad"], pair, np.random.default_rng(2))


def test_quadrotor_gradient_hoists_the_weights_and_feedforward():
    # Q δ/2 (6), R δ/2 (3), ε δ, δ/2 and the feed-forward m (a_r + g) − m d (3): 14 values per stage
    # with CasADi 3.8 (at least 10 whatever the form CasADi's AD gives them).
    desc = quadrotor_description(Ocp())
    assert desc.n_grad_invariant >= 10
    f = desc.functions()["qe_grad"]
    main = desc.functions()["qe_grad_c"]
    assert main.n_instructions() < f.n_instructions()


def test_invariant_output_and_nothing_to_hoist():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    f = ca.Function("f", [x, p], [x * (p[0] * p[1]), p[0] * p[0] + 1.0, x[0] + p[1]], ["x", "p"], ["a", "b", "c"])
    sp = split_invariant(f, ["p"], "pre", "main")
    assert sp.nc == 2  # p0 p1 (feeds x ·) and p0² + 1 (an output)
    assert _composed_equals(f, sp, np.random.default_rng(3))
    g = ca.Function("g", [x, p], [x * p], ["x", "p"], ["y"])
    sp0 = split_invariant(g, ["p"], "pre", "main")
    assert sp0.nc == 0 and sp0.pre.nnz_out(0) == 0
    assert _composed_equals(g, sp0, np.random.default_rng(4))


def test_call_nodes_are_not_cut():
    x, p = ca.SX.sym("x"), ca.SX.sym("p")
    inner = ca.Function("inner", [p], [p * p])
    y = inner.call([p], False, True)[0]  # a call node in the SX graph (never inlined)
    f = ca.Function("f", [x, p], [x * y], ["x", "p"], ["y"])
    sp = split_invariant(f, ["p"], "pre", "main")
    assert sp.nc == 0
    assert _composed_equals(f, sp, np.random.default_rng(5))


def test_unknown_invariant_input_is_named():
    x = ca.SX.sym("x")
    with pytest.raises(ValueError, match="no inputs \\['q'\\]"):
        split_invariant(ca.Function("f", [x], [x * x], ["x"], ["y"]), ["q"], "pre", "main")
