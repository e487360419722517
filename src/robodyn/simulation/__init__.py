"""Simulation: integrate forward dynamics under a controller; the Trajectory result."""

from .result import Trajectory
from .simulator import INTEGRATORS, SensorNoise, UnstableRunWarning, simulate

__all__ = ["INTEGRATORS", "SensorNoise", "Trajectory", "UnstableRunWarning", "simulate"]
