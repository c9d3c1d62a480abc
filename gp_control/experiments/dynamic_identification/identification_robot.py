"""One robot of ``gpc run identification``: the studies in order (:func:`run_robot`) and their typed result.

:class:`RobotResult` holds the studies' results; :meth:`RobotResult.metrics` is the robot's entry of
``metrics.json`` and :meth:`RobotResult.series` the held-out torques of the figures and ``data.npz``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gp_control.experiments.dynamic_identification import identification_evaluation as E
from gp_control.experiments.dynamic_identification import identification_studies as S
from gp_control.experiments.dynamic_identification.identification_setup import SKIP, Setup

__all__ = ["RobotResult", "run_robot"]


@dataclass
class RobotResult:
    """Every study's result for one robot.

    Parameters
    ----------
    label : str
        The robot's key in the metrics (its name).
    setup : Setup
        The robot's set-up.
    design : DesignResult
        The excitation design.
    held : Heldout
        The held-out run.
    excitations : dict
        Excitation -> :class:`ExcitationResult` (those whose estimate succeeded).
    friction : FrictionResult
        The friction comparison.
    tracking : TrackingResult
        The feedforward + PD runs.
    sweep : list of SweepRow or None
        The smoother sweep (None when not run).
    tests : tuple of str
        The test trajectories.
    torque_fraction : float
        Torque limit of the design as a fraction of τ_max.
    """

    label: str
    setup: Setup
    design: S.DesignResult
    held: S.Heldout
    excitations: dict
    friction: S.FrictionResult
    tracking: E.TrackingResult
    sweep: list | None
    tests: tuple
    torque_fraction: float

    @property
    def main(self) -> S.ExcitationResult:
        """The identification from the optimized series."""
        return self.excitations["fourier_opt"]

    def series(self) -> dict:
        """The held-out run's filtered torque, the identified and the CAD prediction at the rows.

        Returns
        -------
        dict
            ``t``, ``measured``, ``identified``, ``cad`` (arrays, torques shape ``(rows, n)``).
        """
        n, W = self.setup.robot.n, self.held.eq.W
        return {"t": self.held.eq.t, "measured": self.held.y,
                "identified": (W @ self.main.model.theta).reshape(-1, n),
                "cad": (W @ self.setup.prior).reshape(-1, n)}

    def _design_metrics(self) -> dict:
        s, opt, n1 = self.setup, self.design.opt, self.design.n1
        return {"N": opt.design.N, "omega_f": opt.design.omega_f, "period": opt.design.period,
                "a_max": s.preset.a_max, "tau_limit": (self.torque_fraction * s.robot.tau_max).tolist(),
                "iterations": opt.iterations, "evaluations": opt.evaluations, "success": opt.success,
                "message": opt.message, "shrink": opt.shrink, "history": opt.history,
                "q0": opt.series.q0.tolist(), "a": opt.series.a.tolist(), "b": opt.series.b.tolist(),
                "cond_n1_initial": n1.cond_initial if n1 is not None else None,
                "cond_n1_optimized": n1.cond_optimized if n1 is not None else None,
                "limits": {"q_lo": s.limits.q_min.tolist(), "q_hi": s.limits.q_max.tolist(),
                           "v_max": s.limits.v_max.tolist(), "a_max": s.limits.a_max.tolist()}}

    def _estimate_table(self) -> dict:
        import identification as ident

        s, est = self.setup, self.main.estimates
        return {"names": list(s.base.names), "expressions": list(s.base.expressions), "true": s.beta_true.tolist(),
                "ols": est["ols"].beta.tolist() if est["ols"] is not None else None,
                "wls": est["wls"].beta.tolist(), "consistent": est["consistent"].beta.tolist(),
                "rel_std_percent": est["wls"].rel_std.tolist(), "std": est["wls"].std.tolist(),
                "lmi_margins": ident.lmi_margins(s.obs, self.main.model.theta)}

    def metrics(self) -> dict:
        """The robot's entry of ``metrics.json`` (keys and units: the run's ``keys`` and ``units``).

        Returns
        -------
        dict
            JSON-ready metrics.
        """
        s, held, t = self.setup, self.held, self.tracking
        per_exc = {e: r.row for e, r in self.excitations.items()}
        q, v, a = held.states
        k0 = int(round(SKIP / held.rec.meta["dt"]))
        raw_pred = s.obs.torque(self.main.model.theta, q[k0:-k0], v[k0:-k0], a[k0:-k0])
        sr = self.series()
        return {
            "cond_initial": self.design.opt.cond_initial,
            "cond_optimized": self.design.opt.cond_optimized,
            "torque_nmse_heldout": S.nmse_list(sr["identified"], held.y),
            "tracking_mse": t.identified,
            "cad_tracking_mse": t.cad,
            "rigid_only_tracking_mse": t.rigid_only,
            "cad_with_identified_friction_tracking_mse": t.cad_with_identified_friction,
            "stribeck_tracking_mse": t.stribeck,
            "improvement_over_cad": t.improvement(self.tests),
            "cad_torque_nmse_heldout": S.nmse_list(sr["cad"], held.y),
            "torque_nmse_heldout_unfiltered": S.nmse_list(raw_pred, held.rec.tau_applied[k0:-k0]),
            "torque_nmse_heldout_by_excitation": {e: r["torque_nmse_heldout"] for e, r in per_exc.items()},
            "parameter_error": {e: r["parameter_error"] for e, r in per_exc.items()},
            "excitations": per_exc,
            "skipped_excitations": self.design.skipped,
            "cond": self.design.cond,
            "thesis_cond_reported": S.THESIS_COND,
            "design": self._design_metrics(),
            "base": {"rank": s.base.rank, "standard_parameters": s.obs.p, "gap": s.base.gap,
                     "regrouping_error": s.base.regrouping_error},
            "estimates_fourier_opt": self._estimate_table(),
            "friction": self.friction.metrics,
            "smoother_sweep": None if self.sweep is None else [dict(vars(r)) for r in self.sweep],
            "joint_names": list(s.robot.joint_names),
        }

    def recordings(self) -> dict:
        """The main exploration and the held-out run, for ``--out`` (``.npz``).

        Returns
        -------
        dict
            Name -> recording.
        """
        rn = self.label
        return {f"exploration_{rn}": self.main.rec, f"heldout_{rn}": self.held.rec}


def run_robot(spec: str, c, progress: bool, failures: list) -> RobotResult:
    """Every study of one robot. Failed sub-problems are appended to ``failures``: a failed estimate of a side
    excitation drops that excitation; a failed main design or main estimate (``fourier_opt``) raises.

    Parameters
    ----------
    spec : str
        The robot: a shipped name, a sidecar ``.json`` or a ``.urdf``/``.xml`` path.
    c : Config
        The options.
    progress : bool
        Show a progress bar.
    failures : list
        Where failed sub-problems are recorded.

    Returns
    -------
    RobotResult
        The studies' results.
    """
    import identification as ident
    import robots
    from tqdm import tqdm

    robot = robots.load(spec)
    s = Setup(robot, c.model_error, c.seed,
              ident.Processing(jerk_density=c.jerk_density, cutoff_hz=c.cutoff_hz, rate_hz=c.rate_hz))
    d = S.design_study(s, c, failures)
    excitations = [e for e in c.excitations if e in d.trajectories]
    bar = tqdm(total=len(excitations) + 1 + (len(excitations) + 4) * len(c.tests), desc=robot.name, unit="run",
               disable=not progress, mininterval=0.5)
    held = S.heldout_study(s, c, d.trajectories)
    bar.update()
    done = {}
    for exc in excitations:
        r = S.excitation_study(s, c, exc, d.trajectories[exc], held, failures)
        if r is not None:
            done[exc] = r
        bar.update(1 if r is not None else 1 + len(c.tests))
    fr = S.friction_study(s, done["fourier_opt"], held, failures)
    tr = E.tracking_study(s, c, d.trajectories, {e: r.model for e, r in done.items()}, fr.stribeck_model, bar)
    bar.close()
    sweep = E.smoother_study(s, done["fourier_opt"], held) if c.smoother_sweep else None
    return RobotResult(robot.name, s, d, held, done, fr, tr, sweep, tuple(c.tests), c.torque_fraction)
