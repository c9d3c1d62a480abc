"""Importing the learners does not load CasADi (issue 19): only a planner, or a correction's CasADi path, does."""
import subprocess
import sys

import pytest


def _loaded(code: str) -> str:
    """Run ``code`` in a fresh interpreter and return what it prints."""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    return proc.stdout.strip()


def test_import_learning_does_not_load_casadi():
    code = ("import sys, gp_control.learning, gp_control.learning.corrections, gp_control.learning.acceleration; "
            "print('casadi' in sys.modules)")
    assert _loaded(code) == "False"


@pytest.mark.parametrize("code", [
    "import sys, gp_control.planning; print('casadi' in sys.modules)",
    ("import sys, numpy as np; from gp_control.learning.corrections import passive_basis; import casadi; "
     "print(passive_basis(casadi.SX.sym('x', 5), 0.05, casadi).shape == (8, 1))"),
])
def test_the_planner_and_the_casadi_path_still_work(code):
    """The check above can fail: the planner does load CasADi, and the CasADi basis still builds."""
    assert _loaded(code) == "True"
