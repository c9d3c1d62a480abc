"""Solvers that fail soft: the LMI estimate's solver chain and scaling, and runs that complete when a solver fails.

Each solver is forced to fail by monkeypatching (cvxpy's ``Problem.solve``, scipy's SLSQP); the estimate or the
run must then go on with what is left and record what is missing, with the reason.
"""
from __future__ import annotations

import json

import cvxpy as cp
import numpy as np
import pytest

import identification as ident
from gp_control.cli import main

_solve = cp.Problem.solve


def _failing(names, budget=None):
    """A ``Problem.solve`` that raises cvxpy's SolverError for the solvers in ``names`` (for the first
    ``budget`` calls only, when given), as Clarabel does on a badly conditioned problem."""
    calls = {"n": 0}

    def solve(self, *args, solver=None, **kw):
        calls["n"] += 1
        if solver in names and (budget is None or calls["n"] <= budget):
            raise cp.error.SolverError(f"Solver '{solver}' failed (forced by the test)")
        return _solve(self, *args, solver=solver, **kw)

    return solve


@pytest.fixture(scope="module")
def wam_equations(wam, wam_run):
    eq = ident.equations(wam.obs, wam_run[0], counts_per_rev=wam.robot.counts_per_rev)
    return wam.base.columns(eq.W), eq.y


@pytest.mark.slow
def test_chain_falls_back_to_scs_and_records_which_solver_made_the_estimate(wam, wam_equations, monkeypatch):
    W, y = wam_equations
    ref = ident.consistent(wam.obs, wam.base, W, y, wam.prior)
    assert ref.info["stage1_solver"] == "CLARABEL"
    monkeypatch.setattr(cp.Problem, "solve", _failing({"CLARABEL"}))
    est = ident.consistent(wam.obs, wam.base, W, y, wam.prior)
    assert est.info["stage1_solver"] == "SCS"
    tried = [(a["stage"], a["solver"]) for a in est.info["attempts"]]
    assert tried[:2] == [(1, "CLARABEL"), (1, "SCS")]
    assert est.info["attempts"][0]["status"].startswith("error: Solver 'CLARABEL' failed")
    # a first-order solver's estimate: physically consistent (checked here in numpy, not by the solver), and a
    # real fit: far better than the CAD prior's, though coarser than the interior point's (measured 3-10x the
    # residual on these encoder data: the chain's last resort, and the record says which solver made it)
    assert min(ident.lmi_margins(wam.obs, est.theta)["pseudo_inertia_min_eig"]) >= 0
    prior_rms = np.sqrt(np.mean((y - W @ wam.base.from_standard(wam.prior)).reshape(-1, wam.robot.n) ** 2, axis=0))
    assert np.all(est.residual_rms < 0.5 * prior_rms), (est.residual_rms, prior_rms)
    assert np.all(est.residual_rms >= ref.residual_rms * (1 - 1e-6))   # Clarabel's is the optimum


def test_every_solver_failing_raises_solver_failed_with_each_attempt(wam, wam_equations, monkeypatch):
    W, y = wam_equations
    monkeypatch.setattr(cp.Problem, "solve", _failing({"CLARABEL", "SCS"}))
    with pytest.raises(ident.SolverFailed) as err:
        ident.consistent(wam.obs, wam.base, W, y, wam.prior)
    assert err.value.stage == 1 and [a["solver"] for a in err.value.attempts] == ["CLARABEL", "SCS"]
    assert "CLARABEL: error" in str(err.value) and "SCS: error" in str(err.value)
    with pytest.raises(ValueError, match="solvers must be"):
        ident.consistent(wam.obs, wam.base, W, y, wam.prior, solvers=())


def test_the_solver_sees_numbers_near_one(wam, wam_equations, monkeypatch):
    """Scaled variables, LMIs and objectives: every entry of the conic data Clarabel receives is at most ~1,
    although the raw torques, regressor columns and inertias span orders of magnitude."""
    W, y = wam_equations
    problems = []

    def spy(self, *args, **kw):
        problems.append(self)
        return _solve(self, *args, **kw)

    monkeypatch.setattr(cp.Problem, "solve", spy)
    ident.consistent(wam.obs, wam.base, W, y, wam.prior)
    assert len(problems) == 2                              # stage 1 and stage 2, each solved once
    assert np.abs(W).max() / np.abs(W[W != 0]).min() > 1e6   # the raw data are not near one
    for prob in problems:
        data = prob.get_problem_data("CLARABEL")[0]
        for k in ("A", "b", "c"):
            v = data[k].data if hasattr(data[k], "data") else np.asarray(data[k])
            assert np.abs(v).max() <= 10.0, (k, np.abs(v).max())


def _run_cli(tmp_path, argv, capsys):
    out = tmp_path / "run"
    rc = main([*argv, "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    return rc, json.loads((out / "metrics.json").read_text()), err


SMALL = ["run", "identification", "--robots", "wam4", "--excitations", "cosine0,fourier_opt", "--tests",
         "fourier_opt", "--excitation-seconds", "3", "--test-seconds", "1", "--heldout-seconds", "3",
         "--maxiter", "2", "--no-smoother-sweep"]


@pytest.mark.slow
def test_identification_completes_when_one_estimate_fails_on_every_solver(tmp_path, monkeypatch, capsys):
    # the first two solves are the first estimate's stage 1 (cosine0) on Clarabel and SCS: both fail
    monkeypatch.setattr(cp.Problem, "solve", _failing({"CLARABEL", "SCS"}, budget=2))
    rc, m, err = _run_cli(tmp_path, SMALL, capsys)
    assert rc == 0 and m["complete"] is True
    assert [f["what"] for f in m["failures"]] == ["wam4: consistent estimate from cosine0"]
    assert [a["solver"] for a in m["failures"][0]["attempts"]] == ["CLARABEL", "SCS"]
    r = m["robots"]["wam4"]
    assert set(r["tracking_mse"]) == {"fourier_opt"}          # cosine0's model is missing, the rest is there
    assert r["excitations"]["fourier_opt"]["consistent_info"]["stage1_solver"] == "CLARABEL"
    assert all(np.isfinite(r["torque_nmse_heldout"]))
    assert "gpc: warning: 1 sub-problem(s) failed" in err and "cosine0" in err


@pytest.mark.slow
def test_identification_completes_when_slsqp_fails(tmp_path, monkeypatch, capsys):
    import scipy.optimize

    real = scipy.optimize.minimize

    def broken(fun, x0, *args, method=None, **kw):
        if method == "SLSQP":
            res = real(fun, x0, *args, method=method, **{**kw, "options": {"maxiter": 1}})
            res.x = np.full_like(res.x, np.nan)                 # what a diverged SLSQP hands back
            return res
        return real(fun, x0, *args, method=method, **kw)

    monkeypatch.setattr(scipy.optimize, "minimize", broken)
    rc, m, err = _run_cli(tmp_path, SMALL, capsys)
    assert rc == 0 and m["complete"] is True
    assert m["robots"] == {} and "non-finite coefficients" in m["failed_robots"]["wam4"]
    assert m["failures"][0]["what"].startswith("wam4: every metric")
    assert "gpc: warning" in err
