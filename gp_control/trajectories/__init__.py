"""Reference trajectories with analytic derivatives and limit validation."""
from gp_control.trajectories.limits import Limits, sample_grid, validate_trajectory
from gp_control.trajectories.cosine import COSINE_CLASSES, CosineExcitation
from gp_control.trajectories.fourier import FourierSeries
from gp_control.trajectories.quintic import Quintic
from gp_control.trajectories.sinusoid import JointSinusoid
from gp_control.trajectories.task_space import CartesianCircle, CartesianFigureEight, TaskSpaceTrajectory
from gp_control.trajectories.trapezoid import SmoothTrapezoid
from gp_control.trajectories.spec import TrajectorySpec, load_spec

__all__ = [
    "COSINE_CLASSES",
    "CartesianCircle",
    "CartesianFigureEight",
    "CosineExcitation",
    "FourierSeries",
    "JointSinusoid",
    "Limits",
    "Quintic",
    "SmoothTrapezoid",
    "TaskSpaceTrajectory",
    "TrajectorySpec",
    "load_spec",
    "sample_grid",
    "validate_trajectory",
]
