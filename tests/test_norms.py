"""gp_control.norms: RMS against an independent formula (the Euclidean norm), one implementation re-exported."""
import math

import numpy as np

from gp_control import norms
from gp_control.experiments import metrics


def test_rms_is_the_euclidean_norm_over_the_square_root_of_the_count():
    x = np.random.default_rng(0).standard_normal((50, 3))
    assert math.isclose(norms.rms(x), np.linalg.norm(x) / math.sqrt(x.size), rel_tol=1e-14)
    np.testing.assert_allclose(norms.rms(x, axis=0), np.linalg.norm(x, axis=0) / math.sqrt(50), rtol=1e-14)
    assert math.isclose(norms.rms_norm(x), math.sqrt(np.mean(np.linalg.norm(x, axis=1) ** 2)), rel_tol=1e-14)
    assert norms.rms([3.0, -3.0]) == 3.0 and math.isnan(norms.rms_norm(np.zeros((0, 3))))


def test_the_experiments_import_path_is_the_same_function():
    assert metrics.rms is norms.rms and metrics.rms_norm is norms.rms_norm
