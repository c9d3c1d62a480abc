"""
Online-learning feedback linearization in a few lines
=====================================================

The headline controller as a Python object: computed torque on a model that is 20 % wrong and knows no friction,
state from the encoders only (Kalman filter inside a 20 ms fixed-lag smoother), plus a sparse online GP that learns
the correction :math:`\\varepsilon` while the robot moves,

.. math:: \\tau = \\hat M(\\hat q)(u + \\varepsilon) + \\hat n(\\hat q, \\hat{\\dot q}),\\qquad
          u = \\ddot q_d + K_P e + K_D \\dot e,

with targets :math:`y = a - \\ddot q` (the command applied minus the smoothed acceleration). The same periodic
motion is run twice: once without learning (``enabled=False``), once learning from the first step.
The hyperparameters here follow from the robot's limits; ``gpc run online-fbl`` fits them with GPyTorch first.
"""
import matplotlib.pyplot as plt
import numpy as np

import robots
from gp_control.control import critically_damped_gains
from gp_control.estimation import design_kinematic
from gp_control.experiments import simulate, tracking_metrics
from gp_control.experiments.online_fbl import PERIOD, default_hyperparameters, trajectory
from gp_control.learning import OnlineLearningFBL

robot = robots.load("iiwa7")
model = robots.NominalModel(robot).perturbed(0.2, seed=0)      # M̂, n̂: ±20 %, no friction
kp, kd = critically_damped_gains(10.0, robot.n)
hyper = default_hyperparameters(robot, model)                  # 21 inputs x = (q, q̇, u), 7 outputs
design = design_kinematic(robot.n, 1e-3, 100.0, counts_per_rev=robot.counts_per_rev)  # encoder-only filter
seconds = 3 * PERIOD
traj = trajectory(robot, "six", seconds)

fig, ax = plt.subplots(figsize=(7, 3.2))
for enabled, label in ((False, "nominal FBL"), (True, "online-learned")):
    stack = OnlineLearningFBL.build(model, kp, kd, hyper, design, enabled=enabled)
    rec = simulate(robots.Plant(robot), stack.controller, traj, seconds, estimator=stack.estimator,
                   learner=stack.learner)
    last = tracking_metrics(rec, skip=seconds - PERIOD)["rms_error_norm"]
    print(f"{label}: last-period RMS ||e|| = {last:.2e} rad, GP dictionary {max(stack.gp.size)} points")
    ax.semilogy(rec.t, np.linalg.norm(rec.e, axis=1), label=f"{label} (last period {last:.1e} rad)")
ax.set(xlabel="t [s]", ylabel="||q_d - q|| [rad]", title="iiwa7, model ±20 %, encoders only")
ax.legend()
fig.tight_layout()
