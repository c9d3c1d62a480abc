import numpy as np
import pytest

import robots


@pytest.fixture(params=robots.SHIPPED)
def robot(request):
    return robots.load(request.param)


def random_state(robot, rng, margin=0.05, v_scale=1.0, a_scale=1.0):
    """A random (q, q̇, q̈) strictly inside the joint limits (MuJoCo's limit constraints stay inactive)."""
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    pad = margin * (hi - lo)
    q = rng.uniform(lo + pad, hi - pad)
    return q, v_scale * rng.standard_normal(robot.n), a_scale * rng.standard_normal(robot.n)
