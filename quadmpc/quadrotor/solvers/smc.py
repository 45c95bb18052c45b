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

from quadmpc.engine import native
from quadmpc.engine.codegen import KernelSpec
from quadmpc.quadrotor.controller import FALLBACK_NONE, FALLBACK_NONFINITE, Controller, validate_state
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.references import Lissajous, Reference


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

    def __post_init__(self):
        for name in ("k1", "k2", "gamma1", "gamma2"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"SmcSettings.{name} must be a finite number > 0, got {v!r}")
        if isinstance(self.p1, bool) or not (isinstance(self.p1, (int, float)) and 0.0 < self.p1 < 1.0):
            raise ValueError(f"SmcSettings.p1 must be in (0, 1), got {self.p1!r}")
        if isinstance(self.p2, bool) or not (isinstance(self.p2, (int, float)) and 1.0 < self.p2 < 10.0):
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


@dataclasses.dataclass(frozen=True)
class SmcControllerSettings:
    """ζ_aux flown alone.

    Parameters
    ----------
    gains : SmcSettings
        The law's gains.
    reference : Reference
        Trajectory to track (default the paper's lissajous).
    params : VehicleParams
        Vehicle of the model.
    dt : float
        Control period in s, default 0.1, range (0, 10].
    u_min, u_max : tuple of 3 float
        Box of the applied force in N, default (−8, −8, 2) and (8, 8, 22).
    name : str
        Registry name, default ``"smc"``.
    """

    gains: SmcSettings = dataclasses.field(default_factory=SmcSettings)
    reference: Reference = dataclasses.field(default_factory=Lissajous)
    params: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    dt: float = 0.1
    u_min: tuple = (-8.0, -8.0, 2.0)
    u_max: tuple = (8.0, 8.0, 22.0)
    name: str = "smc"

    def __post_init__(self):
        if not isinstance(self.gains, SmcSettings):
            raise ValueError("SmcControllerSettings.gains must be an SmcSettings")
        if not isinstance(self.reference, Reference):
            raise ValueError("SmcControllerSettings.reference must be a Reference")
        if not isinstance(self.params, VehicleParams):
            raise ValueError("SmcControllerSettings.params must be a VehicleParams")
        if isinstance(self.dt, bool) or not (
            isinstance(self.dt, (int, float)) and math.isfinite(self.dt) and 0 < self.dt <= 10
        ):
            raise ValueError(f"SmcControllerSettings.dt must be in (0, 10] s, got {self.dt!r}")
        lo = np.asarray(self.u_min, dtype=float)
        hi = np.asarray(self.u_max, dtype=float)
        if lo.shape != (3,) or hi.shape != (3,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError("SmcControllerSettings.u_min and u_max must be finite 3-vectors (N)")
        if np.any(lo >= hi):
            raise ValueError(f"SmcControllerSettings needs u_min < u_max, got {self.u_min}, {self.u_max}")
        if not lo[2] < self.params.hover_force < hi[2]:
            raise ValueError(f"the hover force {self.params.hover_force:.4g} N must lie inside [u_min_z, u_max_z]")
        object.__setattr__(self, "u_min", tuple(float(v) for v in lo))
        object.__setattr__(self, "u_max", tuple(float(v) for v in hi))


def smc_kernel_spec(settings: SmcControllerSettings) -> KernelSpec:
    """Native kernel of ζ_aux alone."""
    return KernelSpec(name="smc", functions=(smc_function(settings.gains, settings.reference, settings.params),))


class SmcController(Controller):
    """ζ_aux as a controller in its own right (SPEC §5: it must stabilise the tracking).

    The integrator state ``c`` advances by ``u_nom/m · Δt`` at each update.
    """

    def __init__(self, settings: SmcControllerSettings | None = None, build_dir=None, library=None):
        super().__init__()
        self.settings = settings if settings is not None else SmcControllerSettings()
        self.name = self.settings.name
        lib = library if library is not None else native.build(smc_kernel_spec(self.settings), build_dir=build_dir)
        self._smc = lib.function("smc")
        st = self.settings
        self._configure(st.dt, st.u_min, st.u_max, st.params.hover_force)
        self._c = np.zeros(3)
        self._ready = False

    def describe(self) -> dict:
        return {"controller": self.name, "dt": self.dt, "gains": dataclasses.asdict(self.settings.gains)}

    def reset(self, x0, t0: float = 0.0) -> None:
        x0 = validate_state(x0)
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be finite, got {t0!r}")
        self._records.clear()
        self._c[:] = x0[3:6] - self.settings.reference.evaluate(t0).v  # s(0) = 0
        self._ready = True

    def step(self, t: float, x) -> np.ndarray:
        if not self._ready:
            raise RuntimeError("call reset(x0, t0) before step()")
        t_start = time.perf_counter_ns()
        x = np.asarray(x, dtype=float)
        fallback = FALLBACK_NONE
        if math.isfinite(t) and x.shape == (6,) and np.all(np.isfinite(x)):
            zeta, _, u_nom, _, _ = self._smc(x, t, self._c)
            u = np.clip(zeta, self._u_min, self._u_max)
            if np.all(np.isfinite(u)):
                self._c += u_nom / self.settings.params.mass * self.dt
            else:
                u, fallback = self._hover.copy(), FALLBACK_NONFINITE
        else:
            u, fallback = self._hover.copy(), FALLBACK_NONFINITE
        ns = time.perf_counter_ns() - t_start
        self._records.append(t, math.nan, 0, fallback, 0, ns, ns)
        return u
