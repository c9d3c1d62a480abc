"""Energy pumping on the exact frictionless pendubot: the nominal energy approaches E*, the torque bound holds.

The arm is simulated from the same (unperturbed) nominal model the law uses, without friction: RK4 on Pinocchio's
forward dynamics with the torque held over each 1 ms step. Then ``ΔE = τ₁ Δq₁`` over every step (passivity with a
held torque), and the law makes ``|E* − E|`` non-increasing.

Tolerances
----------
* ``PASSIVITY_TOL = 1e-7`` J: per-step mismatch of ``ΔE = τ₁ Δq₁`` and per-step growth of ``|E* − E|``; both are
  RK4 truncation error (O(dt⁵) per step) plus the sign changes of q̇₁ inside a step; observed ≤ 2e-8 J.
* ``CONVERGED = 1e-6``: ``|E* − E|`` relative to its initial value from 4 s on; observed ~2e-9.
"""
from __future__ import annotations

import numpy as np
import pytest

import robots
from gp_control.control import EnergyPumping
from gp_control.types import JointState, Reference

DT = 1e-3
PASSIVITY_TOL = 1e-7
CONVERGED = 1e-6


def _pendubot():
    robot = robots.load("pendubot")
    return robot, robots.NominalModel(robot)


def _simulate(model, ctrl, seconds, q0, v0):
    """RK4 with zero-order-hold torque; returns energy, q₁ and τ per step."""
    def f(x, tau):
        q, v = x[:2].copy(), x[2:].copy()
        return np.concatenate([v, model.forward_dynamics(q, v, tau, np.zeros(2))])

    x = np.concatenate([q0, v0])
    state, ref, tau = JointState(2), Reference(2), np.zeros(2)
    steps = int(round(seconds / DT))
    E, q1, T = np.empty(steps + 1), np.empty(steps + 1), np.empty((steps, 2))
    for k in range(steps):
        state.set(x[:2], x[2:])
        E[k], q1[k] = ctrl.energy(state.q, state.v), x[0]
        T[k] = ctrl.compute(k * DT, state, ref, tau)
        k1 = f(x, tau)
        k2 = f(x + 0.5 * DT * k1, tau)
        k3 = f(x + 0.5 * DT * k2, tau)
        k4 = f(x + DT * k3, tau)
        x = x + DT / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    E[steps], q1[steps] = ctrl.energy(x[:2].copy(), x[2:].copy()), x[0]
    return E, q1, T


@pytest.mark.parametrize("k_e, tau_max, saturates", [(0.5, 6.0, True), (2.0, 1.5, True), (0.1, 6.0, False)])
def test_energy_approaches_the_upright_energy_within_the_torque_bound(k_e, tau_max, saturates):
    robot, model = _pendubot()
    ctrl = EnergyPumping(model, k_e=k_e, tau_max=tau_max)
    up = np.array([np.pi, 0.0])
    np.testing.assert_allclose(ctrl.e_target, model.potential_energy(up) + model.kinetic_energy(up, np.zeros(2)))
    E, q1, T = _simulate(model, ctrl, 6.0, np.array([0.05, 0.0]), np.array([1.0, 0.0]))
    # passivity of the frictionless arm with a held torque: ΔE = τ₁ Δq₁ (the energy is the model's own)
    assert np.max(np.abs(np.diff(E) - T[:, 0] * np.diff(q1))) <= PASSIVITY_TOL
    gap = np.abs(ctrl.e_target - E)
    assert gap[0] > 1.0  # starts far below E* (hanging, slow)
    assert np.max(np.diff(gap)) <= PASSIVITY_TOL  # |E* − E| never grows
    assert np.max(gap[int(4.0 / DT):]) <= CONVERGED * gap[0]
    # torque: |τ₁| ≤ τ_max, the elbow is never driven, and the bound was (or was not) active
    assert np.all(np.abs(T[:, 0]) <= tau_max) and np.all(T[:, 1] == 0.0)
    assert bool(np.any(np.abs(T[:, 0]) == tau_max)) == saturates


def test_energy_pumping_validates_model_gains_and_state():
    robot, model = _pendubot()
    with pytest.raises(TypeError, match="NominalModel"):
        EnergyPumping(object())
    for bad in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="k_e"):
            EnergyPumping(model, k_e=bad)
        with pytest.raises(ValueError, match="tau_max"):
            EnergyPumping(model, tau_max=bad)
    ctrl = EnergyPumping(model)
    ref = Reference(2)
    for q, v, exc, name in (([np.nan, 0.0], [0.0, 0.0], ValueError, "state.q"),
                            ([0.0, 0.0], [0.0, np.inf], ValueError, "state.v"),
                            ([0.0, 0.0, 0.0], [0.0, 0.0], ValueError, "state.q")):
        state = JointState(2)
        state.q, state.v = np.array(q), np.array(v)
        out = np.full(2, 7.0)
        with pytest.raises(exc, match=name):
            ctrl.compute(0.0, state, ref, out)
        assert np.all(out == 7.0)  # validation precedes every write
