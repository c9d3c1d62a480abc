"""``gpc run identification``: safe exploration, dynamic identification and which excitation gives the model.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/identification.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.

The package: :mod:`.identification_setup` (the robot's preset and the pieces: design, trajectories, exploration,
evaluation), :mod:`.identification_studies` (the studies, each returning a dataclass), :mod:`.identification_robot`
(one robot's studies in order) and :mod:`.identification_report` (text, units, keys, figures).

Source: the WAM robust-exploration thesis, §4 (identification protocol, Fig. 4.6/4.7).
"""
from __future__ import annotations

from dataclasses import dataclass

from gp_control.experiments.config import ExperimentConfig, param
from gp_control.experiments.dynamic_identification.identification_setup import SKIP, robot_spec_error

__all__ = ["Config", "run", "report", "NAME", "HELP", "DESCRIPTION", "DOCS", "ROBOTS", "EXCITATIONS", "TESTS"]

NAME = "identification"
HELP = "dynamic identification from safe (sliding-mode) exploration, scored by held-out torques and tracking"
DESCRIPTION = ("Explores each robot with sliding mode on a perturbed CAD model (an optimized Fourier series and "
               "other excitations), identifies its dynamics from encoder data (least squares, weighted, "
               "physically consistent) and scores each model by held-out torques and feedforward + PD tracking "
               "against the CAD model. A robot is a shipped name, a sidecar .json or a URDF; its settings come "
               "from the sidecar's presets or from rules on its limits.")
DOCS = "experiments/identification"  # its page of the documentation: docs/<DOCS>.md

ROBOTS = ("iiwa7", "wam4")
EXCITATIONS = ("circle", "figure8", "cosine0", "fourier_opt", "fourier_half_freq", "fourier_half_amp",
               "fourier_n1", "fourier_thesis")
