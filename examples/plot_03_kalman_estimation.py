"""
Encoder-only estimation of velocity and acceleration
====================================================

A robot gives quantized positions only. From a recording of the WAM's 2^18-count encoders, the kinematic Kalman
filter (a constant-acceleration model driven by white jerk, :math:`R = \\Delta^2/12`, steady-state gain)
estimates :math:`\\dot q, \\ddot q` causally; the Rauch–Tung–Striebel smoother uses the whole record. Both are
compared with backward finite differences against the plant's true velocity and acceleration.
"""
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import robots
from gp_control.control import ComputedTorque, critically_damped_gains
from gp_control.estimation import EncoderKalmanFilter, design_kinematic, finite_difference, rmse, rts_smooth
from gp_control.experiments import Recording, simulate
from gp_control.trajectories import JointSinusoid

# %%
# A recording: the WAM under computed torque, saved and loaded back as any recording would be.
robot = robots.load("wam4")
ctrl = ComputedTorque(robots.NominalModel(robot), *critically_damped_gains(10.0, robot.n))
rec = simulate(robots.Plant(robot), ctrl, JointSinusoid.default_for(robot), seconds=3.0, estimator="truth")
rec = Recording.load(rec.save(Path(tempfile.mkdtemp()) / "wam.npz"))
dt, z = rec.meta["dt"], rec.q_meas                          # what a real robot logs: t and encoder counts

# %%
# Causal filter, smoother and finite differences from the same encoder readings.
design = design_kinematic(robot.n, dt, 100.0, counts_per_rev=robot.counts_per_rev)
kf = EncoderKalmanFilter(design)
kf.reset(z[0])
v_kf, a_kf = np.empty_like(z), np.empty_like(z)
for k in range(len(z)):
    s = kf.update(z[k])
    v_kf[k], a_kf[k] = s.v, s.a
smooth = rts_smooth(design, z)
v_fd, a_fd = finite_difference(z, dt)
skip = int(0.2 / dt)                                         # let the filters settle
for name, v, a in (("finite differences", v_fd, a_fd), ("Kalman (causal)", v_kf, a_kf),
                   ("RTS smoother", smooth.v, smooth.a)):
    print(f"{name:20s} RMSE q̇ {rmse(v, rec.v, skip):.2e} rad/s   q̈ {rmse(a, rec.a, skip):.2e} rad/s²")

# %%
# Joint 1 over 0.3 s: finite differences of quantized positions are noise in q̈.
sl = slice(int(1.0 / dt), int(1.3 / dt))
fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
for ax, (est, truth, unit) in zip(axes, (((v_fd, v_kf, smooth.v), rec.v, "q̇₁ [rad/s]"),
                                        ((a_fd, a_kf, smooth.a), rec.a, "q̈₁ [rad/s²]"))):
    for x, label in zip(est, ("finite differences", "Kalman", "RTS")):
        ax.plot(rec.t[sl], x[sl, 0], lw=0.8, label=label)
    ax.plot(rec.t[sl], truth[sl, 0], "k--", lw=1.2, label="truth")
    ax.set_ylabel(unit)
axes[1].set_ylim(np.array([-1.5, 1.5]) * np.abs(rec.a[sl, 0]).max())
axes[0].legend(ncol=4, fontsize=8)
axes[1].set_xlabel("t [s]")
fig.tight_layout()
