"""The paper's point-mass quadrotor OCP (paper §3) as one instance of the general engine.

State ``x = [p; v]`` (6), input ``u`` the world force (3, N). Runtime
parameters, so that a new trajectory, CSV, weights or mass compile nothing:

* per stage (9): the reference sample ``[p_r; v_r; a_r]`` at ``t + iδ``
  (m, m/s, m/s²), computed in Python by :func:`stage_parameters` from
  :meth:`quadmpc.quadrotor.references.Reference.evaluate`;
* global (24), layout :data:`GLOBAL_LAYOUT`: mass m (kg), the diagonal
  weights Q (6), R (3), P (6), an acceleration bias d (3, m/s²), a linear
  drag D (3, N·s/m, world axes) entering the prediction model
  ``v̇ = u/m − g e3 + d − D∘v/m`` (d: the offset-free estimate, or an
  external disturbance estimate; D: e.g. rotorpy's rotor drag,
  :func:`quadmpc.quadrotor.estimation.rotor_drag_coefficients`; both zero by default,
  which is the paper's model; the drag term is described only with
  ``quadrotor_description(..., drag=True)``, since a runtime parameter costs
  work even at zero), the weight
  w ∈ [0, 1] of d in ζ_aux and its V̇ (``aux_bias``, below; default 0), and
  1/m (``inv_mass``, a derived global: the engine recomputes it from m at
  every call, so changing the mass means writing m only).

The stage cost is ``½‖x − x_r‖²_Q + ½‖u − u_r‖²_R`` with ``u_r = m(a_r + g e3
− d) + D∘v_r`` (the force that follows the reference under the model; control
cost ``deviation``) or ``u_r = 0`` (``absolute``), the terminal cost
``½‖x_N − x_r,N‖²_P``. This module states none of these expressions: the
prediction model, u_r and both costs are the functions of
:mod:`quadmpc.quadrotor.ocp` (their one home, which :class:`~quadmpc.quadrotor.ocp.Ocp`'s
own CasADi pieces use with constants), called here on the runtime parameters;
the smoothing ρ and the log barrier of the force box are the engine's, set
from ``ocp.rho`` and ``ocp.barrier``. The auxiliary law
of the Lyapunov check is ζ_aux (:mod:`quadmpc.quadrotor.aux_law`) with its
integrator state ``c`` as the law's own state ``z``; its V̇ is written in the
summation order of the former kernel, so that the contraction check decides alike.
ζ_aux and V̇ use the prediction's drag and, with weight w, its bias: the law is
``m(a_r + g e3 − w d) + D∘v + u_nom − m(γ₁ sig^{b/c}(s) + γ₂ sig^{n/m}(s))`` and
``V̇ = sᵀ(u/m − g e3 + w d − D∘v/m − a_r − u_nom/m)`` (with w d = D = 0, ζ_aux of
:mod:`quadmpc.quadrotor.aux_law`, bit for bit). w = 1 for an external estimate (the
Kalman filter of :mod:`quadmpc.quadrotor.estimation`: the auxiliary law then answers the
same disturbance as the prediction); w = 0 for the one-step estimate of
``CgmresSettings.disturbance_gain`` (its behaviour before the drag was added).
"""

from __future__ import annotations

from types import MappingProxyType

import casadi as ca
import numpy as np

from quadmpc.engine.description import LyapunovCheck, OcpDescription
from quadmpc.quadrotor.aux_law import SmcSettings, aux_law
from quadmpc.quadrotor.ocp import Ocp, net_force, prediction_rate, reference_input, terminal_cost, tracking_cost
from quadmpc.quadrotor.references import Reference

#: Slices of the global parameter vector.
GLOBAL_LAYOUT = MappingProxyType({"mass": slice(0, 1), "Q": slice(1, 7), "R": slice(7, 10), "P": slice(10, 16),
                                  "bias": slice(16, 19), "drag": slice(19, 22), "aux_bias": slice(22, 23),
                                  "inv_mass": slice(23, 24)})
N_GLOBAL = 24
N_STAGE = 9


