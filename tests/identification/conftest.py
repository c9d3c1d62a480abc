"""Shared fixtures: the WAM's observation model and short sliding-mode exploration runs on the plant."""
from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import identification as ident
import robots
from ident_helpers import explore
from tests.published import swevers_wam


@pytest.fixture(autouse=True)
def _one_blas_thread():
    with threadpool_limits(1):      # small dense algebra: a multi-threaded BLAS is far slower on 2 shared cores
        yield


class Setup:
    def __init__(self, name: str, stribeck: bool = False):
        self.robot = robots.load(name)
        self.exact = robots.NominalModel(self.robot)
        self.cad = self.exact.perturbed(0.2, 0)
        self.obs = ident.ObservationModel(self.exact, stribeck=stribeck)
        self.base = ident.BaseParameters(self.obs)
        self.theta = self.obs.parameters()
        self.beta = self.base.from_standard(self.theta)
        self.prior = self.obs.parameters(self.cad, robots.FrictionParams.zero(self.robot.n))


@pytest.fixture(scope="session")
def wam():
    return Setup("wam4")


@pytest.fixture(scope="session")
def wam_stribeck():
    return Setup("wam4", stribeck=True)


@pytest.fixture(scope="session")
def wam_run(wam):
    """6 s along the thesis' Fourier series (identification data) and 4 s on cosine class 1 (held out)."""
    from gp_control.trajectories import CosineExcitation, FourierSeries

    rec = explore(wam.robot, wam.cad, swevers_wam(), 6.0)
    held = explore(wam.robot, wam.cad, CosineExcitation.thesis_class(1, wam.robot), 4.0, seed=1)
    return rec, held
