"""The one plant factory of the experiments: the MuJoCo plant of a robot with its encoder, wrapped in the actuator
faults a run asks for.

Every experiment builds its true plant here (``gpc sim`` does; the other experiments' own ``make_plant`` /
``_plant`` helpers are to call it), so an option such as torque noise or a control delay means the same thing in
every command. Plants of another kind (``robots.ElasticPlant``, the ILC's gravity-balanced plant) are built by
their experiments and may be wrapped with :func:`with_faults`.
"""
from __future__ import annotations

__all__ = ["make_plant", "with_faults"]


def make_plant(robot, *, dt: float = 1e-3, substeps: int = 4, friction: bool = True, seed: int = 0,
               counts_per_rev: int | None = None, encoder_noise: float = 0.0, joint_limits: bool = True,
               torque_noise: float = 0.0, delay: int = 0):
    """The true plant: :class:`robots.Plant` (friction from the description or none), then :func:`with_faults`.

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    dt : float, optional
        Control period [s].
    substeps : int, optional
        MuJoCo steps per control period.
    friction : bool, optional
        The description's friction law (``False``: a frictionless plant).
    seed : int, optional
        Seed of the encoder noise; the torque noise draws from the stream ``(seed, 1)``, apart from it.
    counts_per_rev : int, optional
        Encoder resolution [counts/rev] (default: the robot's).
    encoder_noise : float, optional
        Standard deviation of additive Gaussian encoder noise [rad].
    joint_limits : bool, optional
        MuJoCo's joint-limit constraints.
    torque_noise : float, optional
        Standard deviation of Gaussian noise on each torque command [N·m] (0: none).
    delay : int, optional
        Control delay [steps] (0: none).

    Returns
    -------
    robots.Plant or robots.faults.PlantWrapper
        The plant, inside ``TorqueNoise`` and ``ControlDelay`` when asked.
    """
    import robots

    plant = robots.Plant(robot, dt=dt, substeps=substeps, friction="default" if friction else None, seed=seed,
                         counts_per_rev=counts_per_rev, encoder_noise=encoder_noise, joint_limits=joint_limits)
    return with_faults(plant, torque_noise=torque_noise, delay=delay, seed=seed)


def with_faults(plant, *, torque_noise: float = 0.0, delay: int = 0, seed: int = 0):
    """``plant`` inside the actuator faults asked for: torque noise on the applied command, then a control delay.

    Parameters
    ----------
    plant : robots.Plant or robots.faults.PlantWrapper
        Any plant.
    torque_noise : float, optional
        Standard deviation of Gaussian noise on each torque command [N·m] (0: none).
    delay : int, optional
        Control delay [steps] (0: none).
    seed : int, optional
        The torque noise draws from the stream ``(seed, 1)``.

    Returns
    -------
    robots.Plant or robots.faults.PlantWrapper
        The wrapped plant (``plant`` itself when no fault is asked for).
    """
    from robots.faults import ControlDelay, TorqueNoise

    if torque_noise > 0:
        plant = TorqueNoise(plant, torque_noise, seed=(seed, 1))   # a stream apart from the encoder's
    if delay > 0:
        plant = ControlDelay(plant, delay)                          # delayed, then noisy when applied
    return plant
