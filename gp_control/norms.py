"""Root mean square and the RMS of a vector signal: the one implementation, in the bottom layer.

Every layer may use it (the estimators' error metrics, identification's residuals, the experiments' tracking
metrics); ``gp_control.experiments.metrics`` re-exports both names, the import path the experiments use.

.. math:: \\mathrm{rms}(x) = \\sqrt{\\tfrac{1}{N}\\textstyle\\sum_k x_k^2}, \\qquad
          \\mathrm{rms\\_norm}(e) = \\sqrt{\\tfrac{1}{T}\\textstyle\\sum_t \\lVert e_t \\rVert^2}
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["rms", "rms_norm"]


def rms(x, axis=None) -> np.ndarray | float:
    """Root mean square along ``axis``.

    Parameters
    ----------
    x : array_like
        The values.
    axis : int, optional
        Axis (default: all entries).

    Returns
    -------
    numpy.ndarray or float
        The RMS sqrt(mean(x²)).
    """
    x = np.asarray(x, dtype=float)
    return np.sqrt(np.mean(x * x, axis=axis))


def rms_norm(e) -> float:
    """RMS norm sqrt(mean_t ‖e_t‖²) of an array (steps, n).

    Parameters
    ----------
    e : array_like
        Errors, shape ``(steps, n)``.

    Returns
    -------
    float
        The RMS of the row norms (NaN for no rows).
    """
    e = np.asarray(e, dtype=float)
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1)))) if e.size else math.nan
