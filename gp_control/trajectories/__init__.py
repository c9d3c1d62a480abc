"""Reference trajectories with analytic derivatives and limit validation."""
from gp_control.trajectories.base import Limits, sample_grid, validate_trajectory
from gp_control.trajectories.quintic import Quintic
from gp_control.trajectories.sinusoid import JointSinusoid

__all__ = ["Limits", "JointSinusoid", "Quintic", "sample_grid", "validate_trajectory"]
