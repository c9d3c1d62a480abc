"""The closed-loop experiment runner: the one place that owns time and the step counter.

One control step (period ``plant.dt``)::

    q_meas = plant.read()                   # encoder positions only
    state  = estimator.update(q_meas, τ_{k-1})
    ref    = trajectory.sample(t_k)
    τ_k    = controller.compute(t_k, state, ref)
    plant.write(τ_k); plant.advance()
    recorder row k  (preallocated arrays)

The recording stores the plant's truth (for metrics only) beside what the controller saw.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from gp_control.types import JointState, Reference

__all__ = ["simulate", "Recording", "tracking_metrics", "TruthState"]


class TruthState:
    """'Exact state' source: reads the plant's true q, q̇ (for the nominal-case experiments and tests)."""

    def __init__(self, plant):
        self.plant = plant
        self.n = plant.n
        self.state = JointState(plant.n)

    def reset(self, q0=None, v0=None) -> None:
        self.plant.truth_into(self.state.q, self.state.v)

    def update(self, q_meas, tau=None) -> JointState:
        self.plant.truth_into(self.state.q, self.state.v)
        return self.state


@dataclass
class Recording:
    """Arrays of one closed-loop run, shape (steps, n) unless noted. Truth columns are for metrics only."""

    t: np.ndarray
    q: np.ndarray            # true positions
    v: np.ndarray            # true velocities
    a: np.ndarray            # true accelerations at the start of each period
    q_meas: np.ndarray       # encoder readings
    q_hat: np.ndarray        # what the controller saw
    v_hat: np.ndarray
    a_hat: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    tau: np.ndarray          # commanded
    tau_applied: np.ndarray  # after saturation
    u: np.ndarray            # outer-loop acceleration (zeros if the controller has none)
    meta: dict = field(default_factory=dict)

    ARRAYS = ("t", "q", "v", "a", "q_meas", "q_hat", "v_hat", "a_hat", "q_d", "v_d", "a_d", "tau",
              "tau_applied", "u")

    @property
    def e(self) -> np.ndarray:
        """Tracking error e = q_d − q (true)."""
        return self.q_d - self.q

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, meta=json.dumps(self.meta, default=_jsonable),
                            **{k: getattr(self, k) for k in self.ARRAYS})
        return path

    @staticmethod
    def load(path) -> "Recording":
        with np.load(path, allow_pickle=False) as z:
            return Recording(**{k: z[k] for k in Recording.ARRAYS}, meta=json.loads(str(z["meta"])))


