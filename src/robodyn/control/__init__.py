"""Controllers (PID, PD plus gravity, computed torque, feedforward plus PD) and reference trajectories."""

from .controllers import PID, ComputedTorque, Controller, FeedforwardPD, PDGravity
from .references import (
                         FourierReference,
                         MinimumJerkReference,
                         QuinticReference,
                         Reference,
                         ViaPointReference,
                         fourier_series,
                         minimum_jerk,
                         quintic,
                         via_points,
)

__all__ = [
    "ComputedTorque", "Controller", "FeedforwardPD", "FourierReference", "MinimumJerkReference", "PDGravity", "PID",
    "QuinticReference", "Reference", "ViaPointReference", "fourier_series", "minimum_jerk", "quintic", "via_points",
]
