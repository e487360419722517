"""The manipulator equations M(q) qdd + C(q, qd) qd + g(q) = tau, both ways, batched and compiled."""

from .derivatives import forward_dynamics_derivatives, frame_jacobian_time_derivative, inverse_dynamics_derivatives
from .forward import forward_dynamics
from .inverse import bias_torques, coriolis_torques, friction_torques, gravity_torques, inverse_dynamics
from .mass import coriolis_matrix, mass_matrix
from .regressor import (
                        joint_torque_regressor,
                        kinetic_energy,
                        potential_energy,
                        regressor_parameter_names,
                        regressor_parameters,
)

__all__ = [
    "bias_torques", "coriolis_matrix", "coriolis_torques", "forward_dynamics", "friction_torques",
    "gravity_torques", "inverse_dynamics", "joint_torque_regressor", "kinetic_energy", "mass_matrix",
    "potential_energy", "regressor_parameter_names", "regressor_parameters",
    "forward_dynamics_derivatives", "frame_jacobian_time_derivative", "inverse_dynamics_derivatives",
]
