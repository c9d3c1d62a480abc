"""Fuzzing the boundary (hypothesis): CLI flags of every command and the public constructors.

Properties: nothing but the project's documented error types escapes (ValueError and its subclasses ConfigError /
OutputError, TypeError, FileNotFoundError), and nothing accepted is silently wrong — an accepted config satisfies
its declared ranges and choices, an accepted constructor gives finite results on one step.
"""
from __future__ import annotations

import dataclasses
import importlib
import math
import os
import typing

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robots
from gp_control.cli import COMMANDS
from gp_control.experiments.config import ConfigError, ExperimentConfig, _base_type, flag_name

DOCUMENTED = (ValueError, TypeError, FileNotFoundError)
# GPC_FUZZ_RANDOM=1 GPC_FUZZ_EXAMPLES=4000 for a longer, fresh search than CI's (tests/conftest.py: CI draws the same examples every run)
SETTINGS = settings(max_examples=int(os.environ.get("GPC_FUZZ_EXAMPLES", "40")), deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                           HealthCheck.function_scoped_fixture])


def _experiment_modules():
    mods = []
    for key, name in COMMANDS.items():
        m = importlib.import_module(name)
        if isinstance(getattr(m, "Config", None), type) and issubclass(m.Config, ExperimentConfig):
            mods.append(pytest.param(m, id=" ".join(k for k in key if k)))
    return mods


WILD_NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10 ** 12, 10 ** 12),
                         st.sampled_from([0, -1, 1, 0.5, -0.0, 1e308, -1e308, 2 ** 31, 2 ** 63]))
WILD = st.one_of(WILD_NUMBERS, st.text(max_size=12), st.booleans(), st.none(),
                 st.lists(st.integers(-3, 3), max_size=3))


def _satisfies(value, meta) -> bool:
    items = value if isinstance(value, tuple) else (value,)
    for v in items:
        if meta["choices"] is not None and v not in meta["choices"]:
            return False
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if not math.isfinite(v):
                return False
            lo, hi = meta["lo"], meta["hi"]
            if lo is not None and (v <= lo if meta["lo_open"] else v < lo):
                return False
            if hi is not None and (v >= hi if meta["hi_open"] else v > hi):
                return False
    return True


@pytest.mark.parametrize("module", _experiment_modules())
@SETTINGS
@given(data=st.data())
def test_config_accepts_only_what_it_declares(module, data):
    cls = module.Config
    f = data.draw(st.sampled_from([f for f in dataclasses.fields(cls)]))
    value = data.draw(WILD)
    try:
        cfg = cls.from_dict({f.name: value})
    except ConfigError as exc:
        assert exc.field and exc.message          # names the field and says what was expected
        return
    except DOCUMENTED:
        return
    got = getattr(cfg, f.name)
    assert got is None or _satisfies(got, f.metadata), (f.name, value, got)
    hints = typing.get_type_hints(cls)
    tp, is_tuple, _ = _base_type(hints[f.name])
    for v in (got if isinstance(got, tuple) else (got,)):
        assert v is None or isinstance(v, tp) or (tp is float and isinstance(v, int) and not isinstance(v, bool))


@pytest.mark.parametrize("module", _experiment_modules())
@SETTINGS
@given(data=st.data())
def test_cli_flags_end_in_status_0_or_2_never_a_traceback(module, data, monkeypatch, capsys, tmp_path):
    """Every flag of every command with wild values, through the real CLI; the experiment's run() is replaced by
    a recorder (the values, not the experiments, are under test)."""
    from gp_control import cli
    from gp_control.experiments.results import Results

    seen = {}

    def fake_run(config, progress=False):
        seen["config"] = config
        return Results(metrics={})

    monkeypatch.setattr(module, "run", fake_run)
    monkeypatch.setattr(module, "report", lambda r: "")
    key = next(k for k, v in COMMANDS.items() if v == module.__name__)
    argv = [k for k in key if k]
    fields = [f for f in dataclasses.fields(module.Config) if f.metadata.get("cli", True)]
    f = data.draw(st.sampled_from(fields))
    hints = typing.get_type_hints(module.Config)
    tp, is_tuple, _ = _base_type(hints[f.name])
    if tp is bool and not is_tuple:
        argv.append(flag_name(f.name) if data.draw(st.booleans()) else "--no-" + f.name.replace("_", "-"))
    else:
        v = data.draw(st.one_of(WILD_NUMBERS, st.text(alphabet="abc,-.0123456789en", max_size=8)))
        argv += [flag_name(f.name), str(v)]
    argv += ["--out", str(tmp_path / "o")]
    try:
        code = cli.main(argv)
    except SystemExit as exc:        # argparse itself refused the value (usage + one error line, status 2)
        code = exc.code
    err = capsys.readouterr().err
    assert code in (0, 2), (argv, code, err)
    assert "Traceback" not in err
    if code == 2:
        assert len([ln for ln in err.splitlines() if ln.strip()]) == 1, err
    else:
        cfg = seen["config"]
        assert _satisfies(getattr(cfg, f.name), f.metadata) or getattr(cfg, f.name) is None, (argv, cfg)


FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                   st.sampled_from([0.0, -1.0, 1e-300, 1e300, -0.0]))


@SETTINGS
@given(dt=FLOATS, noise=FLOATS, counts=st.one_of(st.integers(-5, 2 ** 40), st.floats(allow_nan=True)),
       substeps=st.integers(-3, 20))
def test_plant_constructor(dt, noise, counts, substeps):
    robot = robots.load("pendubot")
    try:
        plant = robots.Plant(robot, dt=dt, substeps=substeps, counts_per_rev=counts, encoder_noise=noise)
    except DOCUMENTED:
        return
    assert 0 < plant.dt <= 0.1 and plant.encoder_noise >= 0 and plant.substeps >= 1
    q = plant.read()
    assert np.all(np.isfinite(q))
    plant.write(np.zeros(2))
    plant.advance()
    assert np.all(np.isfinite(plant.q_true))


@SETTINGS
@given(scale=FLOATS, seed=st.one_of(st.integers(-5, 2 ** 70), st.floats(allow_nan=True)))
def test_nominal_model_perturbation(scale, seed):
    model = robots.NominalModel(robots.load("wam4"))
    try:
        m = model.perturbed(scale, seed)
    except DOCUMENTED:
        return
    assert 0 <= scale < 1
    M = m.mass_matrix(np.zeros(4))
    assert np.all(np.isfinite(M)) and np.all(np.linalg.eigvalsh(M) > 0)


@SETTINGS
@given(dt=FLOATS, qc=FLOATS, counts=st.one_of(st.none(), st.integers(-5, 2 ** 40)), noise=FLOATS,
       order=st.integers(1, 6))
def test_kalman_design(dt, qc, counts, noise, order):
    from gp_control.estimation import EncoderKalmanFilter, design_kinematic

    try:
        d = design_kinematic(2, dt, qc, counts_per_rev=counts, noise_std=noise, order=order)
    except DOCUMENTED:
        return
    f = EncoderKalmanFilter(d)
    f.reset(np.zeros(2))
    s = f.update(np.array([1e-3, -1e-3]))
    assert np.all(np.isfinite(s.v)) and np.all(np.isfinite(s.a)) and np.all(np.isfinite(d.K))


@SETTINGS
@given(ell=FLOATS, sf2=FLOATS, sn2=FLOATS, budget=st.one_of(st.integers(-3, 50), st.floats(allow_nan=True)),
       nov=FLOATS, forget=FLOATS)
def test_sparse_online_gp_constructor(ell, sf2, sn2, budget, nov, forget):
    from gp_control.gp import GPHyperparameters, SparseOnlineGP

    try:
        h = GPHyperparameters(np.full(3, ell), sf2, sn2, n_outputs=2)
        gp = SparseOnlineGP(h, budget=budget, novelty_threshold=nov, forgetting=forget)
    except DOCUMENTED:
        return
    mean, var = np.zeros(2), np.zeros(2)
    for k in range(5):
        gp.update(np.array([0.1 * k, 0.0, 1.0]), np.array([1.0, -1.0]))
    gp.predict(np.zeros(3), mean, var)
    assert np.all(np.isfinite(mean)) and np.all(var >= 0)


@SETTINGS
@given(kp=FLOATS, kd=FLOATS)
def test_controller_gains(kp, kd):
    from gp_control import control as C
    from gp_control.types import JointState, Reference

    model = robots.NominalModel(robots.load("wam4"))
    try:
        law = C.ComputedTorque(model, kp, kd)
    except DOCUMENTED:
        return
    s, r, out = JointState(4), Reference(4), np.zeros(4)
    law.compute(0.0, s, r, out)
    assert np.all(np.isfinite(out))


@SETTINGS
@given(amp=FLOATS, freq=FLOATS, dur=FLOATS)
def test_sinusoid_trajectory(amp, freq, dur):
    from gp_control.trajectories import JointSinusoid
    from gp_control.types import Reference

    robot = robots.load("wam4")
    try:
        tr = JointSinusoid(np.array(robot.q_center), np.full(4, amp), np.full(4, freq), duration=dur)
        tr.validate(robot, horizon=1.0)
    except DOCUMENTED:
        return
    r = Reference(4)
    tr.sample(0.5, r)
    assert np.all(np.isfinite(r.q)) and np.all(r.q >= robot.q_min) and np.all(r.q <= robot.q_max)
