"""Controller settings derived from the vehicle: weights, ζ_aux gains, force box and force lag.

Why scaling by mass makes one preset mean one behaviour. The prediction model
is ``v̇ = u/m − g e3 + d − D∘v/m``: in the commanded *acceleration*
``a = u/m`` it does not depend on the mass. The OCP's cost (paper P1) on
``u`` then reads ``½ R m² ‖a − a_r‖² + ½ ρ m² ‖Δa‖² + ε B(m a)``, and
``B(m a) = B_a(a) + const`` for a box that scales with ``m`` (the log
barrier is invariant), so with

    R = R_ref (m_ref/m)²,   ρ = ρ_ref (m_ref/m)²,   box = box_ref · m g/(m_ref g_ref),
    ε, Q, P unchanged

the OCP in ``a`` is exactly the reference vehicle's (m_ref = 1.12 kg, the
paper's): the same accelerations, the same closed loop on a point mass. Q
alone scaled by ``(m/m_ref)²`` would be the same up to ε, which stays absolute:
the barrier then dominates (the reason a Q-only scaling flew worse). ζ_aux's
nominal force ``u_nom = −k1 sig(e1) − … − k2 sig(e2) …`` is in newtons; its
reaching law is already multiplied by ``m``, so ``k1, k2 ∝ m`` make the law
the same acceleration law on every vehicle (the paper's k1 = k2 = 4 N/m on
a 27 g vehicle are ~41 × too stiff).

What mass scaling cannot carry is the attitude loop: the force follows the
command through the vehicle's attitude loop and motors. rotorpy's ``cmd_ctatt``
law ``M = I (−kp e_R − kd ω)`` with first-order motors ``τ_m`` gives, per tilt
axis, ``θ/θ_d = kp / (τ_m s³ + s² + kd s + kp)``. The horizontal force
``≈ m g θ`` follows the command with the slowest real pole of that loop:
:func:`force_lag` is its time constant (0.0557 s for rotorpy's hummingbird
gains kp = 544, kd = 46.64, τ_m = 5 ms, where the hand-tuned constant was
0.05 s; 0.173 s for the crazyflie's kp = 310, kd = 57, τ_m = 72 ms). It is
the filter's lag (``EstimatorSettings.lag``), which is what lets the NMPC fly
a slow attitude loop without a lag state in its prediction: with a fixed
0.05 s the crazyflie limit-cycles at 95 mm, with its own 0.173 s it tracks
within 1 mm (benchmarks/bench_vehicles.py). ζ_aux's gains also follow the
attitude loop's time scale (:func:`smc_gains`; the one fitted rule here).

Every function takes a :class:`~quadmpc.quadrotor.vehicle.Vehicle` or any small
:class:`VehicleLike` (mass, gravity, inertia, thrust_max, drag, motor_time_constant,
kp_att, kd_att); :func:`rotorpy_terms` builds one from quadmpc's rotorpy vehicle.
The force box is :func:`quadmpc.quadrotor.vehicle.force_box` (the paper's box in
units of the hover force); :func:`quadmpc.quadrotor.presets.preset_config` and
:class:`~quadmpc.quadrotor.controllers.ControllerConfig` apply these functions
to the model vehicle.
"""

from __future__ import annotations

import dataclasses
import math
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Optional, Protocol

import numpy as np

from quadmpc.engine.validation import OrNone, Real, Spec, Vector, check_fields
from quadmpc.quadrotor.aux_law import SmcSettings
from quadmpc.quadrotor.params import PAPER_R, PAPER_U_MAX, PAPER_U_MIN, VehicleParams
from quadmpc.quadrotor.vehicle import REFERENCE_GRAVITY, REFERENCE_MASS, force_box

__all__ = [
    "REFERENCE_MASS", "REFERENCE_BOX", "PRESET_SMC", "VehicleLike", "VehicleTerms", "attitude_poles",
    "attitude_ratio", "derived_weights", "force_lag", "mass_ratio", "rotorpy_terms", "smc_gains",
]

#: The paper's force box (N) on the reference vehicle (REFERENCE_MASS, REFERENCE_GRAVITY): its hover force is
#: 10.9872 N, so the box is ±0.728 m g sideways (a tilt limit of 36.1° at hover thrust) and 0.182 to 2.002 m g
#: along z; :func:`quadmpc.quadrotor.vehicle.force_box` scales it to every vehicle.
REFERENCE_BOX: tuple[tuple[float, float, float], tuple[float, float, float]] = (PAPER_U_MIN, PAPER_U_MAX)
#: ζ_aux gains of the preset on the reference vehicle (N/m^p, N/(m/s)^p).
PRESET_SMC = SmcSettings(k1=6.0, k2=7.0)
#: Attitude gain kp_att (1/s²) of the vehicle ζ_aux's gains were tuned on (rotorpy's hummingbird law,
#: the paper vehicle's on rotorpy): its tilt loop's natural frequency is sqrt(544) = 23.3 rad/s.
REFERENCE_KP_ATT = 544.0


