"""robodyn: articulated robot dynamics, from a URDF to a controller that works on the real arm."""

from __future__ import annotations

from ._parallel import num_threads, set_num_threads
from .configuration import difference, integrate, neutral_configuration, normalize, random_configuration
from .contact import RigidContact, SoftContact, contact_jacobian, detect_contacts
from .dynamics import (
                       bias_torques,
                       coriolis_matrix,
                       coriolis_torques,
                       forward_dynamics,
                       forward_dynamics_derivatives,
                       frame_jacobian_time_derivative,
                       friction_torques,
                       gravity_torques,
                       inverse_dynamics,
                       inverse_dynamics_derivatives,
                       joint_torque_regressor,
                       kinetic_energy,
                       mass_matrix,
                       potential_energy,
                       regressor_parameter_names,
                       regressor_parameters,
)
from .errors import (
                       DataError,
                       MJCFError,
                       ModelError,
                       NotSupportedError,
                       PlanningError,
                       RobodynError,
                       SimulationError,
                       URDFError,
)
from .kinematics import Poses, forward_kinematics, frame_acceleration, frame_jacobian, frame_pose, frame_velocity
from .model.builder import ModelBuilder
from .model.inertia import from_khalil, to_khalil
from .model.model import Geometry, Model
from .robots import load
from .simulation import SensorNoise, Trajectory, simulate
from .simulation.derivatives import step, step_derivatives

__version__ = "0.1.0"

__all__ = [
    "bias_torques", "coriolis_matrix", "coriolis_torques", "forward_dynamics", "friction_torques", "gravity_torques",
    "inverse_dynamics", "joint_torque_regressor", "kinetic_energy", "mass_matrix", "potential_energy",
    "regressor_parameter_names", "regressor_parameters",
    "DataError", "Geometry", "MJCFError", "Model", "ModelBuilder", "ModelError", "NotSupportedError", "PlanningError",
    "Poses", "RobodynError",
    "SimulationError",
    "URDFError", "difference", "forward_kinematics", "frame_acceleration", "frame_jacobian", "frame_pose",
    "frame_velocity", "from_khalil", "integrate", "load", "neutral_configuration", "normalize", "num_threads",
    "random_configuration", "set_num_threads", "to_khalil", "SensorNoise", "Trajectory", "simulate",
    "RigidContact", "SoftContact", "contact_jacobian", "detect_contacts",
    "forward_dynamics_derivatives", "frame_jacobian_time_derivative", "inverse_dynamics_derivatives", "step",
    "step_derivatives",
]