def simulate(plant, controller, trajectory, seconds: float, *, estimator=None, q0=None, v0=None,
             events: Iterable[tuple[float, Callable]] = (), observer: Callable | None = None,
             progress: bool | str = False) -> Recording:
    """Run ``controller`` on ``plant`` tracking ``trajectory`` for ``seconds``.

    Parameters
    ----------
    estimator : state source: ``None``/``"encoder"`` = backward differences of the encoder
        (:class:`~gp_control.estimation.FiniteDifference`), ``"kalman"`` = the steady-state encoder-only Kalman
        filter matched to the plant's encoder (:func:`~gp_control.estimation.kalman_for_plant`), ``"truth"`` = the
        plant's exact state, or any :class:`gp_control.types.Estimator` (``update(q_meas, tau_prev)``). It is
        reset at the first encoder reading with velocity q̇_d(0) (the reference is known to the controller).
    q0, v0 : initial plant state (default: on the reference, q_d(0), q̇_d(0)).
    events : ``(time, fn)`` pairs; ``fn(plant)`` runs once at the first step with t >= time (e.g. a payload).
    observer : ``fn(k, t, state, ref, tau)`` called every step after the controller (learners hook in here).
    progress : show a tqdm bar (``True`` or a description string).
    """
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be a duration > 0; got {seconds!r}")
    n, dt = plant.n, plant.dt
    for obj, what in ((controller, "controller"), (trajectory, "trajectory")):
        if obj.n != n:
            raise ValueError(f"{what} is for {obj.n} joints; the plant has {n}")
    steps = int(round(seconds / dt))
    ref = Reference(n)
    trajectory.sample(0.0, ref)
    plant.reset(ref.q.copy() if q0 is None else q0, ref.v.copy() if v0 is None and q0 is None else v0)
    if estimator is None or estimator == "encoder":
        from gp_control.estimation import FiniteDifference

        est = FiniteDifference(n, dt)
    elif estimator == "kalman":
        from gp_control.estimation import kalman_for_plant

        est = kalman_for_plant(plant)
    elif estimator == "truth":
        est = TruthState(plant)
    elif isinstance(estimator, str):
        raise ValueError(f"estimator must be None, 'encoder', 'kalman', 'truth' or an Estimator; got {estimator!r}")
    else:
        est = estimator
    est_name = "truth" if isinstance(est, TruthState) else type(est).__name__
    qm = np.zeros(n)
    plant.read(qm)
    try:
        est.reset(qm.copy(), v0=ref.v.copy())
    except TypeError:  # an estimator whose reset takes q0 only
        est.reset(qm.copy())
    controller.reset()

    rec = Recording(t=np.arange(steps) * dt, **{k: np.zeros((steps, n)) for k in Recording.ARRAYS if k != "t"},
                    meta={"robot": plant.robot.name, "dt": dt, "seconds": steps * dt, "estimator": est_name,
                          "controller": type(controller).__name__})
    pending = sorted(events, key=lambda e: e[0])
    tau = np.zeros(n)
    tau_prev = np.zeros(n)
    has_u = isinstance(getattr(controller, "u", None), np.ndarray)
    it = range(steps)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=progress if isinstance(progress, str) else "simulate", unit="step",
                  mininterval=0.5, leave=False)
    for k in it:
        t = k * dt
        while pending and t >= pending[0][0] - 1e-12:
            pending.pop(0)[1](plant)
        plant.read(qm)
        state = est.update(qm, tau_prev)
        trajectory.sample(t, ref)
        controller.compute(t, state, ref, tau)
        if observer is not None:
            observer(k, t, state, ref, tau)
        plant.write(tau)
        plant.truth_into(q=rec.q[k], v=rec.v[k], tau=rec.tau_applied[k])
        rec.q_meas[k] = qm
        rec.q_hat[k], rec.v_hat[k], rec.a_hat[k] = state.q, state.v, state.a
        rec.q_d[k], rec.v_d[k], rec.a_d[k] = ref.q, ref.v, ref.a
        rec.tau[k] = tau
        if has_u:
            rec.u[k] = controller.u
        plant.advance()
        plant.truth_into(a=rec.a[k])
        np.copyto(tau_prev, rec.tau_applied[k])
    return rec


def tracking_metrics(rec: Recording, skip: float = 0.0) -> dict:
    """Per-joint RMS and peak tracking error [rad], RMS over time of ‖q_d − q‖, peak torque, chattering.

    ``skip`` seconds at the start are excluded (transients); chattering = mean |τ_k − τ_{k−1}| per joint.
    """
    k0 = int(round(skip / rec.meta.get("dt", rec.t[1] - rec.t[0] if len(rec.t) > 1 else 1.0)))
    e = rec.e[k0:]
    tau = rec.tau_applied[k0:]
    return {
        "rms_error": np.sqrt(np.mean(e ** 2, axis=0)).tolist(),
        "rms_error_norm": float(np.sqrt(np.mean(np.sum(e ** 2, axis=1)))),
        "max_error": np.max(np.abs(e), axis=0).tolist(),
        "peak_torque": np.max(np.abs(tau), axis=0).tolist(),
        "chattering": np.mean(np.abs(np.diff(tau, axis=0)), axis=0).tolist() if len(tau) > 1 else [0.0] * e.shape[1],
    }


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")
