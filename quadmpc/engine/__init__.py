"""The general C/GMRES engine: an OCP description, per-stage generated functions, hand-written C loops."""

from quadmpc.engine.description import HORIZON_RANGE, LyapunovCheck, OcpDescription

__all__ = ["HORIZON_RANGE", "LyapunovCheck", "OcpDescription"]
