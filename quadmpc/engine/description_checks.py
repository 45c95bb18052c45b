"""Validation of an :class:`~quadmpc.engine.description.OcpDescription`, before anything is compiled.

Every check names the field at fault (``OcpDescription.<field> ...``) and, for
an expression, the symbols it may depend on. :func:`check_description` runs
them all in the description's ``__post_init__`` and stores the normalised
values (pure symbol columns, dense expressions of the right shape, float
bounds); the description module keeps only the problem and its functions.
"""

from __future__ import annotations

import math
import re

import casadi as ca
import numpy as np

from quadmpc.engine.names import CONSTRAINT_FORMULATIONS, DISCRETIZATIONS, HORIZON_RANGE

__all__ = ["check_description", "check_lyapunov"]

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _is_real(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def _symbol(value, field: str, allow_empty: bool) -> ca.SX:
    """A pure SX column of symbols (or an empty one)."""
    if not isinstance(value, ca.SX):
        raise ValueError(f"OcpDescription.{field} must be a casadi.SX column of symbols, got {type(value).__name__}")
    if value.numel() == 0:
        if not allow_empty:
            raise ValueError(f"OcpDescription.{field} must have at least one entry")
        return ca.SX(0, 1)
    if value.size2() != 1:
        raise ValueError(f"OcpDescription.{field} must be a column (n, 1), got shape {value.shape}")
    if not value.is_valid_input():
        raise ValueError(f"OcpDescription.{field} must consist of pure symbols (ca.SX.sym), not expressions")
    return value


def _expr(value, field: str, shape, allowed: ca.SX, allowed_text: str) -> ca.SX:
    """An SX expression of ``shape`` depending only on the symbols of ``allowed``."""
    if _is_real(value):
        value = ca.SX(float(value))
    if isinstance(value, ca.DM):
        value = ca.SX(value)
    if isinstance(value, ca.MX):
        raise ValueError(f"OcpDescription.{field} must be an SX expression (MX is not supported)")
    if not isinstance(value, ca.SX):
        raise ValueError(f"OcpDescription.{field} must be a casadi.SX expression, got {type(value).__name__}")
    if value.numel() == 0 and shape[0] == 0:
        return ca.SX(0, 1)
    if value.shape != shape:
        if value.size2() == 1 or value.size1() == 1:
            if value.numel() == shape[0] * shape[1]:
                value = ca.reshape(value, shape[0], shape[1])
        if value.shape != shape:
            raise ValueError(f"OcpDescription.{field} must have shape {shape}, got {value.shape}")
    free = ca.symvar(value)
    names = {str(s) for s in ca.symvar(allowed)} if allowed.numel() else set()
    allowed_list = ca.symvar(allowed) if allowed.numel() else []
    for s in free:
        if not any(ca.is_equal(s, a) for a in allowed_list):
            raise ValueError(f"OcpDescription.{field} depends on the symbol {s} which is not one of {allowed_text}"
                             f" (known symbols: {sorted(names)})")
    return ca.densify(value)


def _bounds(value, nu: int, field: str) -> tuple:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"OcpDescription.{field} must be {nu} numbers (±inf for an unbounded entry), got {value!r}") from None
    if arr.shape != (nu,):
        raise ValueError(f"OcpDescription.{field} must have nu = {nu} entries, got {arr.size}")
    if np.any(np.isnan(arr)):
        raise ValueError(f"OcpDescription.{field} must not contain NaN, got {arr.tolist()}")
    return tuple(float(a) for a in arr)



