"""Contract tests shared by every estimator (``reset(q0, v0=None)``, ``update(q_meas, tau=None) -> JointState``).

Each factory builds an estimator for the iiwa7 (n = 7) at 1 kHz with a 2^18 encoder; the model-based ones use the
unperturbed Pinocchio nominal model (and a data-sheet friction kernel). Properties: the protocol signatures,
a :class:`JointState` of float64 ``(n,)`` arrays returned on every step (dropouts included, never ``None``),
finite output on extreme but valid input, ``reset()`` reproducibility, bad input rejected before any state
changes, and no allocation in the step path (the filterpy reference is exempt: it allocates by design).
"""
from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import robots
from gp_control.estimation import (
    ButterworthDifferentiator,
    EncoderKalmanFilter,
    FilterpyKalmanFilter,
    FiniteDifference,
    FixedLagSmoother,
    ModelBasedKalmanFilter,
    design_kinematic,
)
from gp_control.types import JointState
from tests.alloc import step_memory

DT = 1e-3
CPR = 2**18
ROBOT = robots.load("iiwa7")
N = ROBOT.n


def _model():
    return robots.NominalModel(ROBOT)


def _friction():
    f = ROBOT.friction
    return robots.FrictionKernel(robots.FrictionParams.create(N, 0.8 * f.viscous, 0.8 * f.coulomb, None,
                                                              v_smooth=0.02))


def _design(qc=1e4, order=3):
    return design_kinematic(N, DT, qc, CPR, 1e-6, order=order)


# name -> (factory, uses tau)
FACTORIES = {
    "kf_steady": (lambda: EncoderKalmanFilter(_design()), False),
    "kf_riccati": (lambda: EncoderKalmanFilter(_design(), "riccati", P0=np.diag([1e-6, 1e-2, 10.0])), False),
    "kf_order4": (lambda: EncoderKalmanFilter(_design(1e8, order=4)), False),
    "kf_model": (lambda: ModelBasedKalmanFilter(_design(10.0), _model()), True),
    "kf_model_riccati_friction": (lambda: ModelBasedKalmanFilter(_design(10.0), _model(), "riccati",
                                                                 friction=_friction()), True),
    "fls": (lambda: FixedLagSmoother(EncoderKalmanFilter(_design()), 10), False),
    "fls_model_friction": (lambda: FixedLagSmoother(ModelBasedKalmanFilter(_design(10.0), _model(),
                                                                           friction=_friction()), 10), True),
    "fd": (lambda: FiniteDifference(N, DT), False),
    "butterworth": (lambda: ButterworthDifferentiator(N, DT, 60.0, 25.0), False),
    "butterworth_cascade": (lambda: ButterworthDifferentiator(N, DT, 60.0, 25.0, cascade=True), False),
    "filterpy": (lambda: FilterpyKalmanFilter(_design()), False),
    "filterpy_model": (lambda: FilterpyKalmanFilter(_design(10.0), model=_model()), True),
}
NAMES = list(FACTORIES)
REFERENCES = {"filterpy", "filterpy_model"}  # peers built on filterpy, which allocates its matrices every step


def _quantize(q):
    delta = 2 * math.pi / CPR
    return np.round(q / delta) * delta


