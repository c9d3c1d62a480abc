"""Collocated PFL, LQR balancing and the cost-to-go switch on the Pendubot.

* PFL on the exact model (frictionless plant, exact state) makes the active joint follow a reference within 1e-3 rad
  while the passive joint swings freely;
* the LQR holds the top against a push on the plant with friction (perturbed nominal model, encoder-only state);
  without the virtual passive damping it does not (passive-joint Coulomb friction, even on the exact model);
* with the passive joint stuck, the LQR falls and the stick-slip law holds;
* the switch latches on the cost-to-go; the step path does not allocate.
"""
import math

import numpy as np
import pytest

import robots
from gp_control.control.pfl import (CollocatedPFL, CostToGoSwitch, LQRBalance, TrackActive, lqr, pfl_terms,
                                    switching_level)
from gp_control.estimation import kalman_for_plant
from gp_control.experiments.runner import simulate
from gp_control.planning import AccelerationModel, PlanarTwoLink, goal_state, wrap_angle
from gp_control.types import JointState, Reference
from tests.alloc import step_memory


class _ActiveSine:
    """q_a,d = 0.8 sin(3t) (1 − cos t)/2 … smooth from rest; the passive entries are ignored by the law."""

    n, duration = 2, 3.0

    def sample(self, t, out):
        s, ds, dds = 0.5 * (1 - math.cos(2 * t)), math.sin(2 * t), 2 * math.cos(2 * t)
        f, df, ddf = 0.8 * math.sin(3 * t), 2.4 * math.cos(3 * t), -7.2 * math.sin(3 * t)
        out.q[:] = (f * s, 0.0)
        out.v[:] = (df * s + f * ds, 0.0)
        out.a[:] = (ddf * s + 2 * df * ds + f * dds, 0.0)
        return out


def test_pfl_tracks_active_joint_on_exact_model():
    robot = robots.load("pendubot")
    plant = robots.Plant(robot, friction=None)
    ctrl = CollocatedPFL(robots.NominalModel(robot), TrackActive(1600.0, 80.0))
    rec = simulate(plant, ctrl, _ActiveSine(), 3.0, estimator="truth")
    assert np.abs(rec.q[:, 0] - rec.q_d[:, 0]).max() <= 1e-3
    assert np.abs(rec.q[:, 1]).max() > 0.1                  # the passive joint really moved (coupling)


def _lqr_for(model, maneuver, damping):
    am = AccelerationModel(PlanarTwoLink.from_model(model))
    goal = goal_state(maneuver)
    A, B = am.linearize(goal)
    A[3, 3] -= damping / model.mass_matrix(goal[:2])[1, 1]
    K, P = lqr(A, B, np.diag([10.0, 10.0, 1.0, 1.0]), np.array([[1e-3]]))
    return K, P, goal


class _Goal:
    n, duration = 2, 1.0

    def __init__(self, q):
        self.q = q

    def sample(self, t, out):
        out.q[:] = self.q
        out.v[:] = 0.0
        out.a[:] = 0.0
        return out


def _push(dv):
    def fn(plant):
        plant.data.qvel[1] += dv                                # an impulse on the passive link (test only)
    return fn


@pytest.mark.parametrize("maneuver,damping", [("up-up", 2.0), ("down-up", 0.0)])
def test_lqr_holds_top_against_push(maneuver, damping):
    """C.1 plant with friction, nominal model ±20 % (seed 0), Kalman state: a 0.2 rad/s push on the passive link
    at t = 0.5 s is rejected: the angles never leave the goal by more than the experiment's hold tolerance
    (0.3 rad) and end within 0.15 rad (friction leaves a slowly creeping offset: the LQR has no integral action)."""
    robot = robots.load("pendubot")
    model = robots.NominalModel(robot).perturbed(0.2, 0)
    K, _, goal = _lqr_for(model, maneuver, damping)
    plant = robots.Plant(robot)
    rec = simulate(plant, CollocatedPFL(model, LQRBalance(K, goal[:2])), _Goal(goal[:2]), 3.0,
                   estimator=kalman_for_plant(plant, 1e5), q0=goal[:2], v0=np.zeros(2), events=[(0.5, _push(0.2))])
    dev = np.abs(wrap_angle(rec.q - goal[:2]))
    assert dev[500:700, 1].max() > 0.005                    # the push was felt
    assert dev.max() <= 0.3 and dev[-1000:].max() <= 0.15


