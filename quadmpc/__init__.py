"""quadmpc: improved C/GMRES nonlinear MPC for quadrotor trajectory tracking."""

__version__ = "0.1.0"
