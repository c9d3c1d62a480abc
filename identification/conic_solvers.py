"""The conic solvers of the consistent estimate: the chain tried in turn, their settings and the failure."""
from __future__ import annotations

import numpy as np

__all__ = ["SOLVERS", "SOLVER_OPTIONS", "SolverFailed", "solve_chain"]


#: Conic solvers tried in turn by :func:`consistent` (cvxpy names): an interior-point method first, then the
#: first-order splitting solver, which is less accurate but fails on other problems than the interior point does.
SOLVERS = ("CLARABEL", "SCS")
#: Settings per solver. SCS's defaults (Anderson acceleration, ε = 1e-4) return "optimal" points on these
#: problems whose fit is ~15× worse than Clarabel's or whose LMIs fail; without acceleration and with tight
#: tolerances its fit comes within ~20 % per joint of Clarabel's (noise-free WAM data), at ~10 s a problem.
SOLVER_OPTIONS = {"SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000, "acceleration_lookback": 0}}


class SolverFailed(RuntimeError):
    """Every solver of the chain failed on one stage of :func:`consistent`.

    Parameters
    ----------
    stage : int
        The stage that failed (1: the consistent fit).
    attempts : list of dict
        One ``{"stage", "solver", "status"}`` entry per solver tried, with the status or the error it raised.
    """

    def __init__(self, stage: int, attempts: list[dict]):
        self.stage, self.attempts = stage, attempts
        tried = "; ".join(f"{a['solver']}: {a['status']}" for a in attempts)
        super().__init__(f"consistent estimate, stage {stage}: every solver failed ({tried})")


def solve_chain(cp, problem, variable, solvers, stage: int, check) -> tuple[str | None, list[dict]]:
    """Solve ``problem`` with each solver in turn until one returns a point that ``check`` accepts.

    ``check(value)`` returns ``(point, None)`` for an acceptable point (possibly repaired) or ``(None, reason)``
    (checked independently of the solver, in numpy: an "optimal" answer of a first-order solver can violate
    the LMIs by its tolerance). The accepted point is left in ``variable.value``.

    Parameters
    ----------
    cp : module
        The cvxpy module.
    problem : cvxpy.Problem
        The problem.
    variable : cvxpy.Variable
        Its variable.
    solvers : sequence of str
        The cvxpy solver names, tried in turn.
    stage : int
        Recorded in each attempt.
    check : callable
        ``check(value) -> (point, None)`` or ``(None, reason)``.

    Returns
    -------
    solver : str or None
        The solver that succeeded (None if none did).
    attempts : list of dict
        One ``{"stage", "solver", "status"}`` entry per attempt: the status cvxpy reports, the error a solver
        raised (a ``SolverError`` on numerical trouble), or why its point was rejected.
    """
    attempts = []
    for name in solvers:
        try:
            problem.solve(solver=name, **SOLVER_OPTIONS.get(name, {}))
            status = problem.status
        except (cp.error.SolverError, ArithmeticError, ValueError) as exc:
            attempts.append({"stage": stage, "solver": name, "status": f"error: {str(exc).splitlines()[0]}"})
            continue
        value = variable.value
        if status not in ("optimal", "optimal_inaccurate") or value is None or not np.all(np.isfinite(value)):
            attempts.append({"stage": stage, "solver": name, "status": status})
            continue
        point, why = check(np.array(value))
        attempts.append({"stage": stage, "solver": name, "status": status if why is None else
                         f"{status}, rejected: {why}"})
        if why is None:
            variable.value = point
            return name, attempts
    return None, attempts
