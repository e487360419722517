"""Simulation: integrate forward dynamics under a controller; the Trajectory result."""

from .result import Trajectory
from .simulator import INTEGRATORS, SensorNoise, simulate

__all__ = ["INTEGRATORS", "SensorNoise", "Trajectory", "simulate"]
