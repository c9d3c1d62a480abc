"""SmoothTrapezoid: analytic derivatives vs finite differences, rest at the waypoints, cruise speed and peak
acceleration of the profile, synchronized joints, limit validation and bad input."""
import math

import numpy as np
import pytest

import robots
from gp_control.trajectories import SmoothTrapezoid, sample_grid
from gp_control.types import Reference
from tests.trajectories.test_basic_trajectories import _check_derivatives


def _traj():
    W = [[0.0, 1.0], [1.2, 0.4], [1.2, 0.4], [-0.3, 1.0]]
    return SmoothTrapezoid(W, [0.8, 1.5], 0.25, t_start=0.2, dwell=0.3, t_end=0.4)


def test_derivatives_match_finite_differences():
    """The acceleration ramps are C¹ (jerk 2π sin(2πτ)/T_b² vanishes at both ends), so the shared central-difference
    check holds with its tolerances across ramps, cruise, dwell and pause."""
    traj = _traj()
    _check_derivatives(traj, np.linspace(0.01, traj.duration - 0.01, 301))


def test_rest_at_waypoints_cruise_speed_and_peak_acceleration():
    traj = _traj()
    r = Reference(2)
    for t, q in ((0.0, [0.0, 1.0]), (traj.duration, [-0.3, 1.0])):
        traj.sample(t, r)
        assert np.allclose(r.q, q) and np.allclose(r.v, 0) and np.allclose(r.a, 0)
    for j, (s, T) in enumerate(zip(traj.segment_starts, traj.segment_durations)):
        traj.sample(s + T, r)
        assert np.allclose(r.q, traj.waypoints[j + 1]) and np.allclose(r.v, 0, atol=1e-12)
    # segment 1: joint 1 needs 1.2/0.8 = 1.5 s at v_max, joint 2 0.6/1.5 = 0.4 s: joint 1 cruises at v_max
    t = np.arange(0.0, traj.duration, 1e-4)
    _, V, A = sample_grid(traj, t)
    first = (t >= traj.segment_starts[0]) & (t <= traj.segment_starts[0] + traj.segment_durations[0])
    assert np.max(np.abs(V[first, 0])) == pytest.approx(0.8, rel=1e-9)
    assert np.max(np.abs(V[first, 1])) == pytest.approx(0.6 / 1.5 * 0.8 / (1.2 / 1.5), rel=1e-9)
    # peak acceleration of the sin² ramp = 2 V / T_b
    assert np.max(np.abs(A[first, 0])) == pytest.approx(2 * 0.8 / 0.25, rel=1e-6)
    # the joints start and stop together: the velocity ratio is constant along a segment
    moving = first & (np.abs(V[:, 0]) > 1e-3)
    assert np.allclose(V[moving, 1] / V[moving, 0], -0.6 / 1.2)
    # the pause (equal waypoints) is a rest
    assert traj.segment_durations[1] == pytest.approx(2 * 0.25)


def test_lecture_stroke_duration_and_limits():
    """160° at 50°/s with 0.4 s blends: T = T_b + 160/50 s = 3.6 s; inside the iiwa's limits on joints 2 and 4."""
    robot = robots.load("iiwa7")
    q0 = np.array(robot.q_home, float)
    q1 = q0.copy()
    q0[1], q1[1] = -math.radians(80), math.radians(80)
    traj = SmoothTrapezoid([q0, q1], math.radians(50), 0.4, t_start=0.5, t_end=1.0)
    assert traj.segment_durations[0] == pytest.approx(3.6)
    assert traj.duration == pytest.approx(5.1)
    traj.validate(robot)
    fast = SmoothTrapezoid([q0, q1], 3.0, 0.4)
    with pytest.raises(ValueError, match="velocity limit"):
        fast.validate(robot)


@pytest.mark.parametrize("kwargs, match", [
    (dict(waypoints=[[0.0]], v_max=1.0, t_blend=0.1), "at least 2 rows"),
    (dict(waypoints=[[0.0], [1.0]], v_max=0.0, t_blend=0.1), "v_max"),
    (dict(waypoints=[[0.0], [np.nan]], v_max=1.0, t_blend=0.1), "finite"),
    (dict(waypoints=[[0.0], [1.0]], v_max=1.0, t_blend=0.0), "t_blend"),
    (dict(waypoints=[[0.0], [1.0]], v_max=1.0, t_blend=0.1, dwell=-1.0), "dwell"),
])
def test_bad_input_is_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SmoothTrapezoid(**kwargs)
