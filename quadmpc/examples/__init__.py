"""Examples that ship: one OCP each, flown in closed loop by the C/GMRES engine or by IPOPT on the same OCP.

=================  ================================================================
name               idea
=================  ================================================================
cartpole           swing-up from hanging to upright with a bounded force (log barrier)
quadrotor          12-state rigid body, the four rotor thrusts as bounded inputs,
                   the paper's vehicle on the paper's lissajous
unicycle           path tracking past a circular obstacle (a state constraint h ≤ 0)
double_integrator  a speed limit h = v − v_max ≤ 0 on the way to a far target (how
                   far the soft barrier exceeds it, reported in the result)
=================  ================================================================

Each module has a frozen ``*Settings`` dataclass, ``description(settings)``
(an :class:`~quadmpc.engine.description.OcpDescription`, compiles nothing),
``problem(settings)`` (the closed-loop run: plant, x0, duration, parameters),
``metrics(result, settings)`` (its own success measures) and
``figure(results, settings)`` (a matplotlib Figure). :func:`simulate` flies
one with a solver. ``quadmpc example NAME`` is the command line.

Two more modules of the same shape stand outside the registry (no command;
``benchmarks/bench_constraints.py`` flies them against IPOPT):
``autogenu_cartpole`` (autogenu-jupyter's cart-pole, both of its models, the
force bound active) and ``double_integrator`` (a speed limit as a state
constraint), the cases of the two constraint formulations.
"""

from __future__ import annotations

import importlib
from types import MappingProxyType, ModuleType

__all__ = ["EXAMPLES", "EXAMPLE_NAMES", "load"]

#: Example name -> module.
EXAMPLES = MappingProxyType({
    "cartpole": "quadmpc.examples.cartpole",
    "quadrotor": "quadmpc.examples.quadrotor",
    "unicycle": "quadmpc.examples.unicycle",
    "double_integrator": "quadmpc.examples.double_integrator",
})
EXAMPLE_NAMES = tuple(EXAMPLES)


def load(name: str) -> ModuleType:
    """The module of example ``name`` (one of :data:`EXAMPLE_NAMES`)."""
    if name not in EXAMPLES:
        raise ValueError(f"example must be one of {EXAMPLE_NAMES}, got {name!r}")
    return importlib.import_module(EXAMPLES[name])
