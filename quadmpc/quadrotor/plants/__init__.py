"""Simulation plants: the contract, the one stepper, the rigid body under the attitude PID, and the point mass.

A plant is a frozen settings object implementing :class:`Plant` (what the
simulator needs of a plant) whose :meth:`Plant.compile` returns the one
runtime, a :class:`PlantStepper`: a compiled CasADi kernel that advances the
plant over one *outer* (controller) period in a single native call,
integrating with classical RK4 at the *inner* rate (1 kHz by default) under
a world force ``u`` held constant over the period. rotorpy's multirotor
(:class:`quadmpc.quadrotor.rotorpy.plant.RotorpyPlant`) is a :class:`Plant`
too; :mod:`quadmpc.quadrotor.plant_factory` makes any of them by name.

External force. The kernels take per-inner-step arrays (built by
:func:`disturbance_inputs` from a :class:`quadmpc.quadrotor.disturbances.Disturbance`)
and evaluate ``F_ext = f_const + k_d (w − v)`` at every RK4 stage (see
:mod:`quadmpc.quadrotor.plants.forcing`); this is exact for piecewise-constant
gusts that start and end on inner-step boundaries (the paper's gusts at 10,
15, 20 s lasting 0.2 s, with a 1 ms inner step). A plant uses its own
:class:`~quadmpc.quadrotor.params.VehicleParams`, which may differ from the
controller's (model mismatch).

Singularity. The Euler-angle model is singular at ``θ = ±π/2``. The
rigid-body kernel stops integrating (holds the state) once ``|θ|`` reaches
:attr:`RigidBodyPlant.hold_pitch` (1.5 rad) and reports the largest ``|θ|``
reached, from which the simulator reports ``ATTITUDE_SINGULAR`` (at 1.45 rad).

Modules
-------
:mod:`quadmpc.quadrotor.plants.base`
    :class:`Plant` and what the builders share (step checks, RK4 with force
    quadrature, compilation), :data:`MAX_INNER_STEPS`.
:mod:`quadmpc.quadrotor.plants.stepper`
    The runtime: :class:`PlantStepper`, :class:`KernelLayout`, :class:`PeriodResult`.
:mod:`quadmpc.quadrotor.plants.forcing`
    Disturbance resampling: :class:`DisturbanceInputs`, :func:`disturbance_inputs`.
:mod:`quadmpc.quadrotor.plants.rigid_body`, :mod:`quadmpc.quadrotor.plants.point_mass`
    The two plants of quadmpc's own model.

This package imports neither :mod:`quadmpc.quadrotor.solvers` nor :mod:`quadmpc.quadrotor.rotorpy`.
"""

from quadmpc.quadrotor.plants.base import MAX_INNER_STEPS, Plant
from quadmpc.quadrotor.plants.forcing import DisturbanceInputs, disturbance_inputs
from quadmpc.quadrotor.plants.point_mass import PointMassPlant
from quadmpc.quadrotor.plants.rigid_body import RigidBodyPlant
from quadmpc.quadrotor.plants.stepper import KernelLayout, PeriodResult, PlantStepper

__all__ = [
    "MAX_INNER_STEPS",
    "DisturbanceInputs",
    "KernelLayout",
    "PeriodResult",
    "Plant",
    "PlantStepper",
    "PointMassPlant",
    "RigidBodyPlant",
    "disturbance_inputs",
]
