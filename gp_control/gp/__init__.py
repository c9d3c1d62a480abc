"""Sparse online Gaussian processes for learning the model error of a manipulator, one GP per joint.

* :mod:`~gp_control.gp.kernels` – the covariance functions, written once (:class:`StationaryKernel`, :data:`SE`):
  pure functions into caller buffers, used by every path below.
* :class:`GPHyperparameters` – frozen SE-ARD kernel, noise and normalization (the structure).
* :func:`fit_hyperparameters` – type-II maximum likelihood with GPyTorch on a batch (outside the control step).
* :class:`SparseOnlineGP` – the working memory and the O(M²) numpy step path: ``predict(x, mean_out, var_out)``,
  ``update(x, y)``, ``reset()``, ``refactorize()``, ``save``/``load``.
* :mod:`~gp_control.gp.gpytorch_reference` – the GPyTorch peers (exact GP, batch, SGPR) and a numpy DTC posterior, the
  references of the tests and the benchmark (torch imported on use).

Sources: Csató & Opper, "Sparse on-line Gaussian processes", Neural Computation 14(3), 2002; Nguyen-Tuong & Peters,
"Incremental Sparsification for Real-time Online Model Learning", AISTATS 2010; Van Vaerenbergh, Lázaro-Gredilla &
Santamaría, "Kernel recursive least-squares tracker for time-varying regression", IEEE TNNLS 23(8), 2012;
Quiñonero-Candela & Rasmussen, "A unifying view of sparse approximate Gaussian process regression", JMLR 2005.
"""
from gp_control.gp import kernels
from gp_control.gp.hyperparameters import GPHyperparameters, fit_hyperparameters, normalization_from_data
from gp_control.gp.kernels import SE, StationaryKernel
from gp_control.gp.online import SparseOnlineGP

__all__ = ["GPHyperparameters", "fit_hyperparameters", "normalization_from_data", "SparseOnlineGP",
           "StationaryKernel", "SE", "kernels"]