def test_up_up_lqr_without_damping_loses_the_top_to_passive_friction():
    """The reason for the virtual damping: exact model, exact state, friction plant, 0.02 rad offset -> falls."""
    robot = robots.load("pendubot")
    model = robots.NominalModel(robot)
    K, _, goal = _lqr_for(model, "up-up", 0.0)
    plant = robots.Plant(robot)
    rec = simulate(plant, CollocatedPFL(model, LQRBalance(K, goal[:2])), _Goal(goal[:2]), 3.0, estimator="truth",
                   q0=goal[:2] + np.array([0.0, 0.02]), v0=np.zeros(2))
    assert np.abs(wrap_angle(rec.q[-1000:] - goal[:2])).max() > 0.5


def test_scalar_lqr_matches_riccati_closed_form():
    """ẋ = a x + b u, cost q x² + r u²: P = r (a + sqrt(a² + b² q / r)) / b²."""
    a, b, q, r = 2.0, 3.0, 5.0, 0.7
    K, P = lqr([[a]], [[b]], [[q]], [[r]])
    p = r * (a + math.sqrt(a * a + b * b * q / r)) / (b * b)
    assert abs(P[0, 0] - p) <= 1e-12 * p and abs(K[0, 0] - b * p / r) <= 1e-12 * b * p / r


def test_switching_level_bounds_the_linear_command():
    rng = np.random.default_rng(0)
    model = robots.NominalModel(robots.load("pendubot"))
    K, P, _ = _lqr_for(model, "up-up", 0.0)
    rho = switching_level(K, P, 100.0)
    L = np.linalg.cholesky(np.linalg.inv(P))
    for _ in range(200):                                     # points on the boundary x̃ᵀPx̃ = ρ
        z = rng.normal(size=4)
        x = math.sqrt(rho) * L @ (z / np.linalg.norm(z))
        assert abs(float((K @ x)[0])) <= 100.0 * (1 + 1e-9)


def test_switch_latches_and_reports_mode():
    model = robots.NominalModel(robots.load("pendubot"))
    K, P, goal = _lqr_for(model, "up-up", 0.0)
    sw = CostToGoSwitch(CollocatedPFL(model, TrackActive(100.0, 20.0)), CollocatedPFL(model, LQRBalance(K, goal[:2])),
                        P, 1.0, goal[:2])
    s, ref, out = JointState(2), Reference(2), np.zeros(2)
    s.q[:] = (0.0, 0.0)
    sw.compute(0.0, s, ref, out)
    assert sw.switched_at is None and sw.outputs["mode"][0] == 0.0
    s.q[:] = goal[:2] + 1e-3
    sw.compute(0.1, s, ref, out)
    assert sw.switched_at == 0.1 and sw.outputs["mode"][0] == 1.0
    s.q[:] = (0.0, 0.0)                                     # far again: stays on the LQR
    sw.compute(0.2, s, ref, out)
    assert sw.outputs["mode"][0] == 1.0
    sw.reset()
    assert sw.switched_at is None


def test_pfl_rejects_bad_input_and_allocates_nothing():
    model = robots.NominalModel(robots.load("pendubot"))
    ctrl = CollocatedPFL(model, TrackActive(100.0, 20.0))
    s, ref, out = JointState(2), Reference(2), np.zeros(2)
    s.q[0] = np.nan
    with pytest.raises(ValueError, match="state.q"):
        ctrl.compute(0.0, s, ref, out)
    s.q[0] = 0.1
    growth, _ = step_memory(lambda k: ctrl.compute(k * 1e-3, s, ref, out))
    assert growth <= 512
    M, h = np.zeros((2, 2)), np.zeros(2)
    Mbar, nbar = pfl_terms(model, s.q, s.v, 0, M, h)
    tau = np.array([Mbar * 3.0 + nbar, 0.0])                 # τ = M̄ w + n̄ gives q̈_a = w (Pinocchio ABA)
    assert abs(model.forward_dynamics(s.q, s.v, tau)[0] - 3.0) <= 1e-9