class VehicleLike(Protocol):
    """What the derivations read of a vehicle (SI units)."""

    mass: float                     # kg
    gravity: float                  # m/s²
    inertia: Any                    # (3,) principal or (3, 3), kg·m² (read by no derivation yet)
    thrust_max: Optional[float]     # N, None = unlimited
    drag: Any                       # (3,) linear drag D, N·s/m
    motor_time_constant: float      # s, 0 = instant
    kp_att: Optional[float]         # 1/s², None = no attitude-loop model (quadmpc's own plants)
    kd_att: Optional[float]         # 1/s


def _pos(unit: str, hi: float = 1e6) -> Real:
    return Real(lo=0.0, hi=hi, lo_open=True, unit=unit)


@dataclasses.dataclass(frozen=True)
class VehicleTerms:
    """The numbers of a vehicle the derivations need (a plain :class:`VehicleLike`).

    Parameters
    ----------
    mass : float
        kg, in (0, 1e4]. Default 1.12 (the paper's).
    gravity : float
        m/s², in (0, 100]. Default 9.81.
    inertia : tuple of 3 float
        Principal inertia, kg·m², each in (0, 1e4]. Default the paper's.
    thrust_max : float or None
        Largest collective thrust, N, in (0, 1e6], or None (no limit, the default: quadmpc's own plants).
    drag : tuple of 3 float
        Linear drag D, N·s/m, each in [0, 100]. Default 0.
    motor_time_constant : float
        s, in [0, 1]. Default 0.
    kp_att, kd_att : float or None
        Attitude-loop gains ``M = I (−kp e_R − kd ω)``, 1/s² in (0, 1e6] and 1/s in (0, 1e4]; None
        (default) = no attitude loop known.

    Raises
    ------
    ValueError
        A field outside its range (the message names it), or only one of kp_att, kd_att given.
    """

    mass: float = REFERENCE_MASS
    gravity: float = REFERENCE_GRAVITY
    inertia: tuple = (0.01, 0.0082, 0.0148)
    thrust_max: Optional[float] = None
    drag: tuple = (0.0, 0.0, 0.0)
    motor_time_constant: float = 0.0
    kp_att: Optional[float] = None
    kd_att: Optional[float] = None

    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "mass": VehicleParams.FIELD_SPECS["mass"],
        "gravity": VehicleParams.FIELD_SPECS["gravity"],
        "inertia": VehicleParams.FIELD_SPECS["inertia"],
        "thrust_max": OrNone(_pos("N")),
        "drag": Vector(Real(lo=0.0, hi=100.0, unit="N·s/m"), 3),
        "motor_time_constant": Real(lo=0.0, hi=1.0, unit="s"),
        "kp_att": OrNone(_pos("1/s²")),
        "kd_att": OrNone(_pos("1/s", 1e4)),
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        if (self.kp_att is None) != (self.kd_att is None):
            raise ValueError("VehicleTerms.kp_att and kd_att must be given together (or both None)")


def rotorpy_terms(params: VehicleParams, vehicle: Any, drag: Any = (0.0, 0.0, 0.0)) -> VehicleTerms:
    """The :class:`VehicleTerms` of a rotorpy vehicle.

    Parameters
    ----------
    params : VehicleParams
        Mass (kg), gravity (m/s²), principal inertia (kg·m²).
    vehicle : quadmpc.quadrotor.rotorpy.vehicle.RotorpyVehicle
        Read for ``max_thrust`` (N), ``tau_m`` (s), ``kp_att``, ``kd_att``.
    drag : (3,) linear drag D, N·s/m (e.g. :func:`quadmpc.quadrotor.estimation.rotor_drag_coefficients`).
    """
    return VehicleTerms(mass=params.mass, gravity=params.gravity, inertia=tuple(params.inertia),
                        thrust_max=float(vehicle.max_thrust), drag=tuple(float(d) for d in drag),
                        motor_time_constant=float(vehicle.tau_m), kp_att=float(vehicle.kp_att),
                        kd_att=float(vehicle.kd_att))


def mass_ratio(vehicle: VehicleLike) -> float:
    """``m / m_ref`` (dimensionless), the factor every force-valued setting scales with."""
    return float(vehicle.mass) / REFERENCE_MASS


