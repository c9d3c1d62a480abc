r"""``gpc run estimator``: q̇ and q̈ from quantized encoder positions — Kalman filters and smoothers vs baselines.

Signals (MuJoCo plant with the robot's friction; the controller sees the *true* state so every encoder setting
records the same motion, and only :meth:`robots.Plant.read` — quantization ``Δ round(q/Δ)`` plus Gaussian
noise — differs):

* **iiwa7** tracking a three-tone multi-sine per joint with computed torque on a ±10 % nominal model;
* **iiwa7-frictionless** (full run only, 2^18): the same motion without plant friction, a diagnostic that
  separates the estimators' noise/lag trade-off from the friction transients at velocity reversals;
* **pendubot** swung up by energy pumping on the shoulder (:class:`gp_control.control.EnergyPumping`,
  |τ₁| ≤ 6 N·m): both links reach several rad/s and the elbow tumbles — a benchmark signal, not a swing-up controller.

Encoders 2^14, 2^18, 2^20 counts/rev, each without and with white noise (``--noise`` rad, default 1e-5).

Methods (rows of ``metrics.json``; ``causal`` = the estimate of step k uses data up to k only):

==================  ======  =====================================================================
method              causal  what
==================  ======  =====================================================================
fd                  yes     backward differences
fd_butter           yes     FD + 2nd-order Butterworth, cutoffs for q̇ and q̈ tuned separately
fd_butter_cascade   yes     q̈ = LP(Δ LP(q̇)), both cutoffs tuned for q̈
filterpy_kf         yes     filterpy ``KalmanFilter`` (block-diagonal 3n state), same model as kf_ca
kf_ca               yes     ours, Wiener-acceleration model, steady gain (the control-step path)
kf_cj               yes     ours, Wiener-jerk model (4 states per joint)
kf_model            yes     ours, model-based prediction through the (±10 %) nominal model and τ
kf_model_friction   yes     kf_model plus a wrong-by-design nominal friction (0.8x, no Stribeck)
fls_5/10/20ms       no      steady-state fixed-lag smoother, estimate of step k emitted at k + L
fls_model_5/10/20ms no      the same smoother around kf_model_friction
savgol              no      Savitzky–Golay (offline, centred), windows tuned for q̇ and q̈
rts                 no      RTS smoother over the whole trial
==================  ======  =====================================================================

Every tunable parameter (cutoffs, windows, spectral densities) is chosen per joint on a log grid by that
joint's q̈ RMSE against the plant's truth on the evaluated signal itself (q̇ cutoff / window by the q̇ RMSE):
"best tuned", oracle-style, for baselines and Kalman filters alike. Metrics skip the first 0.5 s (start-up transients)
and the last 25 samples (which a 20 ms fixed-lag smoother has not emitted yet):

* ``rmse_qd``, ``rmse_qdd``: over all joints and samples [rad/s, rad/s²];
* ``lag_ms``: delay of the q̈ estimate behind the truth at the peak of their cross-correlation, the estimate
  placed at the step it refers to (``lag_qd_ms`` the same for q̇);
* ``latency_ms``: how long after its sample an estimate is available (0 causal, L fixed-lag, null offline);
* ``us_per_step``: median wall time of one online update (3 repeats) — offline methods: batch time / N.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

HELP = ("encoder-only q̇/q̈ estimation benchmark: Kalman filters, fixed-lag/RTS smoothers vs finite "
        "differences, Butterworth, Savitzky-Golay (iiwa7 multi-sine, pendubot swing-up)")

DT = 1e-3
FULL = dict(seconds=20.0, counts=(2**14, 2**18, 2**20))
QUICK = dict(seconds=3.0, counts=(2**18,))
SKIP_S = 0.5
TAIL = 25
LAGS_MS = (5, 10, 20)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="short signals, 2^18 counts/rev only (< 60 s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the encoder noise and the model perturbation")
    p.add_argument("--out", default="results/estimator", help="results folder")
    p.add_argument("--seconds", type=float, default=None, help="signal length [s] (default 20, quick 3)")
    p.add_argument("--noise", type=float, default=1e-5, help="encoder noise standard deviation of the noisy runs [rad]")
    p.add_argument("--robots", default="iiwa7,pendubot", help="comma-separated subset of iiwa7,pendubot")


# ------------------------------------------------------------------------------------------------ signals
def record_signal(robot_name: str, counts: int, noise: float, seconds: float, seed: int, friction: bool = True):
    """Simulate the benchmark motion; returns the runner's Recording (q_meas from the plant's encoders)."""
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


# ------------------------------------------------------------------------------------------------ helpers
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


def _run_online(est, Z, tau=None):
    """Run an estimator over the record; returns q̇, q̈ (N, n) aligned with the samples."""
    N, n = Z.shape
    rows = list(Z)
    V, A = np.zeros((N, n)), np.zeros((N, n))
    est.reset(rows[0])
    for k in range(1, N):
        s = est.update(rows[k]) if tau is None else est.update(rows[k], tau[k - 1])
        V[k], A[k] = s.v, s.a
    return V, A


def _kf_grid(Z, grid, counts, noise, order, keep_all: bool):
    """Steady filter for every (grid value, joint) column at once; returns design and the recorded run."""
    from gp_control.estimation import EncoderKalmanFilter, design_kinematic

    N, n = Z.shape
    G = len(grid)
    d = design_kinematic(n * G, DT, np.repeat(grid, n), counts, noise, order=order)
    f = EncoderKalmanFilter(d)
    Zt = np.tile(Z, (1, G))
    f.reset(Zt[0])
    m = order
    xpost = np.empty((N, m if keep_all else 2, n * G))
    xprior = np.empty((N, m, n * G)) if keep_all else None
    nu = np.zeros((N, n * G)) if keep_all else None
    sl = slice(None) if keep_all else slice(1, 3)
    xpost[0] = f.x[sl]
    if keep_all:
        xprior[0] = f.x
    for k in range(1, N):
        f.update(Zt[k])
        xpost[k] = f.x[sl]
        if keep_all:
            xprior[k] = f.x_prior
            nu[k] = f.innovation
    return d, xpost, xprior, nu


def _split(X, G, n):
    """(N, C) with C = G·n -> (G, N, n)."""
    return np.transpose(X.reshape(X.shape[0], G, n), (1, 0, 2))


# ------------------------------------------------------------------------------------------------ evaluation
def nominal_friction(robot, factor: float = 0.8, v_smooth: float = 0.02):
    """A deliberately wrong 'data-sheet' friction model: viscous + Coulomb at ``factor`` of the plant's, no
    Stribeck peak, a wider tanh (the plant: static = 1.3 x Coulomb, v_eps = 0.01 rad/s)."""
    import robots

    f = robot.friction
    params = robots.FrictionParams.create(robot.n, f.viscous * factor, f.coulomb * factor, None,
                                          v_smooth=v_smooth)
    return robots.FrictionKernel(params)


def evaluate_signal(rec, robot, model, counts, noise, quick: bool, keep_traces: bool = False, label=None):
    """All methods on one recorded signal; returns (rows, traces for plotting or None).

    Tunable parameters are chosen per joint (argmin of that joint's RMSE on the grid) for every method.
    """
    from gp_control.estimation import (
        ButterworthDifferentiator,
        EncoderKalmanFilter,
        FilterpyKalmanFilter,
        FiniteDifference,
        FixedLagSmoother,
        ModelBasedKalmanFilter,
        design_kinematic,
        fd_butterworth,
        fixed_lag_batch,
        rts_smooth,
        savitzky_golay,
        steady_rts,
        xcorr_delay,
    )
    from gp_control.estimation import rmse as rmse_all

    Z = np.array(rec.q_meas)
    V, A = rec.v, rec.a
    TAU = rec.tau_applied
    N, n = Z.shape
    k0, k1 = int(round(SKIP_S / DT)), N - TAIL
    ev = slice(k0, k1)
    rows_z, rows_tau = list(Z), list(TAU)

    def err_j(x, y):  # per-joint RMSE on the scored range, (n,)
        e = x[ev] - y[ev]
        return np.sqrt(np.mean(e * e, axis=0))

    def pick(grid, errs):  # errs (G, n) -> per-joint best grid value (n,)
        return np.asarray(grid, dtype=float)[np.argmin(np.asarray(errs), axis=0)]

    rows, traces = [], {}

    def add(method, causal, v, a, us, latency, **params):
        rows.append(dict(robot=label or robot.name, n_joints=n, method=method, causal=causal, counts_per_rev=int(counts),
                         noise=float(noise), rmse_qd=rmse_all(v[ev], V[ev]), rmse_qdd=rmse_all(a[ev], A[ev]),
                         lag_ms=1e3 * xcorr_delay(a[ev], A[ev], DT), lag_qd_ms=1e3 * xcorr_delay(v[ev], V[ev], DT),
                         latency_ms=latency, us_per_step=us, rmse_qdd_per_joint=err_j(a, A).tolist(),
                         params={k: (np.asarray(x).tolist() if isinstance(x, np.ndarray) else x)
                                 for k, x in params.items()}))
        if keep_traces:
            traces[method] = (v, a)

    # --- finite differences
    fd = FiniteDifference(n, DT)
    v, a = _run_online(fd, Z)
    add("fd", True, v, a, _timed_loop(fd, rows_z), 0.0)

    # --- FD + Butterworth: cutoffs per joint on a log grid (q̇ by q̇ RMSE, q̈ by q̈ RMSE)
    fcs = np.geomspace(2.0, 450.0, 12 if quick else 28)
    runs = [fd_butterworth(Z, DT, fc, fc) for fc in fcs]
    fc_v = pick(fcs, [err_j(r[0], V) for r in runs])
    fc_a = pick(fcs, [err_j(r[1], A) for r in runs])
    bw = ButterworthDifferentiator(n, DT, fc_v, fc_a)
    v, a = _run_online(bw, Z)
    add("fd_butter", True, v, a, _timed_loop(bw, rows_z), 0.0, fc_v_hz=fc_v, fc_a_hz=fc_a)

    fcs2 = np.geomspace(2.0, 450.0, 8 if quick else 16)
    best_e, best_v, best_a = np.full(n, np.inf), np.zeros(n), np.zeros(n)
    for fv in fcs2:
        for fa in fcs2:
            e = err_j(fd_butterworth(Z, DT, fv, fa, cascade=True)[1], A)
            better = e < best_e
            best_e[better], best_v[better], best_a[better] = e[better], fv, fa
    bwc = ButterworthDifferentiator(n, DT, best_v, best_a, cascade=True)
    v, a = _run_online(bwc, Z)
    add("fd_butter_cascade", True, v, a, _timed_loop(bwc, rows_z), 0.0, fc_v_hz=best_v, fc_a_hz=best_a)

    # --- Savitzky–Golay (offline): odd windows per joint
    wins = np.unique((np.geomspace(7, 401, 10 if quick else 20) // 2 * 2 + 1).astype(int))
    sg = [savitzky_golay(Z, DT, w, w) for w in wins]
    w_v = pick(wins, [err_j(r[0], V) for r in sg]).astype(int)
    w_a = pick(wins, [err_j(r[1], A) for r in sg]).astype(int)
    t0 = time.perf_counter()
    v, a = savitzky_golay(Z, DT, w_v, w_a)
    us = (time.perf_counter() - t0) / N * 1e6
    add("savgol", False, v, a, us, None, window_v=w_v, window_a=w_a, polyorder=3)
    del sg, runs

    # --- Kalman, Wiener-acceleration model: one vectorized run over the spectral-density grid
    grid3 = 10.0 ** np.arange(0.0, 9.01, 1.0 if quick else 0.5)
    G = len(grid3)
    d3, xpost, xprior, nu = _kf_grid(Z, grid3, counts, noise, 3, keep_all=True)
    Aa = _split(xpost[:, 2], G, n)
    q_ca = pick(grid3, [err_j(Aa[g], A) for g in range(G)])
    design = design_kinematic(n, DT, q_ca, counts, noise)
    kf = EncoderKalmanFilter(design)
    v, a = _run_online(kf, Z)
    add("kf_ca", True, v, a, _timed_loop(kf, rows_z), 0.0, jerk_density=q_ca)

    fp = FilterpyKalmanFilter(design)
    v, a = _run_online(fp, Z)
    add("filterpy_kf", True, v, a, _timed_loop(fp, rows_z, repeats=1, max_steps=1000), 0.0, jerk_density=q_ca)

    # fixed-lag smoothers: density per lag and joint on the batch form, then the online smoother is run
    for L in LAGS_MS:
        lag = int(round(L * 1e-3 / DT))
        xs = fixed_lag_batch(d3, xprior, nu, lag)
        As = _split(xs[:, 2], G, n)
        q_l = pick(grid3, [err_j(As[g], A) for g in range(G)])
        fls = FixedLagSmoother(EncoderKalmanFilter(design_kinematic(n, DT, q_l, counts, noise)), lag)
        v, a = np.zeros((N, n)), np.zeros((N, n))
        fls.reset(rows_z[0])
        for k in range(1, N):
            fls.update(rows_z[k])
            if fls.ready:
                v[fls.smoothed_step], a[fls.smoothed_step] = fls.smoothed.v, fls.smoothed.a
        add(f"fls_{L}ms", False, v, a, _timed_loop(fls, rows_z), float(L), jerk_density=q_l, lag_steps=lag)
        del xs, As

    # RTS: tune on the steady backward pass (exact for a filter started at the steady covariance), then run
    # the time-varying rts_smooth with the chosen densities
    xs = steady_rts(d3, xpost, xprior)
    As = _split(xs[:, 2], G, n)
    q_r = pick(grid3, [err_j(As[g], A) for g in range(G)])
    d_r = design_kinematic(n, DT, q_r, counts, noise)
    t0 = time.perf_counter()
    tr = rts_smooth(d_r, Z)
    us = (time.perf_counter() - t0) / N * 1e6
    add("rts", False, tr.v, tr.a, us, None, jerk_density=q_r)
    del xpost, xprior, nu, xs, As

    # --- Wiener-jerk model (4 states)
    grid4 = 10.0 ** np.arange(3.0, 13.01, 1.0 if quick else 0.5)
    _, xpost4, _, _ = _kf_grid(Z, grid4, counts, noise, 4, keep_all=False)
    A4 = _split(xpost4[:, 1], len(grid4), n)
    q_cj = pick(grid4, [err_j(A4[g], A) for g in range(len(grid4))])
    del xpost4, A4
    kf4 = EncoderKalmanFilter(design_kinematic(n, DT, q_cj, counts, noise, order=4))
    v, a = _run_online(kf4, Z)
    add("kf_cj", True, v, a, _timed_loop(kf4, rows_z), 0.0, snap_density=q_cj)

    # --- model-based prediction: nominal rigid-body model (±10 %) and the torque applied over the last period;
    # kf_model_friction adds a wrong-by-design nominal friction model (nominal_friction). Each grid run records
    # priors, innovations and inputs, so the fixed-lag smoothers of the friction variant are tuned from the
    # batch form (a = u_{k-1} + d_{k|k+L}) and then run online.
    gridm = 10.0 ** np.arange(-2.0, 8.01, 2.0 if quick else 1.0)
    for name, fric in (("kf_model", None), ("kf_model_friction", nominal_friction(robot))):
        smooth = fric is not None
        errs, errs_l = [], {L: [] for L in LAGS_MS}
        for qm in gridm:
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
            errs.append(err_j(am, A))
            if smooth:
                for L in LAGS_MS:
                    xs = fixed_lag_batch(dm, xp, nu_m, int(round(L * 1e-3 / DT)))
                    errs_l[L].append(err_j(xs[:, 2] + um, A))  # q̈ = u_{k-1} + d_{k|k+L}
        q_m = pick(gridm, errs)
        kfm = ModelBasedKalmanFilter(design_kinematic(n, DT, q_m, counts, noise), model, friction=fric)
        v, a = _run_online(kfm, Z, TAU)
        desc = "rigid body perturbed 10%" + (", friction 0.8x Coulomb+viscous" if fric else "")
        add(name, True, v, a, _timed_loop(kfm, rows_z, rows_tau), 0.0, model_error_density=q_m,
            nominal_model=desc)
        if not smooth:
            continue
        for L in LAGS_MS:
            lag = int(round(L * 1e-3 / DT))
            q_l = pick(gridm, errs_l[L])
            fls = FixedLagSmoother(ModelBasedKalmanFilter(design_kinematic(n, DT, q_l, counts, noise), model,
                                                          friction=fric), lag)
            v, a = np.zeros((N, n)), np.zeros((N, n))
            fls.reset(rows_z[0])
            for k in range(1, N):
                fls.update(rows_z[k], rows_tau[k - 1])
                if fls.ready:
                    v[fls.smoothed_step], a[fls.smoothed_step] = fls.smoothed.v, fls.smoothed.a
            add(f"fls_model_{L}ms", False, v, a, _timed_loop(fls, rows_z, rows_tau), float(L),
                model_error_density=q_l, lag_steps=lag, nominal_model=desc)
    return rows, (traces if keep_traces else None)


def goals(rows) -> list[dict]:
    """The issue's goals at 2^18 counts/rev, per robot and noise setting."""
    out = []
    keys = sorted({(r["robot"], r["noise"]) for r in rows if r["counts_per_rev"] == 2**18})
    for robot, noise in keys:
        rs = {r["method"]: r for r in rows if r["robot"] == robot and r["noise"] == noise
              and r["counts_per_rev"] == 2**18}
        base = min((rs[m] for m in ("fd", "fd_butter", "fd_butter_cascade")), key=lambda r: r["rmse_qdd"])
        causal = min((rs[m] for m in ("kf_ca", "kf_cj", "kf_model", "kf_model_friction")),
                     key=lambda r: r["rmse_qdd"])
        kin = min((rs[m] for m in ("kf_ca", "kf_cj")), key=lambda r: r["rmse_qdd"])
        smooth = min((rs[f"fls{v}_{L}ms"] for L in LAGS_MS for v in ("", "_model")), key=lambda r: r["rmse_qdd"])
        smooth_kin = min((rs[f"fls_{L}ms"] for L in LAGS_MS), key=lambda r: r["rmse_qdd"])
        out.append(dict(
            robot=robot, noise=noise, counts_per_rev=2**18,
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


def _plot(traces, rec, robot, counts, noise, path, label):
    from gp_control.experiments.io import figure

    A = rec.a
    j = int(np.argmax(np.std(A, axis=0)))
    N = A.shape[0]
    k0 = min(int(round(2.0 / DT)), max(0, N - int(1.0 / DT) - TAIL))
    sl = slice(k0, min(N - TAIL, k0 + int(1.0 / DT)))
    t = rec.t[sl]
    fig, axes = figure(2, 1, figsize=(10, 7), sharex=True)
    for ax, idx, truth, label in ((axes[0], 0, rec.v, "q̇ [rad/s]"), (axes[1], 1, A, "q̈ [rad/s²]")):
        ax.plot(t, truth[sl, j], "k", lw=2.0, label="truth")
        for m, style in (("fd_butter", "C1"), ("kf_ca", "C0"), ("kf_model", "C4"), ("fls_20ms", "C2"),
                         ("savgol", "C3:")):
            if m in traces:
                ax.plot(t, traces[m][idx][sl, j], style, lw=1.0, label=m)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=6, fontsize=8)
    axes[0].set_title(f"{label} joint {robot.joint_names[j]}: {counts} counts/rev, noise {noise:g} rad")
    axes[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _plot_tradeoff(rows, path):
    from gp_control.experiments.io import figure

    sel = [r for r in rows if r["counts_per_rev"] == 2**18]
    keys = sorted({(r["robot"], r["noise"]) for r in sel})
    fig, axes = figure(1, len(keys), figsize=(5 * len(keys), 4.5), squeeze=False)
    for ax, (robot, noise) in zip(axes[0], keys):
        for r in sel:
            if r["robot"] == robot and r["noise"] == noise and r["method"] != "fd":
                x = r["lag_ms"] + (r["latency_ms"] or 0.0)
                ax.scatter(x, r["rmse_qdd"], c="C0" if r["causal"] else "C2")
                ax.annotate(r["method"], (x, r["rmse_qdd"]), fontsize=7)
        ax.set_yscale("log")
        ax.set_xlabel("lag + latency [ms]")
        ax.set_ylabel("q̈ RMSE [rad/s²]")
        ax.set_title(f"{robot}, 2^18, noise {noise:g}", fontsize=9)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def run(quick=False, seed=0, out="results/estimator", seconds=None, noise=1e-5, robot_names=("iiwa7", "pendubot"),
        quiet=False) -> dict:
    from tqdm import tqdm

    from gp_control.experiments.io import format_table, results_dir, write_metrics

    cfg = QUICK if quick else FULL
    seconds = float(cfg["seconds"] if seconds is None else seconds)
    if seconds < SKIP_S + 1.0:
        raise ValueError(f"seconds must be >= {SKIP_S + 1.0} (0.5 s start-up is not scored); got {seconds}")
    outdir = results_dir(out)
    try:  # small-matrix LAPACK calls (the DARE) spin BLAS threads on the shared cores; one thread is faster
        from threadpoolctl import threadpool_limits

        limiter = threadpool_limits(1)
    except ImportError:  # pragma: no cover - optional
        limiter = None
    configs = [(r, c, s, True) for r in robot_names for c in cfg["counts"] for s in (0.0, noise)]
    if not quick and "iiwa7" in robot_names:
        # diagnostic: the same motion without plant friction (no acceleration transients at velocity reversals)
        configs += [("iiwa7", 2**18, s, False) for s in (0.0, noise)]
    rows, plots = [], []
    t_start = time.perf_counter()
    bar = tqdm(configs, desc="estimator benchmark", unit="signal", disable=quiet)
    for robot_name, counts, sigma, friction in bar:
        label = robot_name if friction else f"{robot_name}-frictionless"
        bar.set_postfix_str(f"{label} 2^{int(round(math.log2(counts)))} noise {sigma:g}")
        rec, robot, model = record_signal(robot_name, counts, sigma, seconds, seed, friction)
        keep = counts == 2**18 and sigma > 0
        r, traces = evaluate_signal(rec, robot, model, counts, sigma, quick, keep_traces=keep, label=label)
        rows += r
        if keep:
            p = outdir / f"{label}_estimates.png"
            _plot(traces, rec, robot, counts, sigma, p, label)
            plots.append(p.name)
    if limiter is not None:
        limiter.restore_original_limits()
    _plot_tradeoff(rows, outdir / "rmse_vs_lag.png")
    plots.append("rmse_vs_lag.png")
    g = goals(rows)
    metrics = dict(
        experiment="estimator", quick=bool(quick), seed=seed, dt=DT, seconds=seconds, noise_levels=[0.0, noise],
        scored_from_s=SKIP_S, scored_tail_samples=TAIL, results=rows, goals=g, plots=plots,
        goal_definitions={
            "causal": "best of kf_ca/kf_cj/kf_model/kf_model_friction q̈ RMSE <= 0.5 x best tuned causal baseline "
                      "(fd, fd_butter, fd_butter_cascade) with lag_ms <= the baseline's, at 2^18 counts/rev",
            "kinematic": "the same with the encoder-only filters kf_ca/kf_cj (no model, no torque)",
            "smoothed": "best fixed-lag smoother (L <= 20 ms; fls_* encoder-only, fls_model_* with the friction-aware "
                        "nominal model) q̈ RMSE <= 0.25 x that baseline",
            "step": "kf_ca us_per_step <= 10 for 7 joints (iiwa7)",
        },
        wall_time_s=time.perf_counter() - t_start,
    )
    write_metrics(outdir, metrics)
    if not quiet:
        cols = ["robot", "counts_per_rev", "noise", "method", "causal", "latency_ms", "rmse_qd", "rmse_qdd",
                "lag_ms", "us_per_step"]
        print(format_table(rows, cols, {"rmse_qd": "{:.3e}", "rmse_qdd": "{:.3e}", "lag_ms": "{:.2f}",
                                        "us_per_step": "{:.2f}", "noise": "{:g}"}))
        print()
        gcols = ["robot", "noise", "baseline", "baseline_rmse_qdd", "baseline_lag_ms", "causal", "causal_rmse_qdd",
                 "causal_lag_ms", "causal_ratio", "causal_goal_met", "kinematic", "kinematic_ratio",
                 "kinematic_goal_met", "smoothed", "smoothed_ratio", "smoothed_goal_met", "smoothed_kinematic",
                 "smoothed_kinematic_ratio", "smoothed_kinematic_goal_met", "kf_ca_us_per_step"]
        print(format_table(g, gcols, {"baseline_rmse_qdd": "{:.3e}", "causal_rmse_qdd": "{:.3e}",
                                      "causal_ratio": "{:.3f}", "smoothed_ratio": "{:.3f}",
                                      "kinematic_ratio": "{:.3f}", "smoothed_kinematic_ratio": "{:.3f}",
                                      "baseline_lag_ms": "{:.2f}", "causal_lag_ms": "{:.2f}",
                                      "kf_ca_us_per_step": "{:.2f}", "noise": "{:g}"}))
        print(f"wrote {outdir}/metrics.json and {', '.join(plots)} ({metrics['wall_time_s']:.0f} s)")
    return metrics


def main(args) -> int:
    names = tuple(s.strip() for s in args.robots.split(",") if s.strip())
    bad = [s for s in names if s not in ("iiwa7", "pendubot")]
    if bad or not names:
        raise SystemExit(f"--robots must name iiwa7 and/or pendubot; got {args.robots!r}")
    run(args.quick, args.seed, args.out, args.seconds, args.noise, names)
    return 0