def test_stick_slip_law_holds_a_stuck_passive_joint_where_the_lqr_falls():
    """Why StickSlipBalance exists. Exact model, friction plant without joint stops, Kalman state; the arm at rest
    at (π − δ, δ), δ = 0.1 rad: link 2 upright, link 1 tilted, the passive joint stuck by its static friction.
    The up-up LQR gain destabilizes this stuck mode (pole > 0) and the arm falls (> 1 rad away); the locked-body
    law holds link 2 upright and the arm stays within 0.02 rad of where it stuck."""
    from gp_control.control.pfl import StickSlipBalance, stuck_mode_poles

    robot = robots.load("pendubot")
    model = robots.NominalModel(robot)
    K, _, goal = _lqr_for(model, "up-up", 0.0)
    A_l, B_l = AccelerationModel(PlanarTwoLink.from_model(model)).locked_linearization(goal)
    assert stuck_mode_poles(A_l, B_l, K).real.max() > 10.0
    q0 = goal[:2] + np.array([-0.1, 0.1])
    devs = {}
    for name, law in (("lqr", LQRBalance(K, goal[:2])), ("stick-slip", StickSlipBalance(K, goal[:2], model))):
        plant = robots.Plant(robot, joint_limits=False)
        rec = simulate(plant, CollocatedPFL(model, law), _Goal(goal[:2]), 3.0,
                       estimator=kalman_for_plant(plant, 1e5), q0=q0, v0=np.zeros(2))
        devs[name] = np.abs(wrap_angle(rec.q - q0)).max()
    assert devs["lqr"] > 1.0
    assert devs["stick-slip"] <= 0.02


# ------------------------------------------------------------------------------------------ dithered balancing
def _pfl_with_damped_passive(model, x, w, k):
    """ẋ of the exact arm under τ_a = M̄ w + n̄ (Pinocchio) with a viscous damping k on the passive joint."""
    q, v = x[:2], x[2:]
    M, h = np.zeros((2, 2)), np.zeros(2)
    Mbar, nbar = pfl_terms(model, q, v, 0, M, h)
    return np.concatenate([v, model.forward_dynamics(q, v, np.array([Mbar * w + nbar, -k * v[1]]))])


@pytest.mark.parametrize("maneuver", ["up-up", "down-up"])
@pytest.mark.parametrize("k", [0.0, 0.07, 0.5])
def test_passive_damping_linearization_matches_pinocchio(maneuver, k):
    """with_passive_damping on the planner's CasADi linearization = the central-difference Jacobian of the
    Pinocchio dynamics under the PFL with a damping the PFL does not know (two engines)."""
    from gp_control.control.pfl import with_passive_damping

    model = robots.NominalModel(robots.load("pendubot"))
    am = AccelerationModel(PlanarTwoLink.from_model(model))
    goal = goal_state(maneuver)
    A, _ = am.linearize(goal)
    Ak = with_passive_damping(A, model.mass_matrix(goal[:2]), k)
    h = 1e-6
    J = np.column_stack([(_pfl_with_damped_passive(model, goal + h * e, 0.0, k)
                          - _pfl_with_damped_passive(model, goal - h * e, 0.0, k)) / (2 * h) for e in np.eye(4)])
    np.testing.assert_allclose(Ak, J, atol=1e-6 * np.abs(J).max())
    if k > 0:
        assert abs(Ak[2, 3] - A[2, 3]) > 0.1 * k              # the damping reaches the active row too


def test_up_up_loses_controllability_at_the_critical_passive_damping():
    """At k* the PBH rank test fails (an eigenvalue λ of A with [λI − A, B] rank-deficient), not at k*/2 or 2k*;
    an LQR gain designed below k* changes sign above it (why no one linear law holds a dry-friction joint)."""
    from gp_control.control.pfl import critical_passive_damping, with_passive_damping

    model = robots.NominalModel(robots.load("pendubot"))
    am = AccelerationModel(PlanarTwoLink.from_model(model))
    goal = goal_state("up-up")
    A, B = am.linearize(goal)
    M = model.mass_matrix(goal[:2])
    ks = critical_passive_damping(A, B, M)
    assert 0.05 < ks < 0.5

    def pbh(k):
        Ak = with_passive_damping(A, M, k)
        return min(np.linalg.svd(np.hstack([lam * np.eye(4) - Ak, B]), compute_uv=False)[-1]
                   for lam in np.linalg.eigvals(Ak))

    assert pbh(ks) < 1e-8 and pbh(0.5 * ks) > 1e-3 and pbh(2 * ks) > 1e-3
    Q, R = np.diag([10.0, 10.0, 1.0, 1.0]), np.array([[1e-2]])
    K_lo, _ = lqr(with_passive_damping(A, M, 0.5 * ks), B, Q, R)
    K_hi, _ = lqr(with_passive_damping(A, M, 2 * ks), B, Q, R)
    assert np.all(np.sign(K_lo) == -np.sign(K_hi))


