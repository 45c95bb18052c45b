"""The experiments built on the quadrotor application: track, bench, compare, sweep, faults, plots.

Imports :mod:`quadmpc.quadrotor` and :mod:`quadmpc.engine`; only :mod:`quadmpc.cli` imports this package.
"""
