"""A fast experiment of the standard shape for the sweep tests: its metrics are known functions of the config,
so aggregation can be checked against numbers computed independently; it can sleep (to be killed mid-sweep)
and fail on request."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param
from gp_control.experiments.results import Results

NAME = "fake"
HELP = "test double of an experiment"


@dataclass(frozen=True)
class Config(ExperimentConfig):
    method: str = param("a", "method", choices=("a", "b", "c"))
    noise: float = param(0.0, "fault magnitude", unit="N·m", lo=0.0)
    delay: int = param(0, "a second fault", unit="steps", lo=0)
    scale: float = param(1.0, "scale of the error", lo=0.0)
    sleep: float = param(0.0, "wall time to spend", unit="s", lo=0.0, hi=60.0)
    fail: bool = param(False, "raise inside run")
    label: str = param("x", "free text (naming tests)")


def error_of(c: Config) -> float:
    """The metric 'err' [rad]: a deterministic function of the config (seeded draw, a BLAS product)."""
    rng = np.random.default_rng(c.seed)
    a = rng.standard_normal((40, 40))
    base = {"a": 1.0, "b": 2.0, "c": 3.0}[c.method]
    return float(c.scale * (base + c.noise + 0.1 * c.delay) + 1e-3 * np.trace(a @ a.T) / 40)


def run(config: Config, progress: bool = False) -> Results:
    if config.sleep:
        time.sleep(config.sleep)
    if config.fail:
        raise RuntimeError(f"cell asked to fail (method={config.method}, seed={config.seed})")
    err = error_of(config)
    return Results(metrics={"err": err, "caught": err < 2.5, "per_joint": [err, 2 * err], "tag": "x",
                            "nan_metric": float("nan")},
                   units={"err": "rad"})


def report(results) -> str:
    return f"err = {results.metrics['err']:.3f}"