def test_dither_design_gives_the_asked_passive_velocity_amplitude():
    """MuJoCo, frictionless, exact model and state, at rest at down-down (a stable passive joint, natural frequency
    ≈ 5.5 rad/s ≪ ω): the PFL with w = the ramped dither alone moves the passive joint at the asked velocity
    amplitude v_d (Fourier projection on sin/cos ωt over the last 10 periods), within 3 %."""
    from gp_control.control.pfl import DitheredBalance, dither_design

    robot = robots.load("pendubot")
    model = robots.NominalModel(robot)
    down = np.zeros(2)
    f, vd = 10.0, 1.5
    amp, k_eff = dither_design(model.mass_matrix(down), f, vd, 0.035, 0.06)
    assert abs(k_eff - (0.035 + 2 * 0.06 / (math.pi * vd))) < 1e-12
    law = DitheredBalance(np.zeros(4), down, amp, f)
    rec = simulate(robots.Plant(robot, friction=None, joint_limits=False), CollocatedPFL(model, law),
                   _Goal(down), 1.5, estimator="truth", q0=down, v0=np.zeros(2))
    t, v2 = rec.t[-1000:], rec.v[-1000:, 1]
    w = 2 * math.pi * f
    a = np.hypot(2 * np.mean(v2 * np.sin(w * t)), 2 * np.mean(v2 * np.cos(w * t)))
    assert abs(a / vd - 1) < 0.03, a


def test_dither_ramps_in_and_restarts_on_reset():
    from gp_control.control.pfl import DitheredBalance

    law = DitheredBalance(np.zeros(4), [math.pi, 0.0], 50.0, 10.0, ramp_periods=3)
    assert law.dither(2.0) == 0.0                            # t₀ = the first call
    assert abs(law.dither(2.0 + 0.025)) < 0.025 * 50.0       # a quarter period in: the envelope is still ≈ 2 %
    assert abs(law.dither(2.0 + 0.325) - 50.0) < 1e-9        # after the ramp: full amplitude at sin = 1
    law.reset()
    assert law.dither(5.0) == 0.0
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="dither"):
            DitheredBalance(np.zeros(4), [math.pi, 0.0], bad, 10.0)


@pytest.mark.parametrize("push", [(0.0, 0.3), (-0.3, 0.2)])
def test_dithered_lqr_holds_the_top_where_the_lqr_falls(push):
    """C.1 friction plant (Coulomb 0.06, static 0.08 N·m on the passive joint), exact model, Kalman state, a
    velocity push at the top: the LQR of the frictionless model falls (> 1 rad); the LQR designed for the
    dithered joint's damping b + 2F_c/(π v_d) plus the dither holds it (within 0.1 rad over the last second; the
    dither's own oscillation is ≈ 0.03 rad)."""
    from gp_control.control.pfl import DitheredBalance, dither_design, with_passive_damping

    robot = robots.load("pendubot")
    model = robots.NominalModel(robot)
    am = AccelerationModel(PlanarTwoLink.from_model(model))
    goal = goal_state("up-up")
    A, B = am.linearize(goal)
    M = model.mass_matrix(goal[:2])
    fr = robot.friction
    amp, k_eff = dither_design(M, 10.0, 2.0, fr.viscous[1], fr.coulomb[1])
    Q, R = np.diag([10.0, 10.0, 1.0, 1.0]), np.array([[1e-2]])
    laws = {"lqr": LQRBalance(lqr(A, B, Q, R)[0], goal[:2]),
            "dither": DitheredBalance(lqr(with_passive_damping(A, M, k_eff), B, Q, R)[0], goal[:2], amp, 10.0)}
    devs = {}
    for name, law in laws.items():
        plant = robots.Plant(robot, joint_limits=False)
        rec = simulate(plant, CollocatedPFL(model, law), _Goal(goal[:2]), 4.0,
                       estimator=kalman_for_plant(plant, 1e5), q0=goal[:2], v0=np.array(push))
        devs[name] = np.abs(wrap_angle(rec.q[-1000:] - goal[:2])).max()
    assert devs["lqr"] > 1.0 and devs["dither"] <= 0.1, devs
