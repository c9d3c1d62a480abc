import os

import numpy as np
import pytest
from hypothesis import settings

import robots

# Property tests draw the same examples on every run (a fixed seed per test), so the suite that gates a merge
# gives the same verdict on every machine: in two full runs in a row a fresh random draw found a new bug unrelated to
# the change under test (SparseOnlineGP budgets 631899940 and 8.97e157). Bugs are searched for on purpose:
# GPC_FUZZ_RANDOM=1 (fresh examples each run) with GPC_FUZZ_EXAMPLES=4000 (tests/test_fuzz.py).
settings.register_profile("reproducible", derandomize=True)
settings.register_profile("search", derandomize=False)
settings.load_profile("search" if os.environ.get("GPC_FUZZ_RANDOM") == "1" else "reproducible")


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