def _motion(steps, seed=0, amp=0.3, freq=1.5, q_center=None, v_offset=0.0):
    """Quantized smooth joint motion (steps, n) and a torque sequence (steps, n) within the robot's limits."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * DT
    c = np.asarray(ROBOT.q_home, dtype=float) if q_center is None else q_center
    q = c + v_offset * t[:, None] + amp * np.sin(2 * np.pi * freq * t[:, None] + rng.uniform(0, 6, N))
    tau = ROBOT.tau_max * np.sin(2 * np.pi * 0.7 * t[:, None] + rng.uniform(0, 6, N))
    return _quantize(q), tau


def _run(est, Z, TAU, uses_tau, dropouts=(), v0=None):
    est.reset(Z[0], v0=v0)
    out = np.empty((len(Z) - 1, 3, N))
    for k in range(1, len(Z)):
        z = None if k in dropouts else Z[k]
        s = est.update(z, TAU[k - 1]) if uses_tau else est.update(z)
        out[k - 1] = s.q, s.v, s.a
    return out


def _snapshot(obj, seen=None, scratch=()):
    """Every array and scalar of the estimator's working memory (recursing into our own and filterpy objects),
    except the attributes named in ``scratch``."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return []
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return [obj.copy()]
    if isinstance(obj, (bool, int, float, str, type(None))):
        return [obj]
    if isinstance(obj, (list, tuple)):
        return [x for item in obj for x in _snapshot(item, seen, scratch)]
    if isinstance(obj, JointState):
        return [x for name in ("q", "v", "a") for x in _snapshot(getattr(obj, name), seen, scratch)]
    module = type(obj).__module__ or ""
    if module.startswith(("gp_control", "filterpy")) and hasattr(obj, "__dict__"):
        return [x for key in sorted(vars(obj)) if key not in ("model", "friction", "design", *scratch)
                for x in _snapshot(vars(obj)[key], seen, scratch)]
    return []


def _assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y


@pytest.mark.parametrize("name", NAMES)
def test_protocol_signatures(name):
    est = FACTORIES[name][0]()
    assert est.n == N
    reset = inspect.signature(est.reset).parameters
    assert list(reset)[:2] == ["q0", "v0"] and reset["v0"].default is None
    assert all(p.default is not inspect.Parameter.empty for p in list(reset.values())[1:])  # extras optional
    update = inspect.signature(est.update).parameters
    assert list(update) == ["q_meas", "tau"] and update["tau"].default is None


@pytest.mark.parametrize("name", NAMES)
def test_every_update_returns_the_joint_state(name):
    factory, uses_tau = FACTORIES[name]
    est = factory()
    Z, TAU = _motion(120)
    est.reset(Z[0])
    first = None
    for k in range(1, len(Z)):
        z = None if k % 17 == 0 else Z[k]
        s = est.update(z, TAU[k - 1]) if uses_tau else est.update(z)
        assert isinstance(s, JointState), (k, s)
        first = s if first is None else first
        assert s is first  # the estimator's own state, overwritten in place
        for x in (s.q, s.v, s.a):
            assert x.shape == (N,) and x.dtype == np.float64 and np.all(np.isfinite(x)), (k, x)


EXTREMES = {
    # multi-turn joint angles (1000 rad from zero) moving at 10 rad/s
    "multi_turn_fast": dict(q_center=np.full(N, 1e3), v_offset=10.0, amp=0.3, freq=1.5),
    # high-frequency motion: 20 Hz, ±0.05 rad (q̈ ~ 800 rad/s²)
    "high_frequency": dict(amp=0.05, freq=20.0),
    # at standstill: the encoder never changes (the quantization error is a constant bias)
    "standstill": dict(amp=0.0),
}


@pytest.mark.parametrize("case", list(EXTREMES))
@pytest.mark.parametrize("name", NAMES)
def test_finite_output_on_extreme_valid_input(name, case):
    factory, uses_tau = FACTORIES[name]
    Z, TAU = _motion(600, seed=1, **EXTREMES[case])
    Z[300:] += 0.5  # an encoder glitch: a 0.5 rad jump held from step 300 on
    out = _run(factory(), Z, TAU, uses_tau, dropouts=range(100, 130))
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize("name", NAMES)
def test_reset_reproduces_the_run(name):
    factory, uses_tau = FACTORIES[name]
    Z, TAU = _motion(300, seed=2)
    v0 = np.linspace(-0.5, 0.5, N)
    est = factory()
    a = _run(est, Z, TAU, uses_tau, dropouts={50, 51, 200}, v0=v0)
    _run(est, Z[::-1].copy(), TAU, uses_tau)  # something else in between
    b = _run(est, Z, TAU, uses_tau, dropouts={50, 51, 200}, v0=v0)
    c = _run(factory(), Z, TAU, uses_tau, dropouts={50, 51, 200}, v0=v0)  # a fresh instance
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)


