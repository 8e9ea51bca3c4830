"""quadgain: hybrid MPC + adaptive-PID + SMDOB quadrotor control as a Gymnasium environment."""

from quadgain._core import __version__

__all__ = ["__version__"]
