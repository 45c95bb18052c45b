"""The Fischer–Burmeister constraint formulation: multipliers as unknowns, bounds that hold when active.

With ``OcpDescription(constraint_formulation="fb")`` every inequality of
stage i, ``g(x, u, ps, pg) ≤ 0`` (the finite input bounds ``u − u_max ≤ 0``
and ``u_min − u ≤ 0`` when :attr:`OcpDescription.barrier` is True, then the
rows of ``h``), gets a multiplier μ, and the engine's unknowns per stage are
``w = [u; μ]`` (``nu + n_mult`` entries) instead of ``u``. The per-stage
Hamiltonian is the Lagrangian ::

    H_i = δ (L + ½ρ‖u − u_prev‖² + μᵀ g) + λ_{i+1}ᵀ Φ(x, u)

and the residual of stage i is ``[∂H_i/∂u + ∂H_{i+1}/∂u_prev;
δ φ_ε(μ, −g)]`` with the smoothed Fischer–Burmeister function (Fischer 1992;
as in the C/GMRES literature's semismooth variant) ::

    φ_ε(a, b) = a + b − sqrt(a² + b² + 2ε + ε_0),       ε_0 = 1e-12

whose zeros are ``a ≥ 0, b ≥ 0, a b = ε + ε_0/2``: at ε it is the barrier's
central path ``μ (−g) = ε`` written in primal–dual form, with ε the engine's
barrier weight (``EngineSettings.eps_min`` at the updates, so it is a runtime
setting). The sign (−FB) makes ∂φ/∂μ ∈ [0, 2] (the Jacobi preconditioner
takes positive diagonals). Unlike the barrier, an iterate may cross a bound
and come back (no fraction-to-boundary rule, no log at the bound), and the
Jacobian stays bounded on an active bound. ε_0 keeps the square root's
derivative defined where ε = 0 (the preconditioner's diagonal is taken there).

The engine's generated functions take ``w`` where they take ``u``; the model,
the cost and the constraints read its first nu entries. The applied input is
the first nu entries, clipped into the box (as with the barrier).
"""

from __future__ import annotations

import math

import casadi as ca

__all__ = ["FB_FLOOR", "constraint_rows", "fb_residual", "stage_functions", "state_only_rows", "unknown_bounds"]

#: ε_0 of φ_ε, in the constraint's unit squared: keeps sqrt's derivative finite at ε = 0, a = b = 0.
FB_FLOOR = 1e-12


def constraint_rows(desc) -> list:
    """What each multiplier of ``desc`` stands for, in order: ``("u_max", j)``, ``("u_min", j)``, ``("h", k)``."""
    rows = []
    if desc.barrier:
        rows += [("u_max", j) for j, b in enumerate(desc.u_max) if math.isfinite(b)]
        rows += [("u_min", j) for j, a in enumerate(desc.u_min) if math.isfinite(a)]
    rows += [("h", k) for k in range(desc.nh)]
    return rows


def unknown_bounds(desc) -> tuple:
    """The clip box of the engine's unknowns ``w = [u; μ]``: (lo, hi), tuples of nu + n_mult float."""
    pad = (math.inf,) * len(constraint_rows(desc))
    return tuple(desc.u_min) + tuple(-v for v in pad), tuple(desc.u_max) + pad


def state_only_rows(desc) -> tuple:
    """The rows of ``h`` that do not depend on u (structurally): fb imposes them on the next state."""
    if desc.h is None:
        return ()
    jac = ca.jacobian(desc.h, desc.u)
    return tuple(r for r in range(desc.nh) if jac[r, :].nnz() == 0)


def _constraints(desc, x, u, ps, pg, delta) -> ca.SX:
    """g (n_mult, 1) of stage i: the rows of :func:`constraint_rows`, each ≤ 0 when satisfied.

    A row of h that depends on u is ``h(x_i, u_i)``; a state-only row is ``h(x_{i+1})`` with
    ``x_{i+1} = Φ(x_i, u_i)`` (stage i's parameters): x_0 is the measured state, which no input
    changes, so a state-only row there would have no solution once the plant is outside the set.
    The state constraints thereby hold at x_1 … x_N.
    """
    if desc.h is not None:
        hf = ca.Function("h", [desc.x, desc.u, desc.stage_symbols, desc.p_global], [desc.h])
        hv = hf(x, u, ps, pg)
        later = state_only_rows(desc)
        if later:
            hn = hf(desc.model_step(x, u, ps, pg, delta), u, ps, pg)
            hv = ca.vertcat(*[hn[r] if r in later else hv[r] for r in range(desc.nh)])
    out = []
    for kind, j in constraint_rows(desc):
        if kind == "u_max":
            out.append(u[j] - desc.u_max[j])
        elif kind == "u_min":
            out.append(desc.u_min[j] - u[j])
        else:
            out.append(hv[j])
    return ca.vertcat(*out) if out else ca.SX(0, 1)


