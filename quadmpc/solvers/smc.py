"""Fixed-time integral sliding-mode law ζ_aux (paper §3.2.4, SPEC §5).

With ``e1 = p − p_r``, ``e2 = v − v_r`` and ``sig^a(z) = |z|^a sign(z)``::

    u_nom = −k1 sig^{p1}(e1) − k1 sig^{q1}(e1) − k2 sig^{p2}(e2) − k2 sig^{q2}(e2)
    s     = e2 − c,   c = e2(0) + ∫_0^t u_nom/m dτ   (the integrator state)
    ζ_aux = m(a_r + g e3) + u_nom − m(γ1 sig^{b/c}(s) + γ2 sig^{n/m}(s))

so that ``ṡ = −γ1 sig^{b/c}(s) − γ2 sig^{n/m}(s)``. The paper's exponents
(b, c, n, m) = (3, 2, 4, 3) violate its own Theorem 1 (b < c and n > m, odd
integers), so the defaults are (3, 5, 5, 3). ``V = ½ sᵀs`` is the Lyapunov
function of the contraction check.
"""

from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np

from quadmpc.params import VehicleParams
from quadmpc.references import Reference


def _sig(z, a):
    return ca.sign(z) * ca.fabs(z) ** a


@dataclasses.dataclass(frozen=True)
class SmcSettings:
    """Gains of ζ_aux.

    Parameters
    ----------
    k1, k2 : float
        Position and velocity gains in N/m^p and N/(m/s)^p, default 4 and 4, > 0
        (``λ² + k2 λ + k1`` is then Hurwitz).
    p1 : float
        Position exponent, default 0.8, range (0, 1); ``q1 = 2 p1/(1 + p1)``.
    p2 : float
        Velocity exponent, default 1.2, range (1, 10); ``q2 = 2 p2/(1 + p2)``.
    gamma1, gamma2 : float
        Reaching-law gains in m/s², default 0.02 and 0.02, > 0.
    b, c : int
        Exponent b/c of the first reaching term, default 3/5; positive odd
        integers with b < c.
    n, m : int
        Exponent n/m of the second reaching term, default 5/3; positive odd
        integers with n > m.
    """

    k1: float = 4.0
    k2: float = 4.0
    p1: float = 0.8
    p2: float = 1.2
    gamma1: float = 0.02
    gamma2: float = 0.02
    b: int = 3
    c: int = 5
    n: int = 5
    m: int = 3

    def __post_init__(self):
        for name in ("k1", "k2", "gamma1", "gamma2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"SmcSettings.{name} must be a finite number > 0, got {v!r}")
        if not (0.0 < self.p1 < 1.0):
            raise ValueError(f"SmcSettings.p1 must be in (0, 1), got {self.p1!r}")
        if not (1.0 < self.p2 < 10.0):
            raise ValueError(f"SmcSettings.p2 must be in (1, 10), got {self.p2!r}")
        for name in ("b", "c", "n", "m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0 or v % 2 == 0:
                raise ValueError(f"SmcSettings.{name} must be a positive odd integer (Theorem 1), got {v!r}")
        if not self.b < self.c:
            raise ValueError(f"SmcSettings needs b < c (exponent b/c < 1), got b={self.b}, c={self.c}")
        if not self.n > self.m:
            raise ValueError(f"SmcSettings needs n > m (exponent n/m > 1), got n={self.n}, m={self.m}")

    @property
    def q1(self) -> float:
        return 2.0 * self.p1 / (1.0 + self.p1)

    @property
    def q2(self) -> float:
        return 2.0 * self.p2 / (1.0 + self.p2)


def smc_function(settings: SmcSettings, reference: Reference, params: VehicleParams) -> ca.Function:
    """``smc(x, t, c) -> (zeta, s, u_nom, a_r, e1)`` as a CasADi Function.

    Parameters (of the returned function)
    -------------------------------------
    x : (6,) state [p; v] in m, m/s.
    t : scalar time in s.
    c : (3,) integrator state e2(0) + ∫ u_nom/m dτ in m/s.

    Returns
    -------
    zeta : (3,) ζ_aux world force in N (not clipped).
    s : (3,) sliding variable in m/s.
    u_nom : (3,) nominal force in N.
    a_r : (3,) reference acceleration in m/s².
    e1 : (3,) position error in m.
    """
    x = ca.SX.sym("x", 6)
    t = ca.SX.sym("t")
    c = ca.SX.sym("c", 3)
    p_r, v_r, a_r, _ = reference.casadi(t)
    k = settings
    e1 = x[0:3] - p_r
    e2 = x[3:6] - v_r
    u_nom = -k.k1 * _sig(e1, k.p1) - k.k1 * _sig(e1, k.q1) - k.k2 * _sig(e2, k.p2) - k.k2 * _sig(e2, k.q2)
    s = e2 - c
    mass = params.mass
    g = ca.DM([0.0, 0.0, params.gravity])
    zeta = mass * (a_r + g) + u_nom - mass * (k.gamma1 * _sig(s, k.b / k.c) + k.gamma2 * _sig(s, k.n / k.m))
    return ca.Function("smc", [x, t, c], [zeta, s, u_nom, a_r, e1],
                       ["x", "t", "c"], ["zeta", "s", "u_nom", "a_r", "e1"])
