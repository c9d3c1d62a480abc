r"""The set-up of ``gpc run online-fbl``: the robot's test motion, the GP hyperparameters and one run.

Everything robot-specific is data. The test motion comes from the robot sidecar's ``presets.online_fbl`` block
when there is one, else from the joint limits by the rule below (:func:`motion`):

* ``amplitude`` [rad], ``frequency`` [Hz] per joint; ``center``: ``"home"`` (``q_home``), ``"center"``
  (``q_center``) or a posture; ``at_rest``: the joints held still in the ``six`` variant (the paper's task);
  ``far_offset`` [rad]: the posture offset of the far-from-data study; ``source``: where the values come from.
* The rule (no preset, e.g. a vendor URDF): about ``q_center``, 0.25 Hz on the 1st, 3rd, … joint and 0.5 Hz on
  the others (period 4 s), amplitude min(15 % of the joint range, 0.6 rad, 0.8 v_max/ω, 0.8 a_max/ω²) with
  ω = 2πf (the peak speed and acceleration within 80 % of the limits); far-from-data offset 15 % of each
  range, alternating in sign, the last joint not moved; every joint moves (variant ``all`` only).

A ``--trajectory`` file (:mod:`gp_control.trajectories.spec`) replaces the test motion; the scored period is the
trajectory's own.
"""
from __future__ import annotations

import numpy as np

from gp_control.trajectories.spec import common_period

#: period of the rule's motion (0.25 and 0.5 Hz) [s]
PERIOD = 4.0
RULE_RANGE_SHARE, RULE_CAP, RULE_FREQUENCIES = 0.15, 0.6, (0.25, 0.5)
RULE_LIMIT_SHARE = 0.8   # share of the speed and acceleration limits the rule's peaks may use

__all__ = ["PERIOD", "at_rest", "common_period", "default_hyperparameters", "excitation_trajectory", "far_offset",
           "motion", "scaled_hyperparameters", "trajectory", "variants_of"]


def _preset(robot) -> dict:
    return robot.extras.get("presets", {}).get("online_fbl", {})


def _posture(robot, spec, default) -> np.ndarray:
    if spec is None:
        spec = default
    if isinstance(spec, str):
        if spec not in ("home", "center"):
            raise ValueError(f"presets.online_fbl.center of {robot.name} must be 'home', 'center' or a posture; "
                             f"got {spec!r}")
        return np.array(robot.q_home if spec == "home" else robot.q_center, float)
    q = np.array(spec, float)
    if q.shape != (robot.n,):
        raise ValueError(f"presets.online_fbl.center of {robot.name} must have {robot.n} entries; got {q.shape}")
    return q


def motion(robot):
    """Amplitudes, frequencies, centre and provenance of the robot's test motion (module docstring).

    Parameters
    ----------
    robot : robots.Robot
        The robot.

    Returns
    -------
    amplitudes : numpy.ndarray
        Amplitude per joint, shape ``(n,)`` [rad].
    frequencies : numpy.ndarray
        Frequency per joint, shape ``(n,)`` [Hz].
    center : numpy.ndarray
        Centre posture, shape ``(n,)`` [rad].
    published : bool
        ``True`` for the sidecar's preset, ``False`` for the rule.
    """
    p = _preset(robot)
    n = robot.n
    if "amplitude" in p:
        A, f = np.array(p["amplitude"], float), np.array(p["frequency"], float)
        if A.shape != (n,) or f.shape != (n,):
            raise ValueError(f"presets.online_fbl of {robot.name}: amplitude and frequency need {n} entries; got "
                             f"{A.shape} and {f.shape}")
        return A, f, _posture(robot, p.get("center"), "home"), True
    f = np.array([RULE_FREQUENCIES[i % 2] for i in range(n)])
    w = 2 * np.pi * f
    A = np.minimum(RULE_RANGE_SHARE * np.asarray(robot.q_range, float), RULE_CAP)
    A = np.minimum(A, RULE_LIMIT_SHARE * np.asarray(robot.v_max, float) / w)          # peak speed A ω
    A = np.minimum(A, RULE_LIMIT_SHARE * np.asarray(robot.accel_max, float) / w ** 2)  # peak acceleration A ω²
    return A, f, np.array(robot.q_center, float), False


def at_rest(robot) -> list:
    """The joints the ``six`` variant holds at rest (the preset's ``at_rest``; none for the rule).

    Parameters
    ----------
    robot : robots.Robot
        The robot.

    Returns
    -------
    list of int
        Joint indices.
    """
    return [int(j) for j in _preset(robot).get("at_rest", [])] if motion(robot)[3] else []


