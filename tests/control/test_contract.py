"""Contract tests shared by every controller (and the safety layers around one).

Each factory builds a law with the gains of ``gpc run controllers`` on the WAM (n = 4) or the iiwa (n = 7).
Properties: finite output on extreme states, torque limits respected under the saturation layer, ``reset()``
reproducibility, zero feedback at zero error (the output is the law's model term, checked against an
independent RNEA / gravity evaluation), bad input rejected before anything is written, gains validated at
construction, and no allocation in the step path.
"""
from __future__ import annotations

import numpy as np
import pytest

import robots
from gp_control import control as C
from gp_control.trajectories import JointSinusoid
from gp_control.types import JointState, Reference
from tests.alloc import step_memory

OMEGA = 10.0


def _robot(name):
    robot = robots.load(name)
    return robot, robots.NominalModel(robot)


def _gains(robot, model):
    kp, kd = C.critically_damped_gains(OMEGA, robot.n)
    m = np.diag(model.mass_matrix(np.array(robot.q_center, dtype=float)))
    return kp, kd, m


def _ffpd_table(robot, model):
    kp, kd, m = _gains(robot, model)
    traj = JointSinusoid.default_for(robot, duration=2.0, center=robot.q_center)
    return C.FeedforwardPD(model, kp * m, kd * m, C.precompute_feedforward(model, traj, 1e-3))


class _ZeroMeanRegressor:
    """A regressor with μ = 0 and a state-dependent variance (exercises the variance rule; allocation-free)."""

    def __init__(self, n):
        self.n_inputs, self.n_outputs = 3 * n, n

    def predict(self, x, mean_out, var_out=None):
        mean_out.fill(0.0)
        if var_out is not None:
            np.multiply(x[: self.n_outputs], x[: self.n_outputs], out=var_out)


FACTORIES = {
    "feedforward_pd": lambda r, md: C.FeedforwardPD(md, *(g * _gains(r, md)[2] for g in _gains(r, md)[:2])),
    "feedforward_pd_table": _ffpd_table,
    "feedforward_variable_pd": lambda r, md: C.FeedforwardVariablePD(md, *_gains(r, md)[:2]),
    "computed_torque": lambda r, md: C.ComputedTorque(md, *_gains(r, md)[:2]),
    "learned_computed_torque": lambda r, md: C.LearnedComputedTorque(
        md, *_gains(r, md)[:2], _ZeroMeanRegressor(r.n), C.VarianceShrink(np.ones(r.n))),
    "fl_pid": lambda r, md: C.ComputedTorquePID(md, *_gains(r, md)[:2], OMEGA ** 3 / 4),
    "passivity": lambda r, md: C.PassivityBased(md, *(g * _gains(r, md)[2] for g in _gains(r, md)[:2])),
    "pd_gravity": lambda r, md: C.PDGravity(md, *(g * _gains(r, md)[2] for g in _gains(r, md)[:2])),
    "sliding_mode": lambda r, md: C.SlidingMode(md, OMEGA, 0.5 * r.tau_max, 0.2),
    "joint_limits(computed_torque)": lambda r, md: C.JointLimitAvoidance.for_robot(
        C.ComputedTorque(md, *_gains(r, md)[:2]), r, md),
    "saturation(sliding_mode)": lambda r, md: C.TorqueSaturation.for_robot(
        C.SlidingMode(md, OMEGA, 0.5 * r.tau_max, 0.2), r),
}
CASES = [(name, rn) for name in FACTORIES for rn in ("wam4", "iiwa7")]
IDS = [f"{n}-{r}" for n, r in CASES]


def _make(name, rn):
    robot, model = _robot(rn)
    return robot, model, FACTORIES[name](robot, model)


def _random_inputs(robot, rng, scale=1.0):
    """A state/reference pair inside the limits, velocities up to ``scale`` × v_max."""
    n = robot.n
    state, ref = JointState(n), Reference(n)
    lo, hi = robot.q_min, robot.q_max
    vmax = np.where(np.isfinite(robot.v_max), robot.v_max, 3.0)
    state.set(rng.uniform(lo, hi), scale * rng.uniform(-vmax, vmax))
    ref.set(rng.uniform(lo, hi), scale * rng.uniform(-vmax, vmax), scale * rng.uniform(-20, 20, n))
    return state, ref


@pytest.mark.parametrize("name,rn", CASES, ids=IDS)
def test_finite_output_on_extreme_states(name, rn):
    robot, model, ctrl = _make(name, rn)
    rng = np.random.default_rng(1)
    out = np.zeros(robot.n)
    ctrl.reset()
    for k in range(40):
        state, ref = _random_inputs(robot, rng, scale=10.0)   # 10 × v_max, 200 rad/s² references
        if k % 4 == 0:
            state.q[:] = robot.q_max                          # sitting on the hard limits
        elif k % 4 == 1:
            state.q[:] = robot.q_min
        ctrl.compute(1e-3 * k, state, ref, out)
        assert np.all(np.isfinite(out)), (k, out)


@pytest.mark.parametrize("name,rn", CASES, ids=IDS)
def test_torque_limits_respected_under_the_saturation_layer(name, rn):
    robot, model, ctrl = _make(name, rn)
    sat = C.TorqueSaturation.for_robot(ctrl, robot)
    rng = np.random.default_rng(2)
    out = np.zeros(robot.n)
    sat.reset()
    saturated_any = False
    for k in range(40):
        state, ref = _random_inputs(robot, rng, scale=5.0)
        sat.compute(1e-3 * k, state, ref, out)
        assert np.all(np.abs(out) <= robot.tau_max)
        saturated_any |= bool(sat.saturated.any())
    if not name.startswith("saturation"):   # an inner saturation layer already clamps
        assert saturated_any   # the inputs were extreme enough to exercise the clamp


