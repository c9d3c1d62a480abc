r"""``gpc run estimator``: q̇ and q̈ from quantized encoder positions — Kalman filters and smoothers vs baselines.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/estimator.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param

NAME = "estimator"
HELP = ("encoder-only q̇/q̈ estimation benchmark: Kalman filters, fixed-lag/RTS smoothers vs finite "
        "differences, Butterworth, Savitzky-Golay (iiwa7 multi-sine, pendubot swing-up)")
DESCRIPTION = ("Encoder-only velocity and acceleration estimation: the kinematic and model-based Kalman filters, the "
               "fixed-lag and RTS smoothers, finite differences, Butterworth and Savitzky-Golay differentiators, "
               "each tuned per joint against the truth, on the iiwa (multi-sine) and the Pendubot (swing-up), for "
               "several encoder resolutions with and without noise.")
DOCS = "experiments/estimator"  # its page of the documentation: docs/<DOCS>.md

DT = 1e-3
SKIP_S = 0.5
TAIL = 25
LAGS_MS = (5, 10, 20)
REF_COUNTS = 2**18          # the goals and the figures are scored at this resolution
ROBOTS = ("iiwa7", "pendubot")
#: methods drawn in the estimates figures (name, matplotlib style)
SHOWN = (("fd_butter", "C1"), ("kf_ca", "C0"), ("kf_model", "C4"), ("fls_20ms", "C2"), ("savgol", "C3:"))
WINDOW_S = 1.0              # length of the window shown in the estimates figures


def _has_reference_counts(counts) -> str | None:
    if REF_COUNTS not in counts:
        return (f"must include {REF_COUNTS} (2^18, where the goals and figures are scored); "
                f"got {','.join(map(str, counts))}")
    return None


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc run estimator``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    seconds : float, optional
        Signal length (the first 0.5 s are not scored) [s]. Full run: ``20.0``; quick run: ``3.0``.
    counts : tuple of int, optional
        Encoder resolutions, each run without and with noise [counts/rev]. Full run: ``(16384, 262144, 1048576)``;
        quick run: ``(262144,)``.
    noise : float, optional
        Encoder noise standard deviation of the noisy runs [rad].
    robots : tuple of str, optional
        Robots.
    frictionless : bool, optional
        Also the iiwa7 motion without plant friction at 2^18 (diagnostic). Full run: ``True``; quick run: ``False``.
    tuning_grid : {"fine", "coarse"}, optional
        Tuning grids of cutoffs, windows and spectral densities (coarse: about half the points). Full run: ``'fine'``;
        quick run: ``'coarse'``.
    """
    seconds: float = param(20.0, "signal length (the first 0.5 s are not scored)", unit="s", lo=SKIP_S + 1.0,
                           hi=600.0, quick=3.0)
    counts: tuple[int, ...] = param((2**14, 2**18, 2**20), "encoder resolutions, each run without and with noise",
                                    unit="counts/rev", lo=2**8, hi=2**30, quick=(REF_COUNTS,),
                                    check=_has_reference_counts)
    noise: float = param(1e-5, "encoder noise standard deviation of the noisy runs", unit="rad", lo=0.0,
                         lo_open=True, hi=1e-2)
    robots: tuple[str, ...] = param(ROBOTS, "robots", choices=ROBOTS)
    frictionless: bool = param(True, "also the iiwa7 motion without plant friction at 2^18 (diagnostic)",
                               quick=False)
    tuning_grid: str = param("fine", "tuning grids of cutoffs, windows and spectral densities (coarse: about half "
                                     "the points)", choices=("fine", "coarse"), quick="coarse")


