"""rotorpy (UPenn's multirotor simulator) as a plant and as a host for quadmpc's controllers (docs/rotorpy.md).

Install with ``pip install 'quadmpc[rotorpy]'``. Nothing here imports
rotorpy at import time: :func:`require_rotorpy` does, with a one-line
message saying how to install it when it is missing.

Modules
-------
vehicle
    :class:`RotorpyVehicle` (rotor, arm, drag, motor, attitude-gain values)
    and rotorpy's parameter dictionary from it.
wind
    :class:`WindSpec` (none / constant / rotorpy's Dryden, calibrated) and
    :class:`WindStream` (the wind a stepper flies, or a record played on it).
plant
    :class:`RotorpyPlant`: rotorpy's ``Multirotor`` under ``cmd_ctatt``
    (or, ``inner="quadmpc"``, under quadmpc's own inner loop feeding its
    motor-speed commands) as a compiled fixed-step kernel for
    :func:`quadmpc.quadrotor.sim.simulate`.
rotations
    Quaternion / ZYX Euler / body-rate conversions (numpy and CasADi).
dynamics
    The kernel's pieces as CasADi expressions: ``Multirotor``'s ODE,
    ``cmd_ctatt``, quadmpc's PID as a body moment, the motor mixer.
adapter
    :class:`RotorpyController`: any quadmpc controller as a rotorpy
    controller (``update(t, state, flat_output)``) for rotorpy's
    ``Environment``; :class:`RotorpySE3`: rotorpy's ``SE3Control`` as a
    quadmpc controller (``quadmpc track --plant rotorpy --controller se3``).
environment
    :func:`environment_result`: a flight through rotorpy's own
    ``Environment`` as a quadmpc :class:`~quadmpc.quadrotor.results.SimResult`.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["INSTALL_HINT", "RotorpyMissing", "require_rotorpy"]

#: The one line printed when rotorpy is needed but not installed.
INSTALL_HINT = "rotorpy is not installed: pip install 'quadmpc[rotorpy]' (or pip install rotorpy==3.0.0)"


class RotorpyMissing(ImportError):
    """rotorpy was asked for but is not installed (the message says how to install it)."""


def require_rotorpy() -> ModuleType:
    """Import and return :mod:`rotorpy`; :class:`RotorpyMissing` with :data:`INSTALL_HINT` if it is missing."""
    try:
        return importlib.import_module("rotorpy")
    except ImportError:
        raise RotorpyMissing(INSTALL_HINT) from None
