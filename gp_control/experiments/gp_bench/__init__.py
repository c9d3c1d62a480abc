"""``gpc bench gp``: the sparse online GP against GPyTorch on the iiwa's acceleration perturbation.

* :mod:`~gp_control.experiments.gp_bench.bench_setup` – :class:`Config`, the closed-loop data
  (:func:`make_data`) and the online GP's stream over it (:func:`run_online`);
* :mod:`~gp_control.experiments.gp_bench.gp_baselines` – the references: GPyTorch ExactGP and SGPR, the dense
  Cholesky posterior and GPyTorch's latency;
* :mod:`~gp_control.experiments.gp_bench.bench_studies` – the studies (each returns a dataclass) and :func:`run`;
* :mod:`~gp_control.experiments.gp_bench.bench_report` – the terminal report and the figure.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/gp_bench.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.

Source: D. Nguyen-Tuong, J. Peters, "Local Gaussian process regression for real-time model-based robot control" (the
protocol).
"""
from gp_control.experiments.gp_bench.bench_report import plot_bench, report
from gp_control.experiments.gp_bench.bench_setup import (DELAY, DESCRIPTION, DOCS, HELP, LATENCY_POINTS, NAME, Config,
                                                         make_data, run_online)
from gp_control.experiments.gp_bench.bench_studies import (BatchStudy, BenchData, LatencyStudy, OnlineStudy,
                                                           batch_study, gpytorch_latency_study, online_study, run,
                                                           setup)
from gp_control.experiments.gp_bench.gp_baselines import (exact_cholesky, gpytorch_exact, gpytorch_latency,
                                                          gpytorch_sgpr)

__all__ = ["NAME", "HELP", "DESCRIPTION", "DOCS", "LATENCY_POINTS", "DELAY", "Config", "make_data", "run_online",
           "gpytorch_exact", "exact_cholesky", "gpytorch_sgpr", "gpytorch_latency", "BenchData", "OnlineStudy",
           "BatchStudy", "LatencyStudy", "setup", "online_study", "batch_study", "gpytorch_latency_study", "run",
           "report", "plot_bench"]
