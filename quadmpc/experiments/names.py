"""The experiments' names that a command line offers before any work: no CasADi, no numpy.

Fault scenarios, ``compare``'s experiments and the controllers ``track``
flies are named here once; :mod:`quadmpc.experiments.faults`,
:mod:`quadmpc.experiments.compare`, :mod:`quadmpc.experiments.scenario` and
:mod:`quadmpc.experiments.config` import their names from here, and
``quadmpc <command> --help`` loads nothing numerical.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

from quadmpc.quadrotor.names import CONTROLLER_NAMES

__all__ = ["EXPERIMENT_KEYS", "FAULT_NAMES", "PLANT_CONTROLLERS", "RANDOM_FAULT_NAMES", "TRACK_CONTROLLER_NAMES"]

#: Controllers outside the registry, each with the one plant it flies on: ``se3`` is rotorpy's own SE3
#: geometric controller (``SE3Control``, default gains) at the plant's inner rate (1 kHz) with rotorpy's
#: attitude loop (:class:`quadmpc.quadrotor.rotorpy.adapter.RotorpySE3`; the comparison row of docs/rotorpy.md).
PLANT_CONTROLLERS: Mapping[str, str] = MappingProxyType({"se3": "rotorpy"})
#: Every controller name ``track`` accepts (``--controller``, ``--compare``): the registry's and
#: :data:`PLANT_CONTROLLERS`.
TRACK_CONTROLLER_NAMES: tuple[str, ...] = CONTROLLER_NAMES + tuple(PLANT_CONTROLLERS)

#: Names accepted by :func:`quadmpc.experiments.faults.fault_scenario`.
FAULT_NAMES: tuple[str, ...] = (
    "nominal",
    "sensor-nan",
    "sensor-frozen",
    "actuator-saturation",
    "mass-plus30",
    "mass-minus30",
    "inertia-plus50",
    "inertia-minus50",
    "gust-storm",
    "strong-gust",
    "strong-gust-random",
    "far-start",
    "mass-mismatch",
)
#: The scenarios drawn from the seed (each run of a sweep differs); the others are deterministic.
RANDOM_FAULT_NAMES: tuple[str, ...] = ("gust-storm", "strong-gust-random", "mass-mismatch")

#: Keys of :data:`quadmpc.experiments.compare.EXPERIMENTS`, in their order.
EXPERIMENT_KEYS: tuple[str, ...] = ("nominal", "grid", "gust_strong", "gust_small")