def fb_residual(mu, g, eps):
    """δ-free φ_ε(μ, −g) = μ − g − sqrt(μ² + g² + 2ε + ε_0), entry-wise (CasADi)."""
    return mu - g - ca.sqrt(mu * mu + g * g + 2.0 * eps + FB_FLOOR)


def _proxy(desc):
    """A barrier-formulation description on the unknowns w = [u; μ], without constraints: the model,
    cost, safe and initial input read u = w[:nu] (its functions are the engine's but for qe_grad)."""
    nu, nm = desc.nu, len(constraint_rows(desc))
    w = ca.SX.sym("w", nu + nm)
    sub = lambda e: ca.substitute(e, desc.u, w[:nu])  # noqa: E731
    lo, hi = unknown_bounds(desc)
    zeros = ca.SX.zeros(nm, 1)
    safe = desc.safe_input if desc.safe_input is not None else ca.SX.zeros(nu, 1)
    init = ca.vertcat(desc.initial_input, zeros) if desc.initial_input is not None else None
    return desc.replace(
        u=w, f=sub(desc.f), stage_cost=sub(desc.stage_cost), u_min=lo, u_max=hi, h=None, rho=0.0, barrier=False,
        safe_input=ca.vertcat(safe, zeros), initial_input=init, constraint_formulation="barrier")


def stage_functions(desc, base_functions) -> dict:
    """The engine's per-stage functions of an fb description (before CSE and hoisting).

    Parameters
    ----------
    desc : OcpDescription
        With ``constraint_formulation == "fb"``.
    base_functions : callable
        ``base_functions(description) -> dict``: the barrier path's functions of a description (the
        proxy on w's are taken from it; qe_grad, qe_grad_jvp and qe_stage_cost are replaced).
    """
    p = _proxy(desc)
    out = dict(base_functions(p))
    nu, nw = desc.nu, p.nu
    x, w, wp, lam = ca.SX.sym("x", desc.nx), ca.SX.sym("u", nw), ca.SX.sym("u_prev", nw), ca.SX.sym("lam", desc.nx)
    ps, pg = ca.SX.sym("p_stage", desc.n_ps), ca.SX.sym("p_global", desc.n_pg)
    eps, delta = ca.SX.sym("eps"), ca.SX.sym("delta")
    u, mu, up = w[:nu], w[nu:], wp[:nu]
    L = ca.Function("L", [desc.x, desc.u, desc.stage_symbols, desc.p_global], [desc.stage_cost])(x, u, ps, pg)
    du = u - up
    g = _constraints(desc, x, u, ps, pg, delta)
    run = L + 0.5 * desc.rho * ca.dot(du, du)
    H = delta * (run + ca.dot(mu, g)) + ca.dot(lam, desc.model_step(x, u, ps, pg, delta))
    Hx = ca.gradient(H, x)
    Hw = ca.vertcat(ca.gradient(H, u), delta * fb_residual(mu, g, eps))
    Hwp = ca.gradient(H, wp)
    sin_h = [x, w, wp, lam, ps, pg, eps, delta]
    n_h = ["x", "u", "u_prev", "lam", "p_stage", "p_global", "eps", "delta"]
    out["qe_grad"] = ca.Function("qe_grad", sin_h, [Hx, Hw, Hwp], n_h, ["H_x", "H_u", "H_up"])
    dx, dlam = ca.SX.sym("dx", desc.nx), ca.SX.sym("dlam", desc.nx)
    dw, dwp = ca.SX.sym("du", nw), ca.SX.sym("du_prev", nw)
    dps, ddelta = ca.SX.sym("dp_stage", desc.n_ps), ca.SX.sym("ddelta")
    wrt, seed = ca.vertcat(x, w, wp, lam, ps, delta), ca.vertcat(dx, dw, dwp, dlam, dps, ddelta)
    out["qe_grad_jvp"] = ca.Function(
        "qe_grad_jvp", sin_h + [dx, dw, dwp, dlam, dps, ddelta],
        [ca.jtimes(Hx, wrt, seed), ca.jtimes(Hw, wrt, seed), ca.jtimes(Hwp, wrt, seed)],
        n_h + ["dx", "du", "du_prev", "dlam", "dp_stage", "ddelta"], ["dH_x", "dH_u", "dH_up"])
    # The stage's cost without any constraint term (the multipliers carry the constraints).
    out["qe_stage_cost"] = ca.Function("qe_stage_cost", [x, w, wp, ps, pg, eps, delta], [delta * run],
                                       ["x", "u", "u_prev", "p_stage", "p_global", "eps", "delta"], ["cost"])
    hval = (ca.Function("h", [desc.x, desc.u, desc.stage_symbols, desc.p_global], [desc.h])(x, u, ps, pg)
            if desc.h is not None else ca.SX(0, 1))
    out["qe_h"] = ca.Function("qe_h", [x, w, ps, pg], [hval], ["x", "u", "p_stage", "p_global"], ["h"])
    return out
