"""Controllers: torque from time, estimated state and reference (see :class:`gp_control.types.Controller`)."""
from gp_control.control.computed_torque import ComputedTorque, critically_damped_gains

__all__ = ["ComputedTorque", "critically_damped_gains"]
