"""The fixed-time integral sliding-mode law ζ_aux (paper §3.2.4): its gains and its one CasADi definition.

With ``e1 = p − p_r``, ``e2 = v − v_r`` and ``sig^a(z) = |z|^a sign(z)``::

    u_nom = −k1 sig^{p1}(e1) − k1 sig^{q1}(e1) − k2 sig^{p2}(e2) − k2 sig^{q2}(e2)
    s     = e2 − c,   c = e2(0) + ∫_0^t u_nom/m dτ   (the integrator state)
    ζ_aux = m(a_r + g e3) + u_nom − m(γ1 sig^{b/c}(s) + γ2 sig^{n/m}(s))

so that ``ṡ = −γ1 sig^{b/c}(s) − γ2 sig^{n/m}(s)``. The paper's exponents
(b, c, n, m) = (3, 2, 4, 3) violate its own Theorem 1 (b < c and n > m, odd
integers), so the defaults are (3, 5, 5, 3). ``V = ½ sᵀs`` is the Lyapunov
function of the contraction check.

This module is the single home of the law: :func:`aux_law` builds it, and
both the standalone controller (:func:`quadmpc.quadrotor.solvers.smc.smc_function`,
numeric mass and reference) and the engine description's auxiliary law
(:func:`quadmpc.quadrotor.description.quadrotor_description`, runtime mass,
reference samples, bias and drag) call it. It sits below both, so that the
description does not import the solver package (which imports the description).
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType
from typing import ClassVar, Mapping

from quadmpc.engine.validation import Int, Real, Spec, check_fields

__all__ = ["AuxLaw", "SmcSettings", "aux_law", "sig"]


def sig(z, a):
    """``sig^a(z) = sign(z) |z|^a`` element-wise (CasADi), the law's signed power."""
    # CasADi loads where the law is built: SmcSettings alone is checked by commands before any work.
    import casadi as ca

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
        Reaching-law gains of ṡ = −γ1 sig^{b/c}(s) − γ2 sig^{n/m}(s), in
        (m/s)^(1−a)/s for the exponent a of their term; default 0.02 and 0.02, > 0.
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

    # One declaration of each field's type and range (quadmpc.engine.validation): numpy numbers are numbers,
    # bools and strings are not, NaN and infinities never valid.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "k1": Real(lo=0.0, lo_open=True),
        "k2": Real(lo=0.0, lo_open=True),
        "p1": Real(lo=0.0, hi=1.0, lo_open=True, hi_open=True),
        "p2": Real(lo=1.0, hi=10.0, lo_open=True, hi_open=True),
        "gamma1": Real(lo=0.0, lo_open=True),
        "gamma2": Real(lo=0.0, lo_open=True),
        "b": Int(lo=1),
        "c": Int(lo=1),
        "n": Int(lo=1),
        "m": Int(lo=1),
    })

    def __post_init__(self):
        check_fields(self, **self.FIELD_SPECS)
        for name in ("b", "c", "n", "m"):
            if getattr(self, name) % 2 == 0:
                raise ValueError(f"SmcSettings.{name} must be a positive odd integer (Theorem 1), "
                                 f"got {getattr(self, name)!r}")
        if not self.b < self.c:
            raise ValueError(f"SmcSettings needs b < c (exponent b/c < 1), got b={self.b}, c={self.c}")
        if not self.n > self.m:
            raise ValueError(f"SmcSettings needs n > m (exponent n/m > 1), got n={self.n}, m={self.m}")

    @property
    def q1(self) -> float:
        """Second position exponent 2 p1/(1 + p1)."""
        return 2.0 * self.p1 / (1.0 + self.p1)

    @property
    def q2(self) -> float:
        """Second velocity exponent 2 p2/(1 + p2)."""
        return 2.0 * self.p2 / (1.0 + self.p2)


@dataclasses.dataclass(frozen=True, eq=False)
class AuxLaw:
    """The pieces of ζ_aux (CasADi expressions, each (3, 1)).

    Attributes
    ----------
    zeta : the law's world force in N (not clipped).
    s : sliding variable e2 − c in m/s.
    u_nom : nominal force in N.
    e1 : position error p − p_r in m.
    e2 : velocity error v − v_r in m/s.
    """

    zeta: object
    s: object
    u_nom: object
    e1: object
    e2: object


def aux_law(gains: SmcSettings, x, c, p_r, v_r, a_r, mass, gravity: float, bias=None, drag=None) -> AuxLaw:
    """ζ_aux at the state ``x`` with the integrator state ``c`` (CasADi, symbolic or numeric).

    Parameters
    ----------
    gains : SmcSettings
        The law's gains.
    x : (6, 1) state [p; v] in m, m/s.
    c : (3, 1) integrator state e2(0) + ∫ u_nom/m dτ in m/s.
    p_r, v_r, a_r : (3, 1) reference position, velocity, acceleration (m, m/s, m/s²).
    mass : float or SX scalar
        Vehicle mass m in kg.
    gravity : float
        g in m/s².
    bias : (3, 1) or None
        Acceleration bias w d in m/s² that the equivalent force answers
        (``m(a_r + g e3) − m w d``); None: no term (the paper's law).
    drag : (3, 1) or None
        Linear drag D in N·s/m (``+ D∘v`` in the equivalent force); None: no term.

    Returns
    -------
    AuxLaw
        ``zeta = m(a_r + g e3) [− m w d] [+ D∘v] + u_nom − m(γ1 sig^{b/c}(s) + γ2 sig^{n/m}(s))``
        and its pieces. The terms are summed in this order whatever is given,
        so that the law without bias and drag has the same bits everywhere.
    """
    import casadi as ca

    k = gains
    e1 = x[0:3] - p_r
    e2 = x[3:6] - v_r
    u_nom = -k.k1 * sig(e1, k.p1) - k.k1 * sig(e1, k.q1) - k.k2 * sig(e2, k.p2) - k.k2 * sig(e2, k.q2)
    s = e2 - c
    equivalent = mass * (a_r + ca.DM([0.0, 0.0, gravity]))
    if bias is not None:
        equivalent = equivalent - mass * bias
    if drag is not None:
        equivalent = equivalent + drag * x[3:6]
    zeta = equivalent + u_nom - mass * (k.gamma1 * sig(s, k.b / k.c) + k.gamma2 * sig(s, k.n / k.m))
    return AuxLaw(zeta=zeta, s=s, u_nom=u_nom, e1=e1, e2=e2)
