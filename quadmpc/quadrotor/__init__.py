"""The quadrotor application on the general engine: vehicle, models, the paper's OCP, references,
inner loop, plants, estimation, disturbances, controllers and presets, rotorpy.

Imports :mod:`quadmpc.engine`; the engine never imports this package.
"""
