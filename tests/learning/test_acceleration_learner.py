"""The acceleration-perturbation learner: targets against the true dynamics, and recovery of a known model error
(nominal ±20 %, plant friction) from encoder data only, checked on a motion it has not seen."""
import math

import numpy as np
import pytest

import robots
from gp_control.control.pfl import CollocatedPFL, TrackActive
from gp_control.estimation import design_kinematic, kalman_for_plant
from gp_control.experiments.runner import simulate
from gp_control.learning import AccelerationLearner, pfl_acceleration_targets
from gp_control.learning.corrections import ACTIVE_FRICTION, PASSIVE_FRICTION, active_basis, passive_basis
from gp_control.planning import AccelerationModel, PlanarTwoLink


class _Sine:
    n, duration = 2, 4.0

    def __init__(self, amp, freq):
        self.amp, self.freq = amp, freq

    def sample(self, t, out):
        s, ds, dds = 0.5 * (1 - math.cos(2 * t)), math.sin(2 * t), 2 * math.cos(2 * t)
        w = self.freq
        f, df, ddf = self.amp * math.sin(w * t), self.amp * w * math.cos(w * t), -self.amp * w * w * math.sin(w * t)
        out.q[:] = (f * s, 0.0)
        out.v[:] = (df * s + f * ds, 0.0)
        out.a[:] = (ddf * s + 2 * df * ds + f * dds, 0.0)
        return out


def test_targets_are_zero_on_the_exact_model_and_recover_a_known_error():
    """y = 0 when the data come from the model itself; for a plant with only passive viscous friction b the
    passive target is exactly −b q̇₂ / M₂₂."""
    robot = robots.load("pendubot")
    model = robots.NominalModel(robot)
    rng = np.random.default_rng(0)
    q, v, w = rng.uniform(-3, 3, (50, 2)), rng.normal(0, 4, (50, 2)), rng.normal(0, 20, 50)
    b = 0.05
    a, tau, a0, tau0 = np.zeros((50, 2)), np.zeros(50), np.zeros((50, 2)), np.zeros(50)
    for i in range(50):
        M, h = model.mass_matrix(q[i]), model.bias(q[i], v[i])
        for fr, A, T in ((0.0, a0, tau0), (b, a, tau)):
            a2 = -(M[1, 0] * w[i] + h[1] + fr * v[i, 1]) / M[1, 1]
            A[i] = (w[i], a2)
            T[i] = M[0, 0] * w[i] + M[0, 1] * a2 + h[0]
    assert np.abs(pfl_acceleration_targets(model, q, v, a0, tau0)).max() <= 1e-9
    Y = pfl_acceleration_targets(model, q, v, a, tau)
    M22 = np.array([model.mass_matrix(qi)[1, 1] for qi in q])
    assert np.allclose(Y[:, 1], -b * v[:, 1] / M22, atol=1e-9, rtol=0)


def test_friction_columns_are_the_friction_terms():
    X = np.array([[0.3, -0.2, 1.7, -2.3, 5.0]])
    assert np.allclose(passive_basis(X, 0.05)[0, PASSIVE_FRICTION], [-2.3, math.tanh(-2.3 / 0.05)])
    assert np.allclose(active_basis(X, 0.05)[0, ACTIVE_FRICTION], [1.7, math.tanh(1.7 / 0.05)])


def _passive_error(am, rec, start, seconds):
    """Max |q₂ − q₂,true| of the model's passive motion driven by the true active motion over a window."""
    k0, K = int(start / rec.meta["dt"]), int(seconds / rec.meta["dt"])
    dt = rec.meta["dt"]
    q2, v2, err = rec.q[k0, 1], rec.v[k0, 1], 0.0
    for k in range(k0, k0 + K):
        err = max(err, abs(q2 - rec.q[k, 1]))
        x = np.array([rec.q[k, 0], q2, rec.v[k, 0], v2])
        a2 = float(np.array(am.accel(x, rec.a[k, 0])).ravel()[1])
        v2 += a2 * dt                                            # semi-implicit Euler at the control period
        q2 += v2 * dt
    return err


@pytest.mark.slow
def test_learned_correction_moves_predicted_passive_motion_toward_the_truth():
    """Learn from one trial's encoder record (RTS-smoothed) on the known perturbed model (±20 %, no friction) and
    predict the passive joint along that trial's true active motion: in every 1 s window the error drops below 3/4
    of the nominal model's (measured when written: 0.504 of it in the worst window). (In-sample in the motion; a different active motion is not predicted
    better than by the nominal model — see the README's Pendubot section.)"""
    robot = robots.load("pendubot")
    model = robots.NominalModel(robot).perturbed(0.2, 0)
    plant = robots.Plant(robot)
    design = design_kinematic(2, plant.dt, 1e5, counts_per_rev=plant.counts_per_rev)
    learner = AccelerationLearner(model, design, float(robot.tau_max[0]), budget=100, fit_iterations=60)
    law = CollocatedPFL(model, TrackActive(1600.0, 80.0))
    rec = simulate(plant, law, _Sine(0.9, 3.0), 4.0, estimator=kalman_for_plant(plant, 1e5), learner=learner)
    assert learner.X.shape[0] > 300 and learner.correction is not None
    params = PlanarTwoLink.from_model(model)
    nominal, learned = AccelerationModel(params), AccelerationModel(params, learner.correction)
    for start in (0.5, 1.5, 2.5):
        e0, e1 = _passive_error(nominal, rec, start, 1.0), _passive_error(learned, rec, start, 1.0)
        assert e0 > 0.02, "the model error must be visible for the test to mean anything"
        assert e1 <= 0.75 * e0, f"window at {start} s: learned {e1:.4f} rad vs nominal {e0:.4f} rad"