def check_description(desc) -> None:
    """Validate every field of the description ``desc`` but its Lyapunov check, normalising in place.

    Raises
    ------
    ValueError
        Naming the first invalid field and its valid values.
    """
    if not isinstance(desc.name, str) or not _IDENT.match(desc.name):
        raise ValueError(f"OcpDescription.name must be a C identifier, got {desc.name!r}")
    x = _symbol(desc.x, "x", False)
    u = _symbol(desc.u, "u", False)
    ps = _symbol(desc.p_stage, "p_stage", True)
    pg = _symbol(desc.p_global, "p_global", True)
    tt = ca.SX(0, 1)
    if desc.t is not None:
        tt = _symbol(desc.t, "t", False)
        if tt.numel() != 1:
            raise ValueError(f"OcpDescription.t must be one scalar symbol (the time, s), got {tt.numel()} entries")
        object.__setattr__(desc, "t", tt)
    allsym = ca.vertcat(x, u, ps, pg, tt)
    if len(ca.symvar(allsym)) != allsym.numel():
        raise ValueError("OcpDescription.x, u, p_stage, p_global and t must be distinct symbols")
    for k, v in (("x", x), ("u", u), ("p_stage", ps), ("p_global", pg)):
        object.__setattr__(desc, k, v)
    nx, nu = x.numel(), u.numel()
    ts = ", t" if desc.t is not None else ""
    ps = ca.vertcat(ps, tt)  # the stage row: what every per-stage expression may depend on
    xups = f"x, u, p_stage, p_global{ts}"
    object.__setattr__(desc, "f", _expr(desc.f, "f", (nx, 1), allsym, xups))
    object.__setattr__(desc, "stage_cost", _expr(desc.stage_cost, "stage_cost", (1, 1), allsym, xups))
    object.__setattr__(desc, "terminal_cost",
                       _expr(desc.terminal_cost, "terminal_cost", (1, 1), ca.vertcat(x, ps, pg),
                             f"x, p_stage, p_global{ts}"))
    lo = _bounds(desc.u_min, nu, "u_min")
    hi = _bounds(desc.u_max, nu, "u_max")
    for j, (a, b) in enumerate(zip(lo, hi)):
        if not a < b or a == math.inf or b == -math.inf:
            raise ValueError(f"OcpDescription.u_min must be < u_max entry-wise; entry {j}: u_min={a}, u_max={b}")
    object.__setattr__(desc, "u_min", lo)
    object.__setattr__(desc, "u_max", hi)
    if desc.h is not None:
        h = desc.h if isinstance(desc.h, ca.SX) else ca.SX(desc.h)
        if h.numel() == 0:
            object.__setattr__(desc, "h", None)
        else:
            if h.size2() != 1:
                raise ValueError(f"OcpDescription.h must be a column (nh, 1), got shape {h.shape}")
            object.__setattr__(desc, "h", _expr(h, "h", (h.size1(), 1), allsym, xups))
    if desc.discretization not in DISCRETIZATIONS:
        raise ValueError(f"OcpDescription.discretization must be one of {DISCRETIZATIONS}, got {desc.discretization!r}")
    lo_n, hi_n = HORIZON_RANGE
    if not (_is_real(desc.horizon) and float(desc.horizon).is_integer() and lo_n <= desc.horizon <= hi_n):
        raise ValueError(f"OcpDescription.horizon (N) must be an integer in [{lo_n}, {hi_n}], got {desc.horizon!r}")
    object.__setattr__(desc, "horizon", int(desc.horizon))
    nmax = desc.horizon if desc.max_horizon is None else desc.max_horizon
    if not (_is_real(nmax) and float(nmax).is_integer() and desc.horizon <= nmax <= hi_n):
        raise ValueError(f"OcpDescription.max_horizon must be an integer in [horizon, {hi_n}] = "
                         f"[{desc.horizon}, {hi_n}], got {desc.max_horizon!r}")
    object.__setattr__(desc, "max_horizon", None if desc.max_horizon is None else int(nmax))
    if desc.horizon_length is None:
        if desc.alpha is not None:
            raise ValueError("OcpDescription.alpha is only used with horizon_length (growing horizon); got alpha "
                             f"{desc.alpha!r} without horizon_length")
        if not (_is_real(desc.step) and math.isfinite(desc.step) and 0.0 < desc.step <= 10.0):
            raise ValueError(f"OcpDescription.step (δ) must be in (0, 10] s, got {desc.step!r}")
        object.__setattr__(desc, "step", float(desc.step))
    else:
        if desc.step is not None:
            raise ValueError("OcpDescription: give either step (fixed δ) or horizon_length and alpha "
                             "(growing horizon), not both; set step=None")
        if not (_is_real(desc.horizon_length) and 0.0 < desc.horizon_length <= 1000.0):
            raise ValueError(f"OcpDescription.horizon_length (T_f) must be in (0, 1000] s, got {desc.horizon_length!r}")
        if not (_is_real(desc.alpha) and 0.0 < desc.alpha <= 1e3):
            raise ValueError(f"OcpDescription.alpha must be in (0, 1e3] 1/s, got {desc.alpha!r}")
        object.__setattr__(desc, "horizon_length", float(desc.horizon_length))
        object.__setattr__(desc, "alpha", float(desc.alpha))
    if desc.first_step is not None:
        if desc.growing:
            raise ValueError("OcpDescription.first_step needs a fixed step (not the growing horizon)")
        if not (_is_real(desc.first_step) and 0.0 < desc.first_step <= desc.step):
            raise ValueError(f"OcpDescription.first_step (δ_0) must be None or in (0, step] = (0, {desc.step:g}] s, "
                             f"got {desc.first_step!r}")
        object.__setattr__(desc, "first_step", float(desc.first_step))
    if not (_is_real(desc.rho) and 0.0 <= desc.rho <= 1e6):
        raise ValueError(f"OcpDescription.rho must be in [0, 1e6], got {desc.rho!r}")
    object.__setattr__(desc, "rho", float(desc.rho))
    if not isinstance(desc.barrier, (bool, np.bool_)):
        raise ValueError(f"OcpDescription.barrier must be True or False, got {desc.barrier!r}")
    object.__setattr__(desc, "barrier", bool(desc.barrier))
    if not (isinstance(desc.constraint_formulation, str) and desc.constraint_formulation in CONSTRAINT_FORMULATIONS):
        raise ValueError(f"OcpDescription.constraint_formulation must be one of {CONSTRAINT_FORMULATIONS}, got "
                         f"{desc.constraint_formulation!r}")
    if not (_is_real(desc.h_relaxation) and 0.0 < desc.h_relaxation <= 1.0):
        raise ValueError(f"OcpDescription.h_relaxation must be in (0, 1], got {desc.h_relaxation!r}")
    object.__setattr__(desc, "h_relaxation", float(desc.h_relaxation))
    xpp = f"x, p_stage, p_global{ts}"
    if desc.tracking_error is not None:
        object.__setattr__(desc, "tracking_error", _expr(desc.tracking_error, "tracking_error", (1, 1),
                                                         ca.vertcat(x, ps, pg), xpp))
    if desc.safe_input is not None:
        object.__setattr__(desc, "safe_input", _expr(desc.safe_input, "safe_input", (nu, 1), pg, "p_global"))
    if desc.initial_input is not None:
        object.__setattr__(desc, "initial_input", _expr(desc.initial_input, "initial_input", (nu, 1),
                                                        ca.vertcat(ps, pg), f"p_stage, p_global{ts}"))
    if desc.derived_globals is not None:
        _check_derived_globals(desc)
    if not isinstance(desc.constraint_formulation, str) or desc.constraint_formulation not in CONSTRAINT_FORMULATIONS:
        raise ValueError(f"OcpDescription.constraint_formulation must be one of {CONSTRAINT_FORMULATIONS}, got "
                         f"{desc.constraint_formulation!r}")
    if desc.constraint_formulation == "fb" and desc.lyapunov is not None:
        raise ValueError("OcpDescription.lyapunov is not supported with constraint_formulation='fb' (the "
                         "contraction check compares inputs, the fb unknowns hold multipliers too); use 'barrier'")


