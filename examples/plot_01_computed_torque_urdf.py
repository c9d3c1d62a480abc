"""
Computed torque on your own URDF
================================

Any fixed-base URDF with inertials becomes a :class:`robots.Robot`: the MuJoCo plant (the truth, with friction
and encoders) and the Pinocchio nominal model load the same file. Here a two-link arm written on the spot is
tracked by computed torque, :math:`\\tau = \\hat M(q)(\\ddot q_d + K_P e + K_D \\dot e) + \\hat n(q, \\dot q)`,
with the model 20 % wrong, with the exact rigid-body model (the friction of the URDF's ``<dynamics>`` is
the plant's only), and with the exact model plus friction compensation.
"""
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import robots
from gp_control.control import ComputedTorque, FrictionCompensation, critically_damped_gains
from gp_control.experiments import simulate, tracking_metrics
from gp_control.trajectories import JointSinusoid

LINK = """<link name="{name}"><inertial><origin xyz="0 0 -0.15"/><mass value="{m}"/>
  <inertia ixx="{i}" iyy="{i}" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>"""
JOINT = """<joint name="{name}" type="revolute"><parent link="{p}"/><child link="{c}"/>
  <origin xyz="0 0 {z}"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="30" velocity="6"/>
  <dynamics damping="0.05" friction="0.1"/></joint>"""
urdf = f"""<robot name="my_arm"><link name="base"/>
{LINK.format(name="upper", m=4.0, i=0.05)}{LINK.format(name="fore", m=2.0, i=0.03)}
{JOINT.format(name="shoulder", p="base", c="upper", z=0.0)}{JOINT.format(name="elbow", p="upper", c="fore", z=-0.3)}
</robot>"""
path = Path(tempfile.mkdtemp()) / "my_arm.urdf"
path.write_text(urdf)

robot = robots.from_description(path, armature=0.01)   # <dynamics> becomes the plant's friction
print(robot.n, "joints:", robot.joint_names, "| torque limits", robot.tau_max)

traj = JointSinusoid(np.zeros(2), np.array([0.6, 0.8]), np.array([0.5, 0.8]), 0.0, duration=4.0)
kp, kd = critically_damped_gains(15.0, robot.n)       # K_P = ω², K_D = 2ω per joint
fig, ax = plt.subplots(figsize=(7, 3.2))
exact = robots.NominalModel(robot)
cases = {"model 20 % wrong": ComputedTorque(exact.perturbed(0.2, seed=0), kp, kd),
         "exact rigid body": ComputedTorque(exact, kp, kd),
         "exact + friction": FrictionCompensation(ComputedTorque(exact, kp, kd), robots.FrictionKernel(robot.friction))}
for label, ctrl in cases.items():
    rec = simulate(robots.Plant(robot), ctrl, traj, seconds=4.0, estimator="kalman")  # encoders -> Kalman
    rms = tracking_metrics(rec)["rms_error_norm"]
    print(f"{label}: RMS ||e|| = {rms:.2e} rad")
    ax.semilogy(rec.t, np.linalg.norm(rec.e, axis=1), label=f"{label} (RMS {rms:.1e} rad)")
ax.set(xlabel="t [s]", ylabel="||q_d - q|| [rad]", title="computed torque on my_arm.urdf (Kalman state)")
ax.legend()
fig.tight_layout()
