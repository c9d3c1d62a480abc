"""One BLAS thread for the GP tests: the step path is level-2 BLAS on small matrices, where OpenBLAS threads only
add spinning and, with ``pytest -n 2`` on two cores, oversubscription (it slowed these tests down 5x)."""
import pytest
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True)
def _one_blas_thread():
    with threadpool_limits(1):
        yield