BAD_Q = {
    "nan": (lambda z: np.where(np.arange(N) == 2, np.nan, z), ValueError),
    "inf": (lambda z: np.where(np.arange(N) == 0, -np.inf, z), ValueError),
    "short": (lambda z: z[:-1].copy(), ValueError),
    "column": (lambda z: z[:, None].copy(), ValueError),
    "list": (lambda z: z.tolist(), TypeError),
}
BAD_TAU = {
    "nan": (lambda t: np.where(np.arange(N) == 1, np.nan, t), ValueError),
    "long": (lambda t: np.append(t, 0.0), ValueError),
    "missing": (lambda t: None, ValueError),
}


def _warmed(name):
    factory, uses_tau = FACTORIES[name]
    est = factory()
    Z, TAU = _motion(40, seed=3)
    _run(est, Z, TAU, uses_tau)
    return est, Z[-1], TAU[-1], uses_tau


@pytest.mark.parametrize("bad", list(BAD_Q))
@pytest.mark.parametrize("name", NAMES)
def test_bad_measurement_is_rejected_before_any_state_changes(name, bad):
    est, z, tau, uses_tau = _warmed(name)
    spoil, exc = BAD_Q[bad]
    before = _snapshot(est)
    with pytest.raises(exc, match="q_meas"):
        est.update(spoil(z), tau) if uses_tau else est.update(spoil(z))
    _assert_same(before, _snapshot(est))


@pytest.mark.parametrize("bad", list(BAD_TAU))
@pytest.mark.parametrize("name", [n for n in NAMES if FACTORIES[n][1]])
def test_bad_torque_is_rejected_before_any_state_changes(name, bad):
    est, z, tau, _ = _warmed(name)
    spoil, exc = BAD_TAU[bad]
    before = _snapshot(est)
    with pytest.raises(exc, match="tau"):
        est.update(z, spoil(tau))
    _assert_same(before, _snapshot(est))


@pytest.mark.parametrize("name", NAMES)
def test_bad_reset_is_rejected_before_any_state_changes(name):
    est, z, _, _ = _warmed(name)
    before = _snapshot(est)
    for q0, v0, match in ((np.full(N, np.nan), None, "q0"), (z[:-1], None, "q0"), (z, np.zeros(N + 1), "v0"),
                          (z, np.full(N, np.inf), "v0")):
        with pytest.raises(ValueError, match=match):
            est.reset(q0, v0=v0)
        _assert_same(before, _snapshot(est))


@pytest.mark.parametrize("name", [n for n in NAMES if "model" in n and n not in REFERENCES])
def test_non_finite_model_acceleration_is_reported_not_propagated(name):
    est, z, tau, _ = _warmed(name)
    f = getattr(est, "filter", est)
    model = f.model

    class Broken:
        n = N

        def forward_dynamics(self, q, v, tau, out):
            model.forward_dynamics(q, v, tau, out)
            out[3] = np.nan
            return out

    f.model = Broken()
    scratch = ("_u_next", "_tau_f", "_tau_eff")  # what the model and the friction kernel write into
    before = _snapshot(est, scratch=scratch)
    with pytest.raises(FloatingPointError, match="non-finite"):
        est.update(z, tau)
    _assert_same(before, _snapshot(est, scratch=scratch))


@pytest.mark.parametrize("name", [n for n in NAMES if n not in REFERENCES])
def test_step_path_does_not_allocate(name):
    # After warm-up, 1000 updates (every 10th a dropout) leave ~0 net traced memory in project code and a
    # transient peak of a few KB (numpy scalars and Pinocchio's short-lived result arrays, freed at once).
    factory, uses_tau = FACTORIES[name]
    est = factory()
    Z, TAU = _motion(3300, seed=4)               # warm-up + 3 windows of 1000 updates
    est.reset(Z[0])
    rows = [None if k % 10 == 0 else Z[k] for k in range(len(Z))]
    taus = list(TAU)
    if uses_tau:
        def step(k):
            est.update(rows[k + 1], taus[k])
    else:
        def step(k):
            est.update(rows[k + 1])
    net, peak = step_memory(step, 1000, warmup=200, repeats=3)   # peak: the least of 3 windows (tests/alloc.py)
    assert net <= 256, f"net traced growth {net} B over 1000 updates"
    assert peak <= 4096, f"transient peak {peak} B"
