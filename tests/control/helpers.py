"""Shared fixtures for the controller tests: frictionless exact plants and a constant reference."""
from __future__ import annotations

import numpy as np

import robots
from gp_control.types import Reference


class Constant:
    """q_d ≡ q (a regulation set point) behind the Trajectory protocol."""

    def __init__(self, q, duration=np.inf):
        self.q = np.array(q, dtype=float)
        self.n = self.q.shape[0]
        self.duration = duration

    def sample(self, t, out: Reference) -> Reference:
        np.copyto(out.q, self.q)
        out.v[:] = 0.0
        out.a[:] = 0.0
        return out


def exact_setup(name="wam4", dt=1e-3, substeps=4, joint_limits=True):
    """Robot, exact nominal model and the frictionless plant with the same parameters."""
    robot = robots.load(name)
    model = robots.NominalModel(robot)
    plant = robots.Plant(robot, dt=dt, substeps=substeps, friction=None, joint_limits=joint_limits)
    return robot, model, plant
