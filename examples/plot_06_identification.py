"""
Identifying a robot from one recording
======================================

The joint torques are linear in the dynamic parameters, :math:`\\tau = W(q, \\dot q, \\ddot q)\\,\\theta`
(10 inertial parameters per body, an armature, viscous and Coulomb friction per joint); only the base
parameters :math:`\\beta = K\\theta` are identifiable. One 12 s recording of the WAM driven along the thesis'
optimized Fourier series by sliding mode on a CAD model that is 20 % wrong (encoder readings and commanded
torques, nothing else) gives least squares and the physically consistent (LMI) estimate; the identified model is
then a drop-in for the nominal model. The plant's true base parameters are known here, so the error is measured.
"""
import matplotlib.pyplot as plt
import numpy as np

import identification as ident
import robots
from gp_control.experiments import simulate
from gp_control.experiments.controllers import make_controller
from gp_control.trajectories import FourierSeries
from gp_control.types import Reference

robot = robots.load("wam4")
cad = robots.NominalModel(robot).perturbed(0.2, seed=0)            # what we know before identification
traj = FourierSeries.from_coefficients(                          # Swevers' published excitation
    robot.extras["presets"]["identification"]["published_series"], duration=12.0)
ref = Reference(robot.n)
traj.sample(0.0, ref)
ctrl = make_controller("sliding_mode", cad, robot, ref.q)          # + joint-limit avoidance, saturation
rec = simulate(robots.Plant(robot), ctrl, traj, 12.0, estimator="kalman")

obs = ident.ObservationModel(robots.NominalModel(robot))           # the structure W(q, q̇, q̈), not values
base = ident.BaseParameters(obs)
eq = ident.equations(obs, rec, counts_per_rev=robot.counts_per_rev)  # RTS smoother + parallel filter
Wb = base.columns(eq.W)
print(f"{eq.y.size} equations, {Wb.shape[1]} base parameters, scaled cond {ident.scaled_condition(Wb):.1f}")

prior = obs.parameters(cad, robots.FrictionParams.zero(robot.n))   # CAD values fill what data cannot see
beta_true = base.from_standard(obs.parameters())                   # the plant's (exact model + friction)
estimates = {"OLS": ident.ols(Wb, eq.y, robot.n), "WLS": ident.wls(Wb, eq.y, robot.n)}
estimates["consistent (LMI)"] = ident.consistent(obs, base, Wb, eq.y, prior, sigma=estimates["WLS"].sigma)
for name, est in estimates.items():
    err = np.linalg.norm(est.beta - beta_true) / np.linalg.norm(beta_true)
    print(f"{name:17s} ||β̂ − β|| / ||β|| = {err:.2%}, residual RMS per joint {est.residual_rms.round(3)} N·m")
cad_error = np.linalg.norm(base.from_standard(prior) - beta_true) / np.linalg.norm(beta_true)
print(f"CAD model (no friction) ||β_CAD − β|| / ||β|| = {cad_error:.1%}")

model = ident.IdentifiedModel.from_theta(obs, estimates["consistent (LMI)"].theta)   # rigid body + friction
k = np.arange(0, rec.steps, 20)
tau_id = np.array([model.inverse_dynamics(rec.q[i], rec.v[i], rec.a[i], np.zeros(robot.n)) for i in k])
tau_cad = np.array([cad.inverse_dynamics(rec.q[i], rec.v[i], rec.a[i], np.zeros(robot.n)) for i in k])
fig, axes = plt.subplots(2, 2, figsize=(8, 4.5), sharex=True)
for j, ax in enumerate(axes.flat):
    ax.plot(rec.t[k], rec.tau_applied[k, j], "k", lw=1.0, label="measured τ")
    ax.plot(rec.t[k], tau_cad[:, j], lw=0.8, label="CAD model")
    ax.plot(rec.t[k], tau_id[:, j], "--", lw=0.8, label="identified")
    ax.set_ylabel(f"τ{j + 1} [N·m]")
axes[0, 0].legend(fontsize=7)
for ax in axes[1]:
    ax.set_xlabel("t [s]")
fig.tight_layout()
