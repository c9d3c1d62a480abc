"""The evaluation studies of ``gpc run identification``: feedforward + PD tracking with every model
(:func:`tracking_study`) and the smoother's jerk density (:func:`smoother_study`), each returning a dataclass.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gp_control.experiments.dynamic_identification.identification_setup import SKIP, Setup, evaluate, states
from gp_control.experiments.dynamic_identification.identification_studies import (
    ExcitationResult, Heldout, nmse_list, param_error)

__all__ = ["TrackingResult", "SweepRow", "tracking_study", "smoother_study", "SMOOTHER_SWEEP"]

#: jerk densities of the smoother sweep [rad²/s⁵]
SMOOTHER_SWEEP = (1e2, 1e3, 1e4, 1e5, 1e6)


# ------------------------------------------------------------------------------------------------- tracking
@dataclass
class TrackingResult:
    """Per-joint tracking MSE [rad²] per test: of each identified model and of the comparison models.

    Parameters
    ----------
    identified : dict
        Excitation -> test -> MSE of the model identified from it.
    cad : dict
        Test -> MSE of the CAD model.
    rigid_only : dict
        Test -> MSE of the main model without its friction.
    cad_with_identified_friction : dict
        Test -> MSE of the CAD rigid body with the main model's friction.
    stribeck : dict
        Test -> MSE of the model with the Stribeck column (None if it failed).
    """

    identified: dict = field(default_factory=dict)        # excitation -> test -> per-joint MSE
    cad: dict = field(default_factory=dict)
    rigid_only: dict = field(default_factory=dict)
    cad_with_identified_friction: dict = field(default_factory=dict)
    stribeck: dict = field(default_factory=dict)

    def improvement(self, tests) -> dict:
        """Test -> mean-over-joints MSE of the CAD model / of the ``fourier_opt`` model.

        Parameters
        ----------
        tests : sequence of str
            The test trajectories.

        Returns
        -------
        dict
            Test -> ratio.
        """
        return {tn: float(np.mean(self.cad[tn]) / np.mean(self.identified["fourier_opt"][tn])) for tn in tests}


def tracking_study(s: Setup, c, trajs: dict, models: dict, stribeck_model, bar) -> TrackingResult:
    """Feedforward + PD on every test with every identified model, the CAD model, the main model without
    friction, CAD + the main model's friction and the model with the Stribeck column.

    Parameters
    ----------
    s : Setup
        The robot's set-up.
    c : Config
        The options.
    trajs : dict
        The trajectories.
    models : dict
        Excitation -> identified model (``fourier_opt`` included).
    stribeck_model : identification.IdentifiedModel or None
        The model with the Stribeck column.
    bar : tqdm.tqdm
        Progress bar (one step per run).

    Returns
    -------
    TrackingResult
        The MSEs.
    """
    import identification as ident

    r = TrackingResult(identified={exc: {} for exc in models})
    main = models["fourier_opt"]
    cad_friction = ident.IdentifiedModel(s.cad, main.friction)     # CAD rigid body + identified friction

    def ev(model, tn):
        bar.update()
        return evaluate(s, model, trajs[tn], c.test_seconds, c.omega, c.seed)

    for tn in c.tests:
        for exc, model in models.items():
            r.identified[exc][tn] = ev(model, tn)
        r.cad[tn] = ev(s.cad, tn)
        r.rigid_only[tn] = ev(main.rigid, tn)
        r.cad_with_identified_friction[tn] = ev(cad_friction, tn)
        r.stribeck[tn] = ev(stribeck_model, tn) if stribeck_model is not None else None
    return r


# ------------------------------------------------------------------------------------------------- smoother
@dataclass
class SweepRow:
    """One jerk density of the smoother sweep: held-out nMSE (no truth needed) and q̇, q̈ errors (truth).

    Parameters
    ----------
    jerk_density : float
        The density [rad²/s⁵].
    torque_nmse_heldout_mean : float
        Joint-mean held-out nMSE of the WLS model.
    v_rms_error, a_rms_error : list of float
        RMS error of the smoothed q̇ [rad/s] and q̈ [rad/s²] against the truth, per joint.
    param_error : float
        ‖β̂ − β‖ / ‖β‖ of the WLS estimate.
    """

    jerk_density: float
    torque_nmse_heldout_mean: float
    v_rms_error: list
    a_rms_error: list
    param_error: float


def smoother_study(s: Setup, main: ExcitationResult, held: Heldout) -> list:
    """Identify (WLS) from the main run smoothed with each density of :data:`SMOOTHER_SWEEP`.

    Parameters
    ----------
    s : Setup
        The robot's set-up.
    main : ExcitationResult
        The ``fourier_opt`` identification (its states at the configured density are reused).
    held : Heldout
        The held-out data (likewise).

    Returns
    -------
    list of SweepRow
        One row per density.
    """
    import identification as ident
    from gp_control.experiments.metrics import rms

    rec, rec_h = main.rec, held.rec
    known = {s.processing.jerk_density: (main.states, held.states)}
    rows = []
    sl = slice(int(round(SKIP / rec.meta["dt"])), -int(round(SKIP / rec.meta["dt"])))
    for qc in SMOOTHER_SWEEP:
        proc = ident.Processing(jerk_density=qc, cutoff_hz=s.processing.cutoff_hz, rate_hz=s.processing.rate_hz)
        st, st_h = known[qc] if qc in known else (states(s, rec, qc), states(s, rec_h, qc))
        eq = ident.equations(s.obs, rec, proc, states=st)
        eqh = ident.equations(s.obs, rec_h, proc, states=st_h)
        est = ident.wls(s.base.columns(eq.W), eq.y, s.robot.n)
        pred = (s.base.columns(eqh.W) @ est.beta).reshape(-1, s.robot.n)
        q, v, a = st
        rows.append(SweepRow(qc, float(np.mean(nmse_list(pred, eqh.y.reshape(pred.shape)))),
                             rms((v - rec.v)[sl], axis=0).tolist(),
                             rms((a - rec.a)[sl], axis=0).tolist(),
                             param_error(s, est.beta)["relative_norm"]))
    return rows