@pytest.mark.parametrize("name,rn", CASES, ids=IDS)
def test_reset_gives_identical_outputs(name, rn):
    robot, model, ctrl = _make(name, rn)
    rng = np.random.default_rng(3)
    inputs = [_random_inputs(robot, rng, 0.5) for _ in range(30)]

    def run():
        ctrl.reset()
        out = np.zeros(robot.n)
        rows = []
        for k, (s, r) in enumerate(inputs):
            ctrl.compute(1e-3 * k, s, r, out)
            rows.append(out.copy())
        return np.array(rows)

    a = run()
    b = run()
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name,rn", CASES, ids=IDS)
def test_zero_feedback_at_zero_error(name, rn):
    # With q = q_d and q̇ = q̇_d every law reduces to its model term: ID(q_d, q̇_d, q̈_d) (feedforward laws,
    # computed torque, FL + PID with zero integral, passivity-based since S(q, q̇_d) q̇_d = C q̇, SMC since s = 0),
    # or ĝ(q_d) (PD + gravity). Compared with an independent evaluation (RNEA, generalized gravity).
    robot, model, ctrl = _make(name, rn)
    ref_model = robots.NominalModel(robot)
    traj = JointSinusoid.default_for(robot, duration=2.0, center=robot.q_center)
    ctrl.reset()
    ref, state = Reference(robot.n), JointState(robot.n)
    out = np.zeros(robot.n)
    for k in range(0, 2000, 97):
        t = 1e-3 * k
        traj.sample(t, ref)
        state.set(ref.q, ref.v)
        ctrl.compute(t, state, ref, out)
        if "pd_gravity" in name:
            expected = ref_model.gravity(ref.q)
        else:
            expected = ref_model.inverse_dynamics(ref.q, ref.v, ref.a)
        np.testing.assert_allclose(out, expected, rtol=1e-9, atol=1e-9 * (1 + np.abs(expected).max()))


BAD = {
    "nan in state.q": (lambda s, r: s.q.__setitem__(0, np.nan), ValueError),
    "inf in ref.a": (lambda s, r: r.a.__setitem__(1, np.inf), ValueError),
    "wrong shape state.v": (lambda s, r: setattr(s, "v", np.zeros(s.q.shape[0] + 1)), ValueError),
    "list ref.q": (lambda s, r: setattr(r, "q", [0.0] * s.q.shape[0]), TypeError),
}


@pytest.mark.parametrize("bad", list(BAD))
@pytest.mark.parametrize("name,rn", [c for c in CASES if c[1] == "wam4"], ids=[i for i in IDS if "wam4" in i])
def test_bad_input_raises_and_writes_nothing(name, rn, bad):
    robot, model, ctrl = _make(name, rn)
    state, ref = _random_inputs(robot, np.random.default_rng(4))
    spoil, exc = BAD[bad]
    spoil(state, ref)
    out = np.full(robot.n, 7.0)
    ctrl.reset()
    with pytest.raises(exc):
        ctrl.compute(0.0, state, ref, out)
    assert np.all(out == 7.0)   # validation precedes every write


@pytest.mark.parametrize("cls,args", [
    (C.FeedforwardPD, (1.0,)), (C.FeedforwardVariablePD, (1.0,)), (C.ComputedTorque, (1.0,)),
    (C.PassivityBased, (1.0,)), (C.PDGravity, (1.0,)),
])
def test_gains_are_validated_at_construction(cls, args):
    robot, model = _robot("wam4")
    for bad in (-1.0, 0.0, np.nan, [1.0, 1.0, 1.0], [1.0, 1.0, np.inf, 1.0]):
        with pytest.raises(ValueError, match="kp"):
            cls(model, bad, *args)
    with pytest.raises(ValueError, match="kd"):
        cls(model, 1.0, -2.0)


def test_sliding_mode_and_pid_parameters_are_validated():
    robot, model = _robot("wam4")
    for kw in ({"lam": 0.0}, {"k": -1.0}, {"phi": np.nan}):
        args = {"lam": 10.0, "k": 5.0, "phi": 0.1, **kw}
        with pytest.raises(ValueError, match=list(kw)[0]):
            C.SlidingMode(model, **args)
    with pytest.raises(ValueError, match="integral_limit"):
        C.ComputedTorquePID(model, 100.0, 20.0, 10.0, integral_limit=-1.0)
    with pytest.raises(TypeError, match="NominalModel"):
        C.PDGravity(object(), 1.0, 1.0)


@pytest.mark.parametrize("name,rn", CASES, ids=IDS)
def test_step_path_does_not_allocate(name, rn):
    # After warm-up, 1000 computes leave ~0 net traced memory (< 1 KB) and a transient peak of a few KB:
    # Pinocchio's bindings return small temporary arrays/views per call (freed at once), our code none.
    robot, model, ctrl = _make(name, rn)
    state, ref = _random_inputs(robot, np.random.default_rng(5), 0.5)
    out = np.zeros(robot.n)
    ctrl.reset()

    def step(k):
        ctrl.compute(1e-3 * k, state, ref, out)

    for k in range(50):
        step(k)
    ctrl.reset()
    net, peak = step_memory(step, 1000, warmup=0, repeats=3)     # peak: the least of 3 windows (tests/alloc.py)
    assert net < 1024, net
    assert peak < 4096, peak
