"""One way to measure what a step path allocates, shared by every "no allocation in the step path" test.

Net growth counts only allocations made from the project's own source files (numpy buffers are attributed to
the project line that asked for them). Without the filter, allocations of other threads — pytest-xdist's I/O
thread among them — land in the window and show up as phantom growth. The transient peak cannot be filtered
and is reported as traced; bounds on it must leave room for a few hundred bytes of such noise.
"""
from __future__ import annotations

import os
import tracemalloc

import gp_control
import identification
import robots

_PROJECT = [os.path.dirname(m.__file__) for m in (gp_control, identification, robots)]
_FILTERS = [tracemalloc.Filter(True, os.path.join(d, "*")) for d in _PROJECT]


def step_memory(step, steps: int = 1000, warmup: int = 20) -> tuple[int, int]:
    """Call ``step(k)`` ``warmup`` times, then measure ``steps`` calls: (net growth [B] in project code, peak [B])."""
    for k in range(warmup):
        step(k)
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot().filter_traces(_FILTERS)
        base, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for k in range(steps):
            step(k)
        _, peak = tracemalloc.get_traced_memory()
        after = tracemalloc.take_snapshot().filter_traces(_FILTERS)
    finally:
        tracemalloc.stop()
    growth = sum(s.size_diff for s in after.compare_to(before, "filename"))
    return growth, peak - base
