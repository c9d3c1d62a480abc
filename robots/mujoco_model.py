"""The MuJoCo model of a plant: the robot's description compiled with the plant's options (contacts off, energy on,
armature set, no MuJoCo damping or friction: the plant's friction law is its own generalized force)."""
from __future__ import annotations

import mujoco
import numpy as np

from robots.robot import Robot

__all__ = ["INTEGRATORS", "compile_model"]

#: MuJoCo integrators by the names ``Plant(integrator=...)`` accepts (shared by every plant of this package).
INTEGRATORS = {"RK4": mujoco.mjtIntegrator.mjINT_RK4, "Euler": mujoco.mjtIntegrator.mjINT_EULER,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}


def compile_model(robot: Robot, armature, timestep: float, integrator, joint_limits: bool):
    """Compile the robot's (cleaned) description into the MuJoCo model of :class:`robots.Plant`.

    Parameters
    ----------
    robot : Robot
        The description (``robot.urdf`` if cleaned, else the file).
    armature : array_like
        Reflected rotor inertia per joint [kg·m²].
    timestep : float
        MuJoCo's step [s] (the plant's period over its substeps).
    integrator : mujoco.mjtIntegrator
        A value of :data:`INTEGRATORS`.
    joint_limits : bool
        Keep MuJoCo's joint-limit constraints.

    Returns
    -------
    model : mujoco.MjModel
        The compiled model, with a massless ``__payload__`` body on the end effector.
    payload_body : int
        The id of that body.
    """
    path = str(robot.description_path)
    spec = mujoco.MjSpec.from_string(robot.urdf) if robot.urdf is not None else mujoco.MjSpec.from_file(path)
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = True
    spec.option.timestep = timestep
    spec.option.integrator = integrator
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    joints = [spec.joint(name) for name in robot.joint_names]
    for jnt, arm in zip(joints, armature):
        if jnt is None:
            raise ValueError(f"{path}: MuJoCo did not create all joints {robot.joint_names}")
        jnt.armature = float(arm)
        if not joint_limits:
            jnt.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    ee = spec.body(robot.ee_frame)
    if ee is None:  # the end-effector frame is a site or was fused: attach to the last moving body
        ee = spec.body(spec.bodies[-1].name)
    payload = ee.add_body(name="__payload__", pos=[0, 0, 0])
    payload.mass = 0.0
    payload.inertia = [0.0, 0.0, 0.0]
    payload.explicitinertial = True
    model = spec.compile()
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "__payload__")
    # the compiler marks a body whose inertial frame is its own as "same frame" and kinematics then ignores
    # body_ipos; the payload's offset is changed at run time, so the flag must be off.
    model.body_sameframe[b] = 0
    # friction and damping are ours (known generalized forces), never MuJoCo's passive/constraint terms
    if np.any(model.dof_damping) or np.any(model.dof_frictionloss):
        raise ValueError(f"{path}: the MJCF sets joint damping/frictionloss; the plant's friction law is "
                         "configured through FrictionParams instead (remove them from the MJCF; a URDF's "
                         "<dynamics> tags are read into Robot.friction)")
    if model.nq != robot.n or model.nv != robot.n:
        raise ValueError(f"{path}: MuJoCo model has nq={model.nq}, nv={model.nv}; expected {robot.n}")
    return model, b
