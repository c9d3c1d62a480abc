"""Helpers of the identification tests (a uniquely named module: tests/ has no package for this folder)."""
from __future__ import annotations

import numpy as np

import identification as ident
import robots


def explore(robot, cad, traj, seconds, seed=0):
    """The exploration protocol of the study: sliding mode on the CAD model + safety layers, Kalman state."""
    from gp_control.experiments.controllers import make_controller
    from gp_control.experiments.runner import simulate
    from gp_control.types import Reference

    ref = Reference(robot.n)
    traj.sample(0.0, ref)
    stack = make_controller("sliding_mode", cad, robot, ref.q)
    return simulate(robots.Plant(robot, seed=seed), stack, traj, seconds, estimator="kalman")


def random_fourier(robot, seed, N=3, omega_f=1.0, fraction=0.5):
    """A seeded rest-to-rest Fourier series inside the robot's excitation limits (scaled to ``fraction``)."""
    limits = ident.ExcitationLimits.for_robot(robot, 5.0)
    design = ident.FourierDesign(robot.n, N, omega_f)
    rng = np.random.default_rng(seed)
    a, b = rng.standard_normal((2, N, robot.n))
    a -= a.sum(axis=0) / N
    q0 = 0.5 * (limits.q_min + limits.q_max)
    s = fraction * design.amplitude_scale(limits, design.pack(q0, a, b))
    return design.series(design.pack(q0, s * a, s * b))