def _check_derived_globals(desc) -> None:
    dg = desc.derived_globals
    if isinstance(dg, ca.DM) or _is_real(dg):
        dg = ca.SX(dg)
    if not isinstance(dg, ca.SX):
        raise ValueError(f"OcpDescription.derived_globals must be a casadi.SX column or None, got {type(dg).__name__}")
    nd, npg = dg.numel(), desc.n_pg
    if nd == 0:
        object.__setattr__(desc, "derived_globals", None)
        return
    if dg.size2() != 1 and dg.size1() != 1:
        raise ValueError(f"OcpDescription.derived_globals must be a column (n_d, 1), got shape {dg.shape}")
    if nd > npg:
        raise ValueError(f"OcpDescription.derived_globals has {nd} entries, more than p_global's n_pg = {npg}: "
                         "they are the last n_d entries of p_global")
    lead = desc.p_global[: npg - nd] if npg > nd else ca.SX(0, 1)
    object.__setattr__(desc, "derived_globals", _expr(
        dg, "derived_globals", (nd, 1), lead, f"the first n_pg − n_d = {npg - nd} entries of p_global"))


def check_lyapunov(desc) -> dict:
    """The normalised fields of ``desc.lyapunov`` (a LyapunovCheck), as keyword arguments of a new one.

    Raises
    ------
    ValueError
        Naming the invalid ``lyapunov.<field>``.
    """
    ly = desc.lyapunov
    z = _symbol(ly.z, "lyapunov.z", True)
    nz = z.numel()
    x, ps, pg, u = desc.x, desc.stage_symbols, desc.p_global, desc.u
    xz = ca.vertcat(x, z, ps, pg)
    if nz and len(ca.symvar(ca.vertcat(xz, u))) != xz.numel() + u.numel():
        raise ValueError("OcpDescription.lyapunov.z must be symbols distinct from x, u, p_stage, p_global")
    txt = "x, lyapunov.z, p_stage, p_global"
    V = _expr(ly.V, "lyapunov.V", (1, 1), xz, txt)
    ua = _expr(ly.u_aux, "lyapunov.u_aux", (desc.nu, 1), xz, txt)
    if nz and ly.z_dot is None:
        raise ValueError(f"OcpDescription.lyapunov.z_dot is required when the law has a state (nz = {nz})")
    zd = _expr(ly.z_dot, "lyapunov.z_dot", (nz, 1), xz, txt) if nz else ca.SX(0, 1)
    zi = (_expr(ly.z_init, "lyapunov.z_init", (nz, 1), ca.vertcat(x, ps, pg), "x, p_stage, p_global")
          if nz and ly.z_init is not None else ca.SX.zeros(nz, 1))
    vd = None if ly.V_dot is None else _expr(ly.V_dot, "lyapunov.V_dot", (1, 1), ca.vertcat(xz, u),
                                              "x, lyapunov.z, u, p_stage, p_global")
    return dict(V=V, u_aux=ua, z=z, z_dot=zd, z_init=zi, V_dot=vd)

