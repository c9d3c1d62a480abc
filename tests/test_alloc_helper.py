"""The shared allocation probe still sees real allocations made by project code (it only filters other code)."""
import numpy as np

import robots
from robots.friction import FrictionKernel
from tests.alloc import step_memory


def test_probe_detects_project_allocations_and_passes_in_place_code():
    params = robots.load("iiwa7").friction
    v = np.linspace(-1, 1, 7)
    kept = []
    growth, _ = step_memory(lambda k: kept.append(robots.friction_torque(params, v)), 200, warmup=0)
    assert growth >= 200 * 7 * 8  # 200 result arrays allocated in robots/friction.py and kept alive
    kernel, out = FrictionKernel(params), np.zeros(7)
    growth, peak = step_memory(lambda k: kernel(v, out), 1000)
    assert abs(growth) < 256 and peak < 1024


def test_least_peak_over_windows_still_sees_a_transient_of_every_step():
    """repeats > 1 reports the smallest window peak; a temporary that every step makes and frees is in each."""
    _, peak = step_memory(lambda k: np.zeros(1000).sum(), 50, warmup=2, repeats=3)
    assert peak >= 1000 * 8