def tuning_grids(coarse: bool) -> dict[str, np.ndarray]:
    """The log grids every tunable parameter is chosen on (per joint).

    Parameters
    ----------
    coarse : bool
        About half the points (the quick default).

    Returns
    -------
    dict of str to numpy.ndarray
        Parameter name -> candidate values (cutoffs, windows, spectral densities).
    """
    return {
        "fd_butter_cutoff_hz": np.geomspace(2.0, 450.0, 12 if coarse else 28),
        "fd_butter_cascade_cutoff_hz": np.geomspace(2.0, 450.0, 8 if coarse else 16),
        "savgol_window": np.unique((np.geomspace(7, 401, 10 if coarse else 20) // 2 * 2 + 1).astype(int)),
        "kf_jerk_density": 10.0 ** np.arange(0.0, 9.01, 1.0 if coarse else 0.5),
        "kf_cj_snap_density": 10.0 ** np.arange(3.0, 13.01, 1.0 if coarse else 0.5),
        "kf_model_error_density": 10.0 ** np.arange(-2.0, 8.01, 2.0 if coarse else 1.0),
    }


# ------------------------------------------------------------------------------------------------ signals
def record_signal(robot_name: str, counts: int, noise: float, seconds: float, seed: int, friction: bool = True):
    """Simulate the benchmark motion (q_meas from the plant's encoders, truth recorded for scoring).

    A multi-sine under computed torque on a 10 %-perturbed model; the Pendubot swings under energy pumping.

    Parameters
    ----------
    robot_name : str
        A shipped robot.
    counts : int
        Encoder counts per revolution.
    noise : float
        Encoder noise standard deviation [rad].
    seconds : float
        Duration [s].
    seed : int
        Seed of the model perturbation and the encoder noise.
    friction : bool, optional
        Plant friction.

    Returns
    -------
    rec : gp_control.experiments.Recording
        The run.
    robot : robots.Robot
        The robot.
    model : robots.NominalModel
        The perturbed model the model-based filters use.
    """
    import robots
    from gp_control.control import ComputedTorque, EnergyPumping, critically_damped_gains
    from gp_control.experiments.runner import simulate
    from gp_control.trajectories import JointSinusoid

    robot = robots.load(robot_name)
    model = robots.NominalModel(robot).perturbed(0.1, seed)
    if robot_name == "pendubot":
        plant = robots.Plant(robot, dt=DT, counts_per_rev=counts, encoder_noise=noise, joint_limits=False,
                             seed=seed)
        ctrl = EnergyPumping(robots.NominalModel(robot))
        traj = JointSinusoid(np.zeros(robot.n), np.zeros(robot.n), 0.0)
        rec = simulate(plant, ctrl, traj, seconds, estimator="truth", q0=np.array([0.05, 0.0]),
                       v0=np.array([1.0, 0.0]))
    else:
        plant = robots.Plant(robot, dt=DT, counts_per_rev=counts, encoder_noise=noise, seed=seed,
                             friction="default" if friction else None)
        j = np.arange(robot.n)
        A = np.stack([0.30 - 0.02 * j, 0.08 - 0.004 * j, 0.015 + 0.0 * j])
        f = np.stack([0.20 + 0.03 * j, 0.90 + 0.11 * j, 2.50 + 0.25 * j])
        ph = np.stack([0.0 * j, 1.0 + 0.5 * j, 2.0 + 0.3 * j])
        traj = JointSinusoid(np.array(robot.q_home), A, f, ph, duration=seconds)
        traj.validate(robot)
        ctrl = ComputedTorque(model, *critically_damped_gains(20.0, robot.n))
        rec = simulate(plant, ctrl, traj, seconds, estimator="truth")
    return rec, robot, model


def nominal_friction(robot, factor: float = 0.8, v_smooth: float = 0.02):
    """A deliberately wrong 'data-sheet' friction model for the model-based filters.

    Viscous + Coulomb at ``factor`` of the plant's, no Stribeck peak, a wider tanh (the plant: static =
    1.3 x Coulomb, v_eps = 0.01 rad/s).

    Parameters
    ----------
    robot : robots.Robot
        Gives the plant's friction.
    factor : float, optional
        Share of the plant's levels.
    v_smooth : float, optional
        Smoothing velocity of the tanh [rad/s].

    Returns
    -------
    robots.FrictionKernel
        ``friction(v, out)``.
    """
    import robots

    f = robot.friction
    params = robots.FrictionParams.create(robot.n, f.viscous * factor, f.coulomb * factor, None,
                                          v_smooth=v_smooth)
    return robots.FrictionKernel(params)


def _timed_loop(est, rows, tau_rows=None, repeats: int = 3, max_steps: int = 4000) -> float:
    """Median µs per ``est.update`` over ``repeats`` passes of up to ``max_steps`` samples (the loop's own
    overhead, ~0.05 µs, included). The cores are shared, so the median of a few passes is what is reported."""
    n_steps = min(len(rows) - 1, max_steps)
    times = []
    for _ in range(repeats):
        est.reset(rows[0])
        upd = est.update
        if tau_rows is None:
            t0 = time.perf_counter()
            for k in range(1, n_steps + 1):
                upd(rows[k])
        else:
            t0 = time.perf_counter()
            for k in range(1, n_steps + 1):
                upd(rows[k], tau_rows[k - 1])
        times.append((time.perf_counter() - t0) / n_steps * 1e6)
    return float(np.median(times))


# ------------------------------------------------------------------------------------------------ evaluation
class _Scorer:
    """Collects the metrics rows of one signal (and the traces of the figure's methods)."""

    def __init__(self, rec, label, counts, noise, keep_traces):
        from gp_control.experiments.metrics import rms, rmse, xcorr_delay

        self._rms, self._rmse, self._delay = rms, rmse, xcorr_delay
        self.V, self.A = rec.v, rec.a
        N, self.n = self.V.shape
        self.ev = slice(int(round(SKIP_S / DT)), N - TAIL)
        self.head = dict(robot=label, n_joints=self.n)
        self.counts, self.noise = int(counts), float(noise)
        self.keep = keep_traces
        self.rows, self.traces = [], {}

    def add(self, method, causal, v, a, us, latency, **params):
        ev, V, A = self.ev, self.V, self.A
        self.rows.append(dict(
            **self.head, method=method, causal=causal, counts_per_rev=self.counts, noise=self.noise,
            rmse_qd=self._rmse(v[ev], V[ev]), rmse_qdd=self._rmse(a[ev], A[ev]),
            lag_ms=1e3 * self._delay(a[ev], A[ev], DT), lag_qd_ms=1e3 * self._delay(v[ev], V[ev], DT),
            latency_ms=latency, us_per_step=us, rmse_qdd_per_joint=self._rms(a[ev] - A[ev], axis=0).tolist(),
            params={k: (np.asarray(x).tolist() if isinstance(x, np.ndarray) else x) for k, x in params.items()}))
        if self.keep:
            self.traces[method] = (v, a)


def evaluate_signal(rec, robot, model, counts, noise, grids, keep_traces: bool = False, label=None):
    """All methods on one recorded signal.

    Every tunable parameter is chosen per joint on its grid of ``grids`` (:func:`tuning_grids`) by
    :func:`gp_control.estimation.tuning.tune_per_joint` against the plant's truth.

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The signal (:func:`record_signal`).
    robot : robots.Robot
        The robot.
    model : robots.NominalModel
        The model of the model-based filters.
    counts : int
        Encoder counts per revolution.
    noise : float
        Encoder noise standard deviation [rad].
    grids : dict
        From :func:`tuning_grids`.
    keep_traces : bool, optional
        Also return every method's estimates (for the figures).
    label : str, optional
        Name of the signal in the rows (default: the robot's).

    Returns
    -------
    rows : list of dict
        One metrics row per method.
    traces : dict or None
        Method -> (q̇, q̈) estimates, when ``keep_traces``.
    """
    from gp_control.estimation import (
        ButterworthDifferentiator,
        EncoderKalmanFilter,
        FilterpyKalmanFilter,
        FiniteDifference,
        FixedLagSmoother,
        design_kinematic,
        fd_butterworth,
        fixed_lag_batch,
        rts_smooth,
        savitzky_golay,
        steady_rts,
    )
    from gp_control.estimation.tuning import (
        kalman_grid,
        replay,
        replay_smoothed,
        tune_pair_per_joint,
        tune_per_joint,
    )

    Z = np.array(rec.q_meas)
    V, A = rec.v, rec.a
    N, n = Z.shape
    out = _Scorer(rec, label or robot.name, counts, noise, keep_traces)
    ev, add = out.ev, out.add
    rows_z = list(Z)

    # --- finite differences
    fd = FiniteDifference(n, DT)
    v, a = replay(fd, Z)
    add("fd", True, v, a, _timed_loop(fd, rows_z), 0.0)

    # --- FD + Butterworth: cutoffs per joint (q̇ by q̇ RMSE, q̈ by q̈ RMSE); cascade: both cutoffs for q̈
    fc_v, fc_a = tune_per_joint(grids["fd_butter_cutoff_hz"], lambda fc: fd_butterworth(Z, DT, fc, fc), (V, A), ev)
    bw = ButterworthDifferentiator(n, DT, fc_v.value, fc_a.value)
    v, a = replay(bw, Z)
    add("fd_butter", True, v, a, _timed_loop(bw, rows_z), 0.0, fc_v_hz=fc_v.value, fc_a_hz=fc_a.value)

    g2 = grids["fd_butter_cascade_cutoff_hz"]
    best = tune_pair_per_joint(g2, g2, lambda fv, fa: fd_butterworth(Z, DT, fv, fa, cascade=True)[1], A, ev)
    bwc = ButterworthDifferentiator(n, DT, best.first, best.second, cascade=True)
    v, a = replay(bwc, Z)
    add("fd_butter_cascade", True, v, a, _timed_loop(bwc, rows_z), 0.0, fc_v_hz=best.first, fc_a_hz=best.second)

    # --- Savitzky–Golay (offline): odd windows per joint
    w_v, w_a = tune_per_joint(grids["savgol_window"], lambda w: savitzky_golay(Z, DT, w, w), (V, A), ev)
    w_v, w_a = w_v.value.astype(int), w_a.value.astype(int)
    t0 = time.perf_counter()
    v, a = savitzky_golay(Z, DT, w_v, w_a)
    add("savgol", False, v, a, (time.perf_counter() - t0) / N * 1e6, None, window_v=w_v, window_a=w_a,
        polyorder=3)

    # --- Kalman, Wiener-acceleration model: one vectorized run over the spectral-density grid; its priors and
    # innovations tune the fixed-lag smoothers (batch form) and the RTS smoother (steady backward pass, exact for
    # a filter started at the steady covariance) without filtering again
    run = kalman_grid(Z, DT, grids["kf_jerk_density"], counts, noise, order=3)
    q_ca = tune_per_joint(run.grid, run.estimates(2), A, ev).value
    design = design_kinematic(n, DT, q_ca, counts, noise)
    kf = EncoderKalmanFilter(design)
    v, a = replay(kf, Z)
    add("kf_ca", True, v, a, _timed_loop(kf, rows_z), 0.0, jerk_density=q_ca)

    fp = FilterpyKalmanFilter(design)
    v, a = replay(fp, Z)
    add("filterpy_kf", True, v, a, _timed_loop(fp, rows_z, repeats=1, max_steps=1000), 0.0, jerk_density=q_ca)

    for L in LAGS_MS:
        lag = int(round(L * 1e-3 / DT))
        smoothed = run.split(fixed_lag_batch(run.design, run.x_prior, run.innovation, lag)[:, 2])
        q_l = tune_per_joint(run.grid, smoothed, A, ev).value
        del smoothed
        fls = FixedLagSmoother(EncoderKalmanFilter(design_kinematic(n, DT, q_l, counts, noise)), lag)
        v, a = replay_smoothed(fls, Z)
        add(f"fls_{L}ms", False, v, a, _timed_loop(fls, rows_z), float(L), jerk_density=q_l, lag_steps=lag)

    smoothed = run.split(steady_rts(run.design, run.x_post, run.x_prior)[:, 2])
    q_r = tune_per_joint(run.grid, smoothed, A, ev).value
    del smoothed, run
    t0 = time.perf_counter()
    tr = rts_smooth(design_kinematic(n, DT, q_r, counts, noise), Z)
    add("rts", False, tr.v, tr.a, (time.perf_counter() - t0) / N * 1e6, None, jerk_density=q_r)

    # --- Wiener-jerk model (4 states)
    run4 = kalman_grid(Z, DT, grids["kf_cj_snap_density"], counts, noise, order=4, smoother_inputs=False)
    q_cj = tune_per_joint(run4.grid, run4.estimates(2), A, ev).value
    del run4
    kf4 = EncoderKalmanFilter(design_kinematic(n, DT, q_cj, counts, noise, order=4))
    v, a = replay(kf4, Z)
    add("kf_cj", True, v, a, _timed_loop(kf4, rows_z), 0.0, snap_density=q_cj)

    _model_based(out, rec, robot, model, counts, noise, grids["kf_model_error_density"])
    return out.rows, (out.traces if keep_traces else None)


def _model_based(out, rec, robot, model, counts, noise, grid):
    """kf_model, kf_model_friction and the fixed-lag smoothers around the latter (rows appended to ``out``).

    Model-based prediction through the nominal rigid-body model (±10 %) and the torque applied over the last
    period; kf_model_friction adds a wrong-by-design nominal friction model (:func:`nominal_friction`). Each
    grid run of the friction variant records priors, innovations and inputs, so its fixed-lag smoothers are
    tuned from the batch form (q̈ = u_{k−1} + d_{k|k+L}) and then run online.
    """
    from gp_control.estimation import FixedLagSmoother, ModelBasedKalmanFilter, design_kinematic, fixed_lag_batch
    from gp_control.estimation.tuning import replay, replay_smoothed, tune_per_joint

    Z, A, TAU = np.array(rec.q_meas), rec.a, rec.tau_applied
    N, n = Z.shape
    rows_z, rows_tau = list(Z), list(TAU)
    lags = [int(round(L * 1e-3 / DT)) for L in LAGS_MS]

    for name, fric in (("kf_model", None), ("kf_model_friction", nominal_friction(robot))):
        smooth = fric is not None

        def grid_run(qm):
            dm = design_kinematic(n, DT, qm, counts, noise)
            kfm = ModelBasedKalmanFilter(dm, model, friction=fric)
            kfm.reset(rows_z[0])
            am = np.zeros((N, n))
            xp, nu_m, um = np.zeros((N, 3, n)), np.zeros((N, n)), np.zeros((N, n))
            xp[0] = kfm.x
            for k in range(1, N):
                st = kfm.update(rows_z[k], rows_tau[k - 1])
                am[k] = st.a
                if smooth:
                    xp[k], nu_m[k], um[k] = kfm.x_prior, kfm.innovation, kfm.u
            if not smooth:
                return am
            # q̈ = u_{k-1} + d_{k|k+L} for every lag
            return (am, *(fixed_lag_batch(dm, xp, nu_m, lag)[:, 2] + um for lag in lags))

        choice = tune_per_joint(grid, grid_run, A, out.ev)
        q_m = (choice[0] if smooth else choice).value
        kfm = ModelBasedKalmanFilter(design_kinematic(n, DT, q_m, counts, noise), model, friction=fric)
        v, a = replay(kfm, Z, TAU)
        desc = "rigid body perturbed 10%" + (", friction 0.8x Coulomb+viscous" if fric else "")
        out.add(name, True, v, a, _timed_loop(kfm, rows_z, rows_tau), 0.0, model_error_density=q_m,
                nominal_model=desc)
        if not smooth:
            continue
        for L, lag, ch in zip(LAGS_MS, lags, choice[1:]):
            q_l = ch.value
            fls = FixedLagSmoother(ModelBasedKalmanFilter(design_kinematic(n, DT, q_l, counts, noise), model,
                                                          friction=fric), lag)
            v, a = replay_smoothed(fls, Z, TAU)
            out.add(f"fls_model_{L}ms", False, v, a, _timed_loop(fls, rows_z, rows_tau), float(L),
                    model_error_density=q_l, lag_steps=lag, nominal_model=desc)


def goals(rows) -> list[dict]:
    """The issue's goals at 2^18 counts/rev, per robot and noise setting.

    Parameters
    ----------
    rows : list of dict
        The metrics rows of every signal.

    Returns
    -------
    list of dict
        Per robot and noise: the best baseline, causal, kinematic and smoothed methods, their ratios to the
        baseline and whether each goal is met.
    """
    out = []
    keys = sorted({(r["robot"], r["noise"]) for r in rows if r["counts_per_rev"] == REF_COUNTS})
    for robot, noise in keys:
        rs = {r["method"]: r for r in rows if r["robot"] == robot and r["noise"] == noise
              and r["counts_per_rev"] == REF_COUNTS}
        base = min((rs[m] for m in ("fd", "fd_butter", "fd_butter_cascade")), key=lambda r: r["rmse_qdd"])
        causal = min((rs[m] for m in ("kf_ca", "kf_cj", "kf_model", "kf_model_friction")),
                     key=lambda r: r["rmse_qdd"])
        kin = min((rs[m] for m in ("kf_ca", "kf_cj")), key=lambda r: r["rmse_qdd"])
        smooth = min((rs[f"fls{v}_{L}ms"] for L in LAGS_MS for v in ("", "_model")), key=lambda r: r["rmse_qdd"])
        smooth_kin = min((rs[f"fls_{L}ms"] for L in LAGS_MS), key=lambda r: r["rmse_qdd"])
        out.append(dict(
            robot=robot, noise=noise, counts_per_rev=REF_COUNTS,
            baseline=base["method"], baseline_rmse_qdd=base["rmse_qdd"], baseline_lag_ms=base["lag_ms"],
            causal=causal["method"], causal_rmse_qdd=causal["rmse_qdd"], causal_lag_ms=causal["lag_ms"],
            causal_ratio=causal["rmse_qdd"] / base["rmse_qdd"],
            causal_goal_met=bool(causal["rmse_qdd"] <= 0.5 * base["rmse_qdd"]
                                 and causal["lag_ms"] <= base["lag_ms"]),
            kinematic=kin["method"], kinematic_ratio=kin["rmse_qdd"] / base["rmse_qdd"],
            kinematic_lag_ms=kin["lag_ms"],
            kinematic_goal_met=bool(kin["rmse_qdd"] <= 0.5 * base["rmse_qdd"] and kin["lag_ms"] <= base["lag_ms"]),
            smoothed=smooth["method"], smoothed_rmse_qdd=smooth["rmse_qdd"],
            smoothed_ratio=smooth["rmse_qdd"] / base["rmse_qdd"],
            smoothed_goal_met=bool(smooth["rmse_qdd"] <= 0.25 * base["rmse_qdd"]),
            smoothed_kinematic=smooth_kin["method"], smoothed_kinematic_ratio=smooth_kin["rmse_qdd"] / base["rmse_qdd"],
            smoothed_kinematic_goal_met=bool(smooth_kin["rmse_qdd"] <= 0.25 * base["rmse_qdd"]),
            kf_ca_us_per_step=rs["kf_ca"]["us_per_step"], n_joints=rs["kf_ca"]["n_joints"],
        ))
    return out


GOAL_DEFINITIONS = {
    "causal": "best of kf_ca/kf_cj/kf_model/kf_model_friction q̈ RMSE <= 0.5 x best tuned causal baseline "
              "(fd, fd_butter, fd_butter_cascade) with lag_ms <= the baseline's, at 2^18 counts/rev",
    "kinematic": "the same with the encoder-only filters kf_ca/kf_cj (no model, no torque)",
    "smoothed": "best fixed-lag smoother (L <= 20 ms; fls_* encoder-only, fls_model_* with the friction-aware "
                "nominal model) q̈ RMSE <= 0.25 x that baseline",
    "step": "kf_ca us_per_step <= 10 for 7 joints (iiwa7)",
}

UNITS = {
    "dt": "s", "seconds": "s", "noise_levels": "rad", "noise": "rad", "scored_from_s": "s",
    "scored_tail_samples": "samples", "counts_per_rev": "counts/rev",
    "rmse_qd": "rad/s", "rmse_qdd": "rad/s²", "rmse_qdd_per_joint": "rad/s² (per joint)",
    "lag_ms": "ms", "lag_qd_ms": "ms", "latency_ms": "ms", "us_per_step": "µs",
    "fc_v_hz": "Hz (per joint)", "fc_a_hz": "Hz (per joint)", "window_v": "samples (per joint)",
    "window_a": "samples (per joint)", "jerk_density": "rad²/s⁵ (per joint)", "snap_density": "rad²/s⁷ (per joint)",
    "model_error_density": "rad²/s⁵ (per joint; white jerk of the acceleration disturbance)",
    "lag_steps": "steps", "baseline_rmse_qdd": "rad/s²", "causal_rmse_qdd": "rad/s²", "smoothed_rmse_qdd": "rad/s²",
    "baseline_lag_ms": "ms", "causal_lag_ms": "ms", "kinematic_lag_ms": "ms", "causal_ratio": "1",
    "kinematic_ratio": "1", "smoothed_ratio": "1", "smoothed_kinematic_ratio": "1", "kf_ca_us_per_step": "µs",
    "fd_butter_cutoff_hz": "Hz", "fd_butter_cascade_cutoff_hz": "Hz", "savgol_window": "samples",
    "kf_jerk_density": "rad²/s⁵", "kf_cj_snap_density": "rad²/s⁷", "kf_model_error_density": "rad²/s⁵",
}

KEYS = {
    "results": "one row per (signal, method): q̇/q̈ errors against the plant's truth, lag, latency, cost, and the "
               "per-joint tuned parameters (params)",
    "goals": "the goals (goal_definitions) per robot and noise setting at 2^18 counts/rev",
    "goal_definitions": "what each goal of goals means",
    "signals": "the evaluated signals: robot label, counts/rev, encoder noise, plant friction",
    "tuning_grids": "the grids the per-joint parameters were chosen on (their real sizes)",
    "noise_levels": "encoder noise of the noise-free and the noisy runs",
    "scored_from_s": "metrics skip the samples before this time (start-up transients)",
    "scored_tail_samples": "metrics skip the last samples (a 20 ms fixed-lag smoother has not emitted them)",
    "rmse_qd": "RMSE of q̇ over the scored samples and all joints",
    "rmse_qdd": "RMSE of q̈ over the scored samples and all joints",
    "lag_ms": "delay of the q̈ estimate behind the truth at the peak of their cross-correlation "
              "(the estimate placed at the step it refers to); lag_qd_ms the same for q̇",
    "latency_ms": "how long after its sample an estimate is available (0 causal, L fixed-lag, null offline)",
    "us_per_step": "median wall time of one online update (3 repeats); offline methods: batch time / N",
    "causal": "the estimate of step k uses data up to k only",
    "data.npz": "the arrays of the figures: <label>/t, <label>/{v,a}/{truth,<method>} (the 1 s window of "
                "<label>_estimates.png, every joint), <label>/joint (the joint drawn); "
                "tradeoff/<robot>/noise=<σ>/{method, lag_plus_latency_ms, rmse_qdd, causal} (rmse_vs_lag.png)",
}


# ------------------------------------------------------------------------------------------------ experiment
def run(config: Config, progress: bool = False):
    """Every estimator on every recorded signal, tuned per joint against the truth.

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
    from tqdm import tqdm

    from gp_control.experiments.results import Results

    c = config
    grids = tuning_grids(c.tuning_grid == "coarse")
    signals = [(r, cpr, s, True) for r in c.robots for cpr in c.counts for s in (0.0, c.noise)]
    if c.frictionless and "iiwa7" in c.robots:
        # diagnostic: the same motion without plant friction (no acceleration transients at velocity reversals)
        signals += [("iiwa7", REF_COUNTS, s, False) for s in (0.0, c.noise)]
    rows, windows = [], {}
    # small-matrix LAPACK calls (the DARE) spin BLAS threads on the shared cores; one thread is faster
    with threadpool_limits(1):
        bar = tqdm(signals, desc="estimator benchmark", unit="signal", disable=not progress)
        for robot_name, counts, sigma, friction in bar:
            label = robot_name if friction else f"{robot_name}-frictionless"
            bar.set_postfix_str(f"{label} 2^{int(round(math.log2(counts)))} noise {sigma:g}")
            rec, robot, model = record_signal(robot_name, counts, sigma, c.seconds, c.seed, friction)
            keep = counts == REF_COUNTS and sigma > 0
            r, traces = evaluate_signal(rec, robot, model, counts, sigma, grids, keep_traces=keep, label=label)
            rows += r
            if keep:
                windows[label] = _window(rec, traces, robot, counts, sigma, label)
    tradeoff = _tradeoff_data(rows)
    figures = {f"{label}_estimates.png": (lambda w=w: _plot_estimates(w)) for label, w in windows.items()}
    figures["rmse_vs_lag.png"] = lambda: _plot_tradeoff(tradeoff)
    data = {f"{label}/{k}": v for label, w in windows.items() for k, v in w.items() if isinstance(v, np.ndarray)}
    data.update({f"tradeoff/{panel}/{k}": v for panel, d in tradeoff.items() for k, v in d.items()})
    metrics = dict(
        dt=DT, seconds=c.seconds, noise_levels=[0.0, c.noise], scored_from_s=SKIP_S, scored_tail_samples=TAIL,
        signals=[dict(robot=r if f else f"{r}-frictionless", counts_per_rev=cpr, noise=s, plant_friction=f)
                 for r, cpr, s, f in signals],
        tuning_grids={k: v.tolist() for k, v in grids.items()},
        results=rows, goals=goals(rows), goal_definitions=GOAL_DEFINITIONS,
    )
    return Results(metrics=metrics, units=UNITS, keys=KEYS, figures=figures, data=data)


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
    from gp_control.experiments.report import format_table

    m = results.metrics
    cols = ["robot", "counts_per_rev", "noise", "method", "causal", "latency_ms", "rmse_qd", "rmse_qdd",
            "lag_ms", "us_per_step"]
    table = format_table(m["results"], cols, {"rmse_qd": "{:.3e}", "rmse_qdd": "{:.3e}", "lag_ms": "{:.2f}",
                                              "us_per_step": "{:.2f}", "noise": "{:g}"})
    gcols = ["robot", "noise", "baseline", "baseline_rmse_qdd", "baseline_lag_ms", "causal", "causal_rmse_qdd",
             "causal_lag_ms", "causal_ratio", "causal_goal_met", "kinematic", "kinematic_ratio",
             "kinematic_goal_met", "smoothed", "smoothed_ratio", "smoothed_goal_met", "smoothed_kinematic",
             "smoothed_kinematic_ratio", "smoothed_kinematic_goal_met", "kf_ca_us_per_step"]
    gtable = format_table(m["goals"], gcols, {"baseline_rmse_qdd": "{:.3e}", "causal_rmse_qdd": "{:.3e}",
                                              "causal_ratio": "{:.3f}", "smoothed_ratio": "{:.3f}",
                                              "kinematic_ratio": "{:.3f}", "smoothed_kinematic_ratio": "{:.3f}",
                                              "baseline_lag_ms": "{:.2f}", "causal_lag_ms": "{:.2f}",
                                              "kf_ca_us_per_step": "{:.2f}", "noise": "{:g}"})
    sizes = ", ".join(f"{k} {len(v)}" for k, v in m["tuning_grids"].items())
    summary = f"{len(m['signals'])} signals of {m['seconds']:g} s; grid points: {sizes}"
    return "\n".join([table, "", gtable, "", summary])


# ------------------------------------------------------------------------------------------------ figures
def _window(rec, traces, robot, counts, noise, label) -> dict:
    """The arrays of one estimates figure: a 1 s window of truth and the shown methods, all joints."""
    from gp_control.experiments.plotting import joint_labels

    A = rec.a
    j = int(np.argmax(np.std(A, axis=0)))
    N = A.shape[0]
    k0 = min(int(round(2.0 / DT)), max(0, N - int(WINDOW_S / DT) - TAIL))
    sl = slice(k0, min(N - TAIL, k0 + int(WINDOW_S / DT)))
    w = {"t": rec.t[sl], "v/truth": rec.v[sl], "a/truth": A[sl], "joint": np.array(j)}
    for m, _ in SHOWN:
        if m in traces:
            w[f"v/{m}"], w[f"a/{m}"] = traces[m][0][sl], traces[m][1][sl]
    w["title"] = (f"{label}, {joint_labels(robot)[j]} (the joint with the largest q̈ spread): "
                  f"{counts} counts/rev, noise {noise:g} rad")
    return w


def _plot_estimates(w):
    from gp_control.experiments.plotting import figure

    j = int(w["joint"])
    fig, axes = figure(2, 1, figsize=(10, 7), sharex=True)
    for ax, key, ylabel in ((axes[0], "v", "q̇ [rad/s]"), (axes[1], "a", "q̈ [rad/s²]")):
        ax.plot(w["t"], w[f"{key}/truth"][:, j], "k", lw=2.0, label="truth")
        for m, style in SHOWN:
            if f"{key}/{m}" in w:
                ax.plot(w["t"], w[f"{key}/{m}"][:, j], style, lw=1.0, label=m)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].set_title("velocity q̇", fontsize=9)
    axes[1].set_title("acceleration q̈", fontsize=9)
    axes[0].legend(ncol=6, fontsize=8)
    for ax in axes:
        ax.set_xlabel("t [s]")
    fig.suptitle(w["title"], fontsize=10)
    return fig


def _tradeoff_data(rows) -> dict:
    """Per (robot, noise) at 2^18: method names, lag + latency [ms], q̈ RMSE [rad/s²], causal."""
    sel = [r for r in rows if r["counts_per_rev"] == REF_COUNTS]
    panels = {}
    for robot, noise in sorted({(r["robot"], r["noise"]) for r in sel}):
        rs = [r for r in sel if r["robot"] == robot and r["noise"] == noise]
        panels[f"{robot}/noise={noise:g}"] = {
            "method": np.array([r["method"] for r in rs]),
            "lag_plus_latency_ms": np.array([r["lag_ms"] + (r["latency_ms"] or 0.0) for r in rs]),
            "rmse_qdd": np.array([r["rmse_qdd"] for r in rs]),
            "causal": np.array([r["causal"] for r in rs]),
        }
    return panels


def _merge_coincident(names, x, y):
    """Methods with identical points (filterpy_kf is the cross-check of kf_ca) get one label "a = b"."""
    groups = []
    for i in range(len(names)):
        for g in groups:
            if math.isclose(x[g[0]], x[i], rel_tol=1e-9, abs_tol=1e-12) and math.isclose(y[g[0]], y[i], rel_tol=1e-9):
                g.append(i)
                break
        else:
            groups.append([i])
    return [(g[0], " = ".join(names[k] for k in g)) for g in groups]


def _plot_tradeoff(panels):
    from matplotlib.lines import Line2D

    from gp_control.experiments.plotting import figure, label_points

    keys = list(panels)
    ncols = min(2, len(keys))
    nrows = (len(keys) + ncols - 1) // ncols
    fig, axes = figure(nrows, ncols, figsize=(7.0 * ncols, 5.2 * nrows), squeeze=False)
    styles = {"fd": dict(marker="x", color="C3", s=40), True: dict(marker="o", color="C0", s=28),
              False: dict(marker="s", color="C2", s=26)}
    for ax, key in zip(axes.ravel(), keys):
        d = panels[key]
        names, x, y, causal = list(d["method"]), d["lag_plus_latency_ms"], d["rmse_qdd"], d["causal"]
        kind = ["fd" if m == "fd" else bool(c) for m, c in zip(names, causal)]
        for k, st in styles.items():
            idx = [i for i, kk in enumerate(kind) if kk == k]
            if idx:
                ax.scatter(x[idx], y[idx], zorder=3, **st)
        ax.set_yscale("log")
        lo, hi = float(np.min(y)), float(np.max(y))
        ax.set_ylim(lo / 1.6, hi * 1.6)
        ax.set_xlim(min(-1.0, float(np.min(x)) - 1.0), float(np.max(x)) * 1.12 + 2.0)
        ax.set_xlabel("lag + latency [ms]")
        ax.set_ylabel("q̈ RMSE [rad/s²]")
        robot, noise = key.split("/")
        ax.set_title(f"{robot}, 2^18 counts/rev, {noise.replace('=', ' ')} rad", fontsize=9)
        ax.grid(alpha=0.3, which="both")
    for ax in axes.ravel()[len(keys):]:
        ax.set_visible(False)
    handles = [Line2D([], [], ls="", markersize=7, **{k: v for k, v in st.items() if k != "s"}) for st in
               styles.values()]
    fig.legend(handles, ["fd: backward differences (unfiltered)", "causal (estimate of step k from data up to k)",
                         "non-causal (fixed-lag: latency L; offline: whole record)"],
               loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle("q̈ error vs delay: lag at the cross-correlation peak + latency of availability", fontsize=10)
    fig.canvas.draw()       # fixes the layout once; the labels stay out of it
    renderer = fig.canvas.get_renderer()
    for ax, key in zip(axes.ravel(), keys):
        d = panels[key]
        names, x, y = list(d["method"]), d["lag_plus_latency_ms"], d["rmse_qdd"]
        groups = _merge_coincident(names, x, y)
        label_points(ax, [x[i] for i, _ in groups], [y[i] for i, _ in groups], [t for _, t in groups],
                     renderer=renderer)
    return fig