def far_offset(robot) -> np.ndarray:
    """The posture offset of the far-from-data study [rad] (the preset's ``far_offset``, else the rule).

    Parameters
    ----------
    robot : robots.Robot
        The robot.

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)``.
    """
    p = _preset(robot)
    if "far_offset" in p:
        return np.array(p["far_offset"], float)
    offset = RULE_RANGE_SHARE * np.asarray(robot.q_range) * np.array([(-1.0) ** i for i in range(robot.n)])
    offset[-1] = 0.0
    return offset


def variants_of(robot) -> tuple:
    """The trajectory variants that differ on this robot: ``("six", "all")`` with ``at_rest`` joints, else ``("all",)``.

    Parameters
    ----------
    robot : robots.Robot
        The robot.

    Returns
    -------
    tuple of str
        The variants.
    """
    return ("six", "all") if at_rest(robot) else ("all",)


def trajectory(robot, variant: str, seconds: float, center=None):
    """The periodic test motion (:func:`motion`; ``six`` holds the preset's ``at_rest`` joints), validated.

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    variant : {"six", "all"}
        ``"six"``: the ``at_rest`` joints still (the paper's task); ``"all"``: every joint moves.
    seconds : float
        Duration [s].
    center : array_like, optional
        Centre posture [rad] (default: the motion's).

    Returns
    -------
    gp_control.trajectories.JointSinusoid
        The motion.
    """
    from gp_control.trajectories import JointSinusoid

    A, f, q0, _ = motion(robot)
    if variant == "six":
        A[at_rest(robot)] = 0.0
    q0 = q0 if center is None else np.array(center, dtype=float)
    tr = JointSinusoid(q0, A, f, 0.0, duration=seconds)
    tr.validate(robot, horizon=seconds)
    return tr


def excitation_trajectory(robot, seconds: float):
    """A two-tone multi-sine unlike the test motion (other frequencies, phases and amplitudes).

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    seconds : float
        Duration [s].

    Returns
    -------
    gp_control.trajectories.JointSinusoid
        The excitation (validated against the robot's limits).
    """
    from gp_control.trajectories import JointSinusoid

    A, f, q0, _ = motion(robot)
    n = robot.n
    tr = JointSinusoid(q0, np.stack([0.5 * A + 0.1, 0.1 * A + 0.03]),
                       np.stack([0.7 * f + 0.1, 1.5 * f + 0.3]), np.stack([np.zeros(n), np.ones(n)]),
                       duration=seconds)
    tr.validate(robot, horizon=seconds)
    return tr


def default_hyperparameters(robot, model):
    """Hyperparameters without data, from the robot's limits.

    Inputs normalized by half their range (q by half the joint range, q̇ by the velocity limit, u by the
    acceleration the torque limit gives the nominal inertia at home), unit lengthscales; outputs scaled by a
    tenth of that acceleration, unit signal variance, noise variance 1e-3 (a correction of ~10 % of the
    capability, learned to ~3 %).

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    model : robots.NominalModel
        The nominal model (its inertia at home).

    Returns
    -------
    gp_control.gp.GPHyperparameters
        3n inputs, n outputs.
    """
    from gp_control.gp import GPHyperparameters

    n = robot.n
    m_ii = np.diag(model.mass_matrix(np.array(robot.q_home, float)))
    a_cap = np.asarray(robot.tau_max) / m_ii
    xo = np.concatenate([np.asarray(robot.q_center), np.zeros(2 * n)])
    xs = np.concatenate([0.5 * np.asarray(robot.q_range), np.asarray(robot.v_max), a_cap])
    return GPHyperparameters(np.ones((n, 3 * n)), np.ones(n), np.full(n, 1e-3), x_offset=xo, x_scale=xs,
                             y_offset=np.zeros(n), y_scale=0.1 * a_cap)


def scaled_hyperparameters(h, lengthscale: float = 1.0, noise: float = 1.0):
    """The same hyperparameters with the lengthscales and the noise variances scaled.

    Parameters
    ----------
    h : gp_control.gp.GPHyperparameters
        The hyperparameters.
    lengthscale : float, optional
        Factor on every lengthscale.
    noise : float, optional
        Factor on every noise variance.

    Returns
    -------
    gp_control.gp.GPHyperparameters
        A new set.
    """
    from gp_control.gp import GPHyperparameters

    return GPHyperparameters(h.lengthscale * lengthscale, h.signal_var, h.noise_var * noise, h.x_offset,
                             h.x_scale, h.y_offset, h.y_scale)
