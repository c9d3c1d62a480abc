"""Where a result came from: package versions, the Python, the CPU and the BLAS library that computed it.

Every results folder records this block (``metrics.json`` → ``provenance``; a sweep's ``summary.json`` too), so a
number in a table can be traced to the environment that made it. The BLAS entry comes from threadpoolctl (the
library, its version, the kernel it selected for this CPU — e.g. OpenBLAS ``Haswell`` or ``SkylakeX`` — and its
thread count): the same code can round differently on another kernel, which is why the block exists.
"""
from __future__ import annotations

import platform
import sys
from importlib import metadata

__all__ = ["PACKAGES", "provenance", "cpu_model"]

#: The distributions whose versions every results folder records (import name in the comment where it differs).
PACKAGES = ("numpy", "scipy", "mujoco", "pin", "torch", "gpytorch", "cvxpy", "clarabel", "scs", "casadi",
            "control", "filterpy", "threadpoolctl", "gp-control")


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, ``platform.processor()`` elsewhere).

    Returns
    -------
    str
        The model name (``"unknown"`` when nothing reports one).
    """
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.lower().startswith(("model name", "hardware", "cpu model")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _blas() -> list[dict]:
    """threadpoolctl's view of the loaded BLAS/OpenMP libraries (numpy's and scipy's are loaded first)."""
    import numpy  # noqa: F401 - load the BLAS numpy links against
    import scipy.linalg  # noqa: F401 - and scipy's, which may be another copy
    from threadpoolctl import threadpool_info

    keep = ("user_api", "internal_api", "version", "architecture", "threading_layer", "num_threads", "prefix")
    return [{k: info.get(k) for k in keep if k in info} for info in threadpool_info()]


def provenance() -> dict:
    """The provenance block: versions of :data:`PACKAGES`, Python, platform, CPU, core count and BLAS.

    Returns
    -------
    dict
        ``packages`` (distribution -> version or None when not installed), ``python``, ``implementation``,
        ``platform``, ``machine``, ``cpu``, ``cpu_count`` and ``blas`` (one entry per loaded BLAS/OpenMP
        library: ``internal_api``, ``version``, ``architecture`` = the kernel, ``num_threads``, …).
    """
    import os

    return {
        "packages": {name: _version(name) for name in PACKAGES},
        "python": platform.python_version(),
        "implementation": sys.implementation.name,
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "blas": _blas(),
    }
