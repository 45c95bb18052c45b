"""Simulation plants: the rigid body under the attitude PID, and the point mass.

A plant is a frozen settings object (:class:`RigidBodyPlant`,
:class:`PointMassPlant`) whose :meth:`compile` returns a
:class:`PlantStepper`: a compiled CasADi kernel that advances the plant over
one *outer* (controller) period in a single native call, integrating with
classical RK4 at the *inner* rate (1 kHz by default) under a world force
``u`` held constant over the period.

Rigid body (SPEC §2, §6)
    Per outer period the kernel decouples ``u`` into thrust ``f = ‖u‖`` and a
    desired attitude ``Θ_d`` (:func:`quadmpc.quadrotor.inner.decouple_casadi`, once, as
    ``u`` and ``ψ_d`` are held), then for every inner step evaluates the
    attitude PID (:func:`quadmpc.quadrotor.inner.pid_torque_casadi`) and takes one RK4
    step of :func:`quadmpc.quadrotor.model.rigid_body_rhs` with ``f`` and ``τ`` held
    over the step. State ``[p, v, Θ, Θ̇]`` (12,), inner (PID) state
    ``[∫e, Θ_d,prev]`` (6,).
Point mass (SPEC §2)
    RK4 of the prediction model ``ṗ = v, v̇ = (u + F_ext)/m − g e3``. For a
    constant input and no drag the solution is a quadratic polynomial in time,
    which RK4 integrates exactly; with the drag model it is RK4-accurate at
    the inner rate. State ``[p, v]`` (6,), no inner state.

External force. The kernel takes per-inner-step arrays (built by
:func:`disturbance_inputs` from a :class:`quadmpc.quadrotor.disturbances.Disturbance`)
and evaluates ``F_ext = f_const + k_d (w − v)`` at every RK4 stage:

* acceleration mode: ``f_const = m_plant × (mean of d over the step)``
  (exact impulse even for a gust that starts inside a step), ``k_d = 0``;
* drag mode: ``w`` = the wind of the gusts active at the step midpoint and
  ``k_d`` = the drag coefficient while a gust is active, 0 otherwise.

Both are exact for piecewise-constant gusts that start and end on inner-step
boundaries (the paper's gusts at 10, 15, 20 s lasting 0.2 s, with a 1 ms inner
step). The plant uses its own :class:`~quadmpc.quadrotor.params.VehicleParams`, which
may differ from the controller's (model mismatch).

Singularity. The Euler-angle model is singular at ``θ = ±π/2``. The
rigid-body kernel stops integrating (holds the state) once ``|θ|`` reaches
:attr:`RigidBodyPlant.hold_pitch` (1.5 rad), so its output never becomes NaN
because of the singularity, and it reports the largest ``|θ|`` reached, from
which the simulator reports ``ATTITUDE_SINGULAR`` (at 1.45 rad).

Modules
-------
:mod:`quadmpc.quadrotor.plants.forcing`
    Disturbance resampling: :class:`DisturbanceInputs`, :func:`disturbance_inputs`.
:mod:`quadmpc.quadrotor.plants.stepper`
    The runtime: :class:`PlantStepper` (one native call per outer period) and
    :class:`PeriodResult`.
:mod:`quadmpc.quadrotor.plants.base`
    What both builders share (step checks, RK4 with force quadrature,
    compilation) and :data:`MAX_INNER_STEPS`.
:mod:`quadmpc.quadrotor.plants.rigid_body`, :mod:`quadmpc.quadrotor.plants.point_mass`
    The two plant builders.
:mod:`quadmpc.quadrotor.plants.factory`
    :data:`PLANT_NAMES` and :func:`make_plant` (a plant by name).

The public names are importable from ``quadmpc.quadrotor.plants``. This package never
imports :mod:`quadmpc.quadrotor.solvers`.
"""

from quadmpc.quadrotor.plants.base import MAX_INNER_STEPS
from quadmpc.quadrotor.plants.factory import PLANT_NAMES, make_plant
from quadmpc.quadrotor.plants.forcing import DisturbanceInputs, disturbance_inputs
from quadmpc.quadrotor.plants.point_mass import PointMassPlant
from quadmpc.quadrotor.plants.rigid_body import RigidBodyPlant
from quadmpc.quadrotor.plants.stepper import PeriodResult, PlantStepper

__all__ = [
    "MAX_INNER_STEPS",
    "PLANT_NAMES",
    "DisturbanceInputs",
    "PeriodResult",
    "PlantStepper",
    "PointMassPlant",
    "RigidBodyPlant",
    "disturbance_inputs",
    "make_plant",
]