def quadrotor_description(ocp: Ocp, smc: SmcSettings | None = None, max_horizon: int | None = None,
                          name: str = "quadrotor", drag: bool = False) -> OcpDescription:
    """The engine description of ``ocp`` (its reference, weights and mass are runtime parameters).

    Parameters
    ----------
    ocp : Ocp
        Horizon, step, smoothing, bounds, barrier, discretisation and control-cost mode.
    smc : SmcSettings, optional
        Gains of ζ_aux (default :class:`SmcSettings`); the Lyapunov check is always described.
    max_horizon : int, optional
        N_max of the buffers (default ``ocp.horizon``).
    name : str
        Kernel name.
    drag : bool
        Describe the linear drag term (``D`` of the global parameters, a
        runtime value) in the model, ζ_aux and V̇. Default False: the paper's
        model without the term (the same expressions as before the drag was
        added, hence the same kernel and speed); the ``drag`` slots of the
        global parameters are then unused.
    """
    smc = smc if smc is not None else SmcSettings()
    g = ocp.params.gravity
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 3)
    ps = ca.SX.sym("ref", N_STAGE)
    pg = ca.SX.sym("pg", N_GLOBAL)
    m = pg[0]
    # 1/m, a derived global (the engine computes it from m at every call): the stage functions multiply by
    # it instead of dividing by m (~10 % of an update at N = 50-100).
    inv_m = pg[GLOBAL_LAYOUT["inv_mass"]][0]
    Q, R, P = pg[GLOBAL_LAYOUT["Q"]], pg[GLOBAL_LAYOUT["R"]], pg[GLOBAL_LAYOUT["P"]]
    d = pg[GLOBAL_LAYOUT["bias"]]
    D = pg[GLOBAL_LAYOUT["drag"]] if drag else None
    wd = pg[GLOBAL_LAYOUT["aux_bias"]][0] * d
    p_r, v_r, a_r = ps[0:3], ps[3:6], ps[6:9]
    # The model and cost of quadmpc.quadrotor.ocp (their one home) on the runtime parameters.
    # (u − D∘v)/m: with D = 0 the same bits as the drag-free u/m (3 multiplications and subtractions
    # per stage evaluation; a runtime parameter CasADi cannot drop, hence described only on request).
    force = net_force(u, x, D)
    f = prediction_rate(x, force, inv_m, g, bias=d)
    xr = ca.vertcat(p_r, v_r)
    feedforward = reference_input(m, a_r, g, bias=d, drag=D, v_r=v_r)
    if ocp.control_cost == "deviation":
        ur = feedforward
    else:
        ur = ca.SX.zeros(3, 1)
    L = tracking_cost(x, u, xr, ur, Q, R)
    phi = terminal_cost(x, xr, P)
    # ζ_aux (quadmpc.quadrotor.aux_law, the standalone controller's law) with c as the law's state.
    c = ca.SX.sym("c", 3)
    law = aux_law(smc, x, c, p_r, v_r, a_r, m, g, bias=wd, drag=D)
    zeta, s, u_nom, e1 = law.zeta, law.s, law.u_nom, law.e1
    # V̇ = sᵀ(u/m − g e3 + w d − D∘v/m − a_r − u_nom/m), affine in u, summed as the former kernel did
    # (w d and D last, exact zeros when unset).
    vdot = 0
    for j in range(3):
        base = -a_r[j] - u_nom[j] * inv_m - (g if j == 2 else 0.0) + wd[j]
        vdot = vdot + s[j] * (force[j] * inv_m + base)
    lyap = LyapunovCheck(V=0.5 * ca.dot(s, s), u_aux=zeta, z=c, z_dot=u_nom * inv_m, z_init=x[3:6] - v_r,
                         V_dot=vdot)
    return OcpDescription(
        name=name, x=x, u=u, p_stage=ps, p_global=pg, f=f, stage_cost=L, terminal_cost=phi,
        u_min=ocp.u_min, u_max=ocp.u_max, discretization=ocp.discretization, horizon=ocp.horizon,
        max_horizon=max_horizon, step=ocp.step, rho=ocp.rho, barrier=ocp.barrier, lyapunov=lyap,
        tracking_error=ca.sqrt(ca.dot(e1, e1)), safe_input=ca.vertcat(0.0, 0.0, m * g),
        first_step=None if ocp.uniform else ocp.first_step,
        initial_input=feedforward, derived_globals=ca.vertcat(1.0 / m),
    )


def global_parameters(ocp: Ocp, bias=None, drag=None, aux_bias: float = 0.0) -> np.ndarray:
    """The global parameter vector (24,) of ``ocp``: mass, Q, R, P, acceleration bias d (3, m/s², default 0),
    linear drag D (3, N·s/m, default 0), the weight w of d in ζ_aux and V̇ (default 0) and 1/mass (1/kg,
    derived: the engine recomputes it from the mass)."""
    pg = np.zeros(N_GLOBAL)
    pg[0] = ocp.params.mass
    pg[GLOBAL_LAYOUT["inv_mass"]] = 1.0 / ocp.params.mass
    pg[GLOBAL_LAYOUT["Q"]] = ocp.Q
    pg[GLOBAL_LAYOUT["R"]] = ocp.R
    pg[GLOBAL_LAYOUT["P"]] = ocp.P
    if bias is not None:
        pg[GLOBAL_LAYOUT["bias"]] = bias
    if drag is not None:
        pg[GLOBAL_LAYOUT["drag"]] = drag
    pg[GLOBAL_LAYOUT["aux_bias"]] = aux_bias
    return pg


def stage_parameters(reference: Reference, t: float, N: int, delta: float, out: np.ndarray | None = None,
                     first_step: float | None = None) -> np.ndarray:
    """Reference samples ``[p_r; v_r; a_r]`` at the stage times, shape (N+1, 9) (m, m/s, m/s²).

    Stage i starts at ``t + iδ``, or at ``t``, ``t + δ_0``, ``t + δ_0 + δ``, …
    with a first interval ``first_step`` = δ_0. ``out`` (at least (N+1, 9))
    is filled in place when given.
    """
    if first_step is None or first_step == delta:
        times = np.array([t + i * delta for i in range(N + 1)])
    else:
        times = np.array([t] + [t + (first_step + (i - 1) * delta) for i in range(1, N + 1)])
    smp = reference.evaluate(times)
    res = np.empty((N + 1, N_STAGE)) if out is None else out[: N + 1]
    res[:, 0:3] = smp.p
    res[:, 3:6] = smp.v
    res[:, 6:9] = smp.a
    return res
