"""ζ_aux flown alone as a controller (paper §3.2.4: it must stabilise the tracking).

The law itself (its gains :class:`~quadmpc.quadrotor.aux_law.SmcSettings` and
its one CasADi definition :func:`~quadmpc.quadrotor.aux_law.aux_law`) lives in
:mod:`quadmpc.quadrotor.aux_law`; here it is evaluated with the vehicle's mass
and the reference's closed form, compiled, and stepped with its integrator state.
"""

from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np

from quadmpc.engine import native
from quadmpc.engine.codegen import KernelSpec
from quadmpc.engine.validation import InstanceOf, Real, Text, Vector, check_fields
from quadmpc.quadrotor.aux_law import SmcSettings, aux_law
from quadmpc.quadrotor.controller import FALLBACK_NONE, FALLBACK_NONFINITE, Controller, validate_reset
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.references import Lissajous, Reference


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
    law = aux_law(settings, x, c, p_r, v_r, a_r, params.mass, params.gravity)
    zeta, s, u_nom, e1 = law.zeta, law.s, law.u_nom, law.e1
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
        check_fields(
            self,
            gains=InstanceOf(SmcSettings),
            reference=InstanceOf(Reference),
            params=InstanceOf(VehicleParams),
            dt=Real(lo=0.0, hi=10.0, lo_open=True, unit="s"),
            u_min=Vector(Real(unit="N"), 3),
            u_max=Vector(Real(unit="N"), 3),
            name=Text(),
        )
        if any(lo >= hi for lo, hi in zip(self.u_min, self.u_max)):
            raise ValueError(f"SmcControllerSettings needs u_min < u_max, got {self.u_min}, {self.u_max}")
        if not self.u_min[2] < self.params.hover_force < self.u_max[2]:
            raise ValueError(f"the hover force {self.params.hover_force:.4g} N must lie inside [u_min_z, u_max_z]")


def smc_kernel_spec(settings: SmcControllerSettings) -> KernelSpec:
    """Native kernel of ζ_aux alone."""
    return KernelSpec(name="smc", functions=(smc_function(settings.gains, settings.reference, settings.params),))


class SmcController(Controller):
    """ζ_aux as a controller in its own right (paper §3.2.4: it must stabilise the tracking).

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
        st = self.settings
        return {"controller": self.name, "dt": self.dt, "gains": dataclasses.asdict(st.gains),
                "u_min": [float(v) for v in st.u_min], "u_max": [float(v) for v in st.u_max],
                "mass": float(st.params.mass)}

    def reset(self, t0: float, x0) -> None:
        """Prepare a run at ``t0`` (s) from ``x0`` (6,): the sliding-surface offset with s(t0) = 0."""
        t0, x0 = validate_reset(t0, x0)
        self._records.clear()
        self._c[:] = x0[3:6] - self.settings.reference.evaluate(t0).v  # s(0) = 0
        self._ready = True

    def step(self, t: float, x) -> np.ndarray:
        if not self._ready:
            raise RuntimeError("call reset(t0, x0) before step()")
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