def derived_weights(vehicle: VehicleLike, R: tuple = PAPER_R, rho: float = 1.0) -> dict:
    """The input weights that make a reference vehicle's OCP the same OCP in accelerations (module docstring).

    Parameters
    ----------
    vehicle : VehicleLike
        Read for ``mass`` (kg).
    R : tuple of 3 float
        Input weights on the reference vehicle, 1/(N² s). Default the paper's (1, 1, 1).
    rho : float
        Smoothing weight ρ on the reference vehicle, 1/(N² s). Default 1 (the paper's and the preset's).

    Returns
    -------
    dict
        ``R`` (tuple of 3) and ``rho`` scaled by ``(m_ref/m)²``; Q, P and the barrier's ε need no scaling
        (they are not in newtons, or invariant) and are not returned. The reference vehicle gets ``R`` and
        ``rho`` back unchanged, bit for bit.
    """
    k = mass_ratio(vehicle)
    if k == 1.0:
        return {"R": tuple(float(r) for r in R), "rho": float(rho)}
    return {"R": tuple(float(r) / (k * k) for r in R), "rho": float(rho) / (k * k)}


def attitude_ratio(vehicle: VehicleLike) -> float:
    """``sqrt(kp_att / kp_ref)``: the tilt loop's natural frequency relative to the reference vehicle's (1 without gains)."""
    kp = getattr(vehicle, "kp_att", None)
    return 1.0 if kp is None else math.sqrt(float(kp) / REFERENCE_KP_ATT)


def smc_gains(vehicle: VehicleLike, base: SmcSettings = PRESET_SMC) -> SmcSettings:
    """ζ_aux's gains for a vehicle: ``base``'s k1, k2 in the vehicle's mass and attitude time scale.

    ``k1 = k1_ref (m/m_ref) r``, ``k2 = k2_ref (m/m_ref)`` with ``r`` = :func:`attitude_ratio`. The mass
    factor makes the law the same acceleration law (exact, what the 0.5 kg and 30 g vehicles need
    first). The factor ``r`` softens the position gain only on a vehicle whose tilt loop is slower,
    so that the law's position loop ``λ² + (k2/m) λ + k1/m`` is better damped (ζ ∝ r^(−½)) against the
    longer force lag. That exponent is a fit, not a derivation (on the crazyflie and on a 5 kg and a
    2 kg scaled vehicle, benchmarks/bench_vehicles.py): the full time scaling (r² and r) made the law
    the weaker one on the crazyflie and the 2 kg vehicle, mass alone left the 5 kg vehicle's
    ``improved`` 6 × worse than ``cgmres``. The other fields are ``base``'s.

    Parameters
    ----------
    vehicle : VehicleLike
        Read for ``mass`` (kg) and ``kp_att`` (1/s², or None: r = 1).
    base : SmcSettings
        Gains on the reference vehicle; default the preset's (k1 = 6, k2 = 7). ``SmcSettings()`` (the
        paper's k1 = k2 = 4) for the paper's standalone law.
    """
    k, r = mass_ratio(vehicle), attitude_ratio(vehicle)
    if k == 1.0 and r == 1.0:
        return base
    return dataclasses.replace(base, k1=base.k1 * k * r, k2=base.k2 * k)


def attitude_poles(kp_att: float, kd_att: float, motor_time_constant: float) -> np.ndarray:
    """Poles (1/s, complex) of one tilt axis under ``M = I (−kp e_R − kd ω)`` and first-order motors.

    ``θ/θ_d = kp / (τ_m s³ + s² + kd s + kp)``, or ``kp / (s² + kd s + kp)`` for ``τ_m = 0``.
    """
    if motor_time_constant > 0.0:
        return np.roots([motor_time_constant, 1.0, kd_att, kp_att])
    return np.roots([1.0, kd_att, kp_att])


def force_lag(vehicle: VehicleLike) -> float:
    """Time constant (s) of the applied horizontal force's response to the command.

    The time constant of the tilt loop's slowest *real* pole (:func:`attitude_poles`): the loop's
    dominant first-order response; a complex pair is the faster loop's ringing, which a first-order
    model cannot carry. A loop without a real pole (``τ_m = 0`` and underdamped) gives its mean
    delay ``kd/kp``. Without attitude gains (``kp_att`` None: quadmpc's own plants) the motor time
    constant alone.

    Returns
    -------
    float
        s; 0.0557 for rotorpy's hummingbird gains (τ_m 5 ms), 0.173 for the crazyflie's.

    Raises
    ------
    ValueError
        An unstable attitude loop (a pole with a non-negative real part).
    """
    tau_m = float(getattr(vehicle, "motor_time_constant", 0.0) or 0.0)
    if getattr(vehicle, "kp_att", None) is None:
        return tau_m
    kp, kd = float(vehicle.kp_att), float(vehicle.kd_att)
    poles = attitude_poles(kp, kd, tau_m)
    if not np.all(poles.real < 0.0):
        raise ValueError(f"the attitude loop (kp_att {kp:g} 1/s², kd_att {kd:g} 1/s, motor_time_constant "
                         f"{tau_m:g} s) is not stable: it needs kd_att > motor_time_constant × kp_att")
    real = poles.real[np.abs(poles.imag) <= 1e-9 * np.abs(poles)]
    if real.size == 0:
        return kd / kp
    return 1.0 / float(np.min(np.abs(real)))