TESTS = ("circle", "figure8", "cosine0", "fourier_opt")


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc run identification``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    robots : tuple of str, optional
        Robots: shipped names, sidecar .json or .urdf/.xml paths.
    excitation_seconds : float, optional
        Length of each exploration run [s]. Full run: ``30.0``; quick run: ``4.0``.
    test_seconds : float, optional
        Length of each tracking run [s]. Full run: ``20.0``; quick run: ``2.0``.
    heldout_seconds : float, optional
        Length of the held-out run (cosine class 1) [s]. Full run: ``20.0``; quick run: ``3.0``.
    maxiter : int, optional
        SLSQP iterations of the excitation design. Full run: ``150``; quick run: ``4``.
    torque_fraction : float, optional
        Design torque limit as a share of τ_max.
    jerk_density : float, optional
        Jerk density of the RTS smoother [rad²/s⁵].
    cutoff_hz : float, optional
        Cut-off of the parallel filter [Hz].
    rate_hz : float, optional
        Rate of the identification rows [Hz].
    model_error : float, optional
        Relative perturbation of the CAD model.
    omega : float, optional
        Bandwidth of the tracking PD [rad/s].
    smoother_sweep : bool, optional
        Sweep the smoother's jerk density. Full run: ``True``; quick run: ``False``.
    excitations : tuple of str, optional
        Excitations to identify from.
    tests : tuple of str, optional
        Test trajectories of the tracking runs.
    """
    robots: tuple[str, ...] = param(ROBOTS, "robots: shipped names, sidecar .json or .urdf/.xml paths",
                                    check=robot_spec_error)
    # lo = 2 s: more than the 0.5 s trimmed at both ends plus the start-up
    excitation_seconds: float = param(30.0, "length of each exploration run", unit="s",
                                      lo=2.0, hi=600.0, quick=4.0)
    test_seconds: float = param(20.0, "length of each tracking run", unit="s", lo=1.0,
                                hi=600.0, quick=2.0)
    heldout_seconds: float = param(20.0, "length of the held-out run (cosine class 1)", unit="s",
                                   lo=2.0, hi=600.0, quick=3.0)
    maxiter: int = param(150, "SLSQP iterations of the excitation design", lo=1, hi=5000, quick=4)
    torque_fraction: float = param(0.7, "design torque limit as a share of τ_max",
                                unit="1", lo=0.05, hi=1.0)
    jerk_density: float = param(1e4, "jerk density of the RTS smoother", unit="rad²/s⁵",
                                lo=0.0, lo_open=True)
    cutoff_hz: float = param(5.0, "cut-off of the parallel filter", unit="Hz",
                             lo=0.0, lo_open=True, hi=100.0)
    rate_hz: float = param(200.0, "rate of the identification rows", unit="Hz", lo=1.0,
                           hi=1000.0)
    model_error: float = param(0.2, "relative perturbation of the CAD model", unit="1", lo=0.0, hi=1.0,
                               hi_open=True)
    omega: float = param(10.0, "bandwidth of the tracking PD", unit="rad/s",
                         lo=0.0, lo_open=True, hi=200.0)
    smoother_sweep: bool = param(True, "sweep the smoother's jerk density",
                                 quick=False)
    excitations: tuple[str, ...] = param(EXCITATIONS, "excitations to identify from", choices=EXCITATIONS)
    tests: tuple[str, ...] = param(TESTS, "test trajectories of the tracking runs", choices=TESTS)

    def validate(self) -> None:
        """Cross-field checks of the options (raise :class:`~gp_control.experiments.config.ConfigError`)."""
        from gp_control.experiments.config import ConfigError

        if "fourier_opt" not in self.excitations:
            raise ConfigError("excitations", "must include fourier_opt (it is also a test trajectory and the "
                                             "reference of the held-out and parameter metrics)")



def run(config: Config, progress: bool = False):
    """Excite, record, identify and validate every robot of the config.

    Pure: no printing, no files written.

    Parameters
    ----------
    config : Config
        The validated options.
    progress : bool, optional
        Show progress bars.

    Returns
    -------
    gp_control.experiments.Results
        Metrics, figures and data; the CLI writes them to ``--out``.
    """
    from threadpoolctl import threadpool_limits

    import identification as ident
    from gp_control.experiments.dynamic_identification import identification_report as R
    from gp_control.experiments.dynamic_identification.identification_robot import run_robot
    from gp_control.experiments.results import Results, failure

    c = config
    results, out, recordings, failures, failed_robots = {}, {}, {}, [], {}
    with threadpool_limits(1):          # small dense algebra throughout: one BLAS thread is much faster
        for spec in c.robots:
            try:
                r = run_robot(spec, c, progress, failures)
            except (ident.SolverFailed, ident.ExcitationFailed) as exc:   # the other robots still run
                failures.append(failure(f"{spec}: every metric (its main excitation design or estimate failed)",
                                        exc))
                failed_robots[spec] = failures[-1]["reason"]
                continue
            results[r.label], out[r.label] = r, r.metrics()
            recordings.update(r.recordings())
    metrics = {"robots": out, "failed_robots": failed_robots, "goals": _goals(out), "tests": list(c.tests),
               "skip_s": SKIP,
               "processing": {"jerk_density": c.jerk_density, "cutoff_hz": c.cutoff_hz, "rate_hz": c.rate_hz}}
    data = {f"{rn}/heldout/{k}": v for rn, r in results.items() for k, v in r.series().items()}
    return Results(metrics=metrics, units=R.units(), keys=R.keys(),
                   figures=R.figures(out, results, c.tests, c.smoother_sweep), data=data or None,
                   recordings=recordings, failures=failures)


def _goals(out: dict) -> dict:
    """The issue's goals per robot: cond ≤ 100, held-out nMSE ≤ 1 %, tracking ≥ 5× better than CAD."""
    return {rn: {"cond_optimized_le_100": m["cond_optimized"] <= 100.0,
                 "torque_nmse_heldout_le_1pct": max(m["torque_nmse_heldout"]) <= 0.01,
                 "tracking_improvement_ge_5x": min(m["improvement_over_cad"].values()) >= 5.0}
            for rn, m in out.items()}


def report(results) -> str:
    """The terminal report of a run: the measured table and where the figures are.

    Parameters
    ----------
    results : gp_control.experiments.Results
        What :func:`run` returned.

    Returns
    -------
    str
        The text ``gpc`` prints.
    """
    from gp_control.experiments.dynamic_identification.identification_report import report as text

    return text(results)
