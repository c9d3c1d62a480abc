"""
Frequency-domain ILC on two joints
==================================

De Luca, Paesano & Ulivi's iterative learning control: a decentralized PD plus gravity plus a feedforward
:math:`v_k(t)` refined between trials, :math:`v_{k+1} = \\alpha u'_k + \\beta v_k`. Per joint the design model
is :math:`W_i(s) = (K_D s + K_P)/(\\hat M_i s^2 + K_D s + K_P)`; the trials converge where the contraction
factor :math:`|\\beta - \\alpha W_i(j\\omega)| < 1` over the trajectory's bandwidth, which the learner checks when
it is built, before any trial. Here the iiwa moves its joints 2 and 4 with a model 20 % wrong.
"""
import math

import matplotlib.pyplot as plt
import numpy as np

import robots
from gp_control.estimation import design_kinematic
from gp_control.experiments import simulate
from gp_control.ilc import (Gain, ILCDesign, ILCLearner, PDFeedforward, ZeroPhaseLowpass, frequency_grid,
                            trajectory_bandwidth)
from gp_control.trajectories import SmoothTrapezoid

robot = robots.load("iiwa7")
model = robots.NominalModel(robot).perturbed(0.2, seed=0)
q0, q1 = np.array(robot.q_home, float), np.array(robot.q_home, float)
joints, half = [1, 3], math.radians(30.0)                 # iiwa joints 2 and 4, ±30°
q0[joints], q1[joints] = (-half, half), (half, -half)
traj = SmoothTrapezoid([q0, q1], math.radians(50.0), 0.4, t_start=0.5, t_end=1.0)
dt, steps = 1e-3, int(round(traj.duration / 1e-3))

m_hat = np.diag(model.mass_matrix(0.5 * (q0 + q1))).copy()  # decentralized: the diagonal of M̂
kp, kd = 400.0 * m_hat, 40.0 * m_hat                       # ω = 20 rad/s per joint
design = ILCDesign.for_pd(m_hat, 0.0, kp, kd, alpha=ZeroPhaseLowpass(5.0, dt, order=2), beta=Gain(1.0), dt=dt)
bandwidth = trajectory_bandwidth(traj, dt)
learner = ILCLearner(design, design_kinematic(robot.n, dt, 1e4, counts_per_rev=robot.counts_per_rev), steps,
                     bandwidth)                            # raises ContractionError if ρ >= 1 in the band
print(f"bandwidth {bandwidth:.2f} Hz, max contraction factor in it {learner.contraction.max_in_band:.3f}")

ctrl = PDFeedforward(kp, kd, feedforward=learner, gravity=model)
plant, errors = robots.Plant(robot), []
for k in range(8):
    rec = simulate(plant, ctrl, traj, traj.duration, estimator="kalman", learner=learner, trial=k)
    errors.append(np.sqrt(np.mean(np.sum(rec.e[:, joints] ** 2, axis=1))))
    e1 = rec.e.copy() if k == 0 else e1
    print(f"trial {k + 1}: RMS ||e|| of joints 2, 4 = {errors[-1]:.2e} rad")
E_pred, _ = design.predict_from_first_trial(e1, len(errors))   # the linear theory, from trial 1 alone
predicted = np.sqrt(np.mean(np.sum(E_pred[:, :, joints] ** 2, axis=2), axis=1))

f_hz = frequency_grid(dt) / (2 * np.pi)
rho = design.contraction_factor(2 * np.pi * f_hz)
fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.4))
for j in joints:
    a1.semilogx(f_hz, rho[:, j], label=f"joint {j + 1}")
a1.axvline(bandwidth, color="k", ls=":", label="trajectory bandwidth")
a1.axhline(1.0, color="r", lw=0.8)
a1.set(xlabel="f [Hz]", ylabel="|β − αW|", title="contraction factor", ylim=(0, 1.2))
a1.legend(fontsize=8)
a2.semilogy(range(1, len(errors) + 1), errors, "o-", label="simulated (MuJoCo, encoders)")
a2.semilogy(range(1, len(errors) + 1), predicted, "k--", label="linear theory from trial 1")
a2.set(xlabel="trial k", ylabel="RMS ||e|| [rad]", title="convergence over trials")
a2.legend(fontsize=8)
fig.tight_layout()
