"""One way to measure what a step path allocates, shared by every "no allocation in the step path" test.

Net growth counts only allocations made from the project's own source files (numpy buffers are attributed to
the project line that asked for them). Without the filter, allocations of other threads — pytest-xdist's I/O
thread among them — land in the window and show up as phantom growth. The transient peak cannot be filtered by
frame. With ``repeats > 1`` it is measured over that many consecutive windows of ``steps`` calls and the smallest
is reported: the step path's own peak is the same in every window, another thread's allocation lands in one of
them at random (it pushed a 4 KB bound to 4371 B once under load), so the minimum is the step path's peak without
that noise. The calls go on counting (k = 0 … repeats·steps − 1), so ``step`` must accept every such k.
"""
from __future__ import annotations

import os
import tracemalloc

import gp_control
import identification
import robots

_PROJECT = [os.path.dirname(m.__file__) for m in (gp_control, identification, robots)]
FILTERS = [tracemalloc.Filter(True, os.path.join(d, "*")) for d in _PROJECT]


def step_memory(step, steps: int = 1000, warmup: int = 20, repeats: int = 1) -> tuple[int, int]:
    """Call ``step(k)`` ``warmup`` times, then measure ``steps`` calls: (net growth [B] in project code over the
    first window, smallest transient peak [B] over ``repeats`` windows of ``steps`` calls)."""
    for k in range(warmup):
        step(k)
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot().filter_traces(FILTERS)
        base, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for k in range(steps):
            step(k)
        _, peak = tracemalloc.get_traced_memory()
        after = tracemalloc.take_snapshot().filter_traces(FILTERS)
        peaks = [peak - base]
        for r in range(1, repeats):
            base, _ = tracemalloc.get_traced_memory()
            tracemalloc.reset_peak()
            for k in range(r * steps, (r + 1) * steps):
                step(k)
            peaks.append(tracemalloc.get_traced_memory()[1] - base)
    finally:
        tracemalloc.stop()
    growth = sum(s.size_diff for s in after.compare_to(before, "filename"))
    return growth, min(peaks)
