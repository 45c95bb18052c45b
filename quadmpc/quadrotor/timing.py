"""Update rates, periods and the plants' inner step: the timing rules, with nothing numerical imported.

A command's settings (:class:`~quadmpc.experiments.scenario.Scenario`) check
an update rate and period against the shooting interval δ and the plant's
inner step before anything is built, so that a refused ``--rate`` or ``--dt``
loads no CasADi or scipy; the controllers' configuration
(:class:`~quadmpc.quadrotor.controllers.ControllerConfig`) and the plants
(:mod:`quadmpc.quadrotor.plants`) apply the same rules from here.
"""

from __future__ import annotations

import math
import numbers
from types import MappingProxyType
from typing import Mapping

__all__ = ["MAX_INNER_STEPS", "PLANT_INNER_DT", "RATE_RTOL", "check_rate", "inner_steps", "update_period"]

#: Inner (integration) step of each plant by name, s: the attitude loop and the integrator run at 1 kHz.
PLANT_INNER_DT: Mapping[str, float] = MappingProxyType({"rigid": 1e-3, "pointmass": 1e-3, "rotorpy": 1e-3})

#: Largest number of inner steps per outer period (the kernel loops over
#: them; the bound only keeps buffers and compile inputs reasonable).
MAX_INNER_STEPS = 100_000

#: Relative tolerance of the rate checks (1/rate against δ and the inner step).
RATE_RTOL = 1e-9


def update_period(rate, shooting_interval: float) -> float:
    """Update period Δt = 1/rate (s) of an update rate in Hz, validated against δ.

    Parameters
    ----------
    rate : float
        Update rate, Hz; finite, > 0, with 1/rate ≤ ``shooting_interval``
        (relative tolerance :data:`RATE_RTOL`).
    shooting_interval : float
        δ, s.

    Raises
    ------
    ValueError
        Naming ``rate`` and its valid range.
    """
    valid = (f"a finite number of Hz >= 1/δ = {1.0 / shooting_interval:g} Hz (not slower than the shooting "
             f"interval δ = {shooting_interval:g} s)")
    if isinstance(rate, bool) or not isinstance(rate, numbers.Real):
        raise ValueError(f"rate must be {valid}, got {rate!r}")
    r = float(rate)
    if not (math.isfinite(r) and r > 0.0) or 1.0 / r > shooting_interval * (1.0 + RATE_RTOL):
        raise ValueError(f"rate must be {valid}, got {rate!r}")
    return 1.0 / r


def check_rate(rate, inner_dt: float) -> int:
    """Inner steps per update, ``1/(rate·inner_dt)``: ValueError unless a whole number ≥ 1.

    Parameters
    ----------
    rate : float
        Update rate, Hz (> 0).
    inner_dt : float
        Inner-loop step of the plant, s (> 0).

    Returns
    -------
    int
        Inner steps per update (the controller is called every that many inner steps).

    Raises
    ------
    ValueError
        Naming ``rate`` when it does not divide the inner-loop rate 1/inner_dt
        into a whole number of steps (or is faster than it).
    """
    inner_rate = 1.0 / float(inner_dt)
    ratio = inner_rate / float(rate)
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > RATE_RTOL * max(1.0, ratio):
        raise ValueError(
            f"rate ({float(rate):g} Hz) must divide the inner-loop rate ({inner_rate:g} Hz) into a whole number "
            f"of inner steps and be at most that rate; got inner rate / rate = {ratio:g}"
        )
    return n


def inner_steps(outer_dt: float, inner_dt: float, owner: str) -> int:
    """Number of inner steps per outer period; ValueError unless it is a whole number in [1, MAX_INNER_STEPS].

    Parameters
    ----------
    outer_dt, inner_dt : float
        Outer period and inner step, s (each already checked to be > 0).
    owner : str
        Class name for the message (``"RigidBodyPlant"``).
    """
    ratio = outer_dt / inner_dt
    n = int(round(ratio))
    if inner_dt > outer_dt:
        raise ValueError(f"{owner}.inner_dt must be in (0, outer_dt] = (0, {outer_dt:g}] s, got {inner_dt!r}")
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"{owner}.inner_dt ({inner_dt!r} s) must divide outer_dt ({outer_dt!r} s) into an "
            f"integer number of steps, got outer_dt/inner_dt = {ratio!r}"
        )
    if n > MAX_INNER_STEPS:
        raise ValueError(
            f"{owner}.inner_dt gives {n} inner steps per outer period; at most {MAX_INNER_STEPS} are allowed"
        )
    return n
