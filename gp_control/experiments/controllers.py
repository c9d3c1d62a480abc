"""``gpc run controllers``: every tracking controller on the iiwa and the WAM, exact model vs default mismatch.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/controllers.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.

Sources: the trajectory-control lecture (De Luca, Robotics 2); the WAM robust-exploration thesis §3.3-§3.4.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param

NAME = "controllers"
HELP = "every tracking controller on the iiwa and the WAM (exact model vs ±20 % mismatch) + sampling-time sweep"
DESCRIPTION = ("Every tracking law (computed torque, PID, feedforward PD, passivity-based, PD + gravity, sliding "
               "mode, in the safety stack) on the iiwa and the WAM, on a joint sinusoid and a task-space circle, "
               "with the exact model and with the default mismatch. Also a computed-torque sampling-time sweep and a "
               "breakdown of the mismatch into model, friction and estimation parts.")
DOCS = "experiments/controllers"  # its page of the documentation: docs/<DOCS>.md

ROBOTS = ("iiwa7", "wam4")
TRAJECTORIES = ("joint_sinusoid", "task_circle")
CONDITIONS = ("exact", "mismatch")
CONTROLLERS = ("feedforward_pd", "feedforward_variable_pd", "computed_torque", "fl_pid", "passivity",
               "pd_gravity", "sliding_mode")
SWEEP_TC = (0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3)
OMEGA = 10.0
MODEL_ERROR = 0.2
SKIP = 0.5
MAX_SUBSTEP = 0.25e-3
#: condition -> (perturbed model, plant friction, Kalman state from encoders); the last three isolate one
#: ingredient of the mismatch each (``mismatch_breakdown`` in metrics.json, computed torque on the sinusoid)
PARTS = {"exact": (False, False, False), "mismatch": (True, True, True), "model_only": (True, False, False),
         "friction_only": (False, True, False), "estimation_only": (False, False, True)}
#: start postures: the WAM's home posture sits inside the thesis' joint-limit band, so its references are centred
#: at the exploration centre (0, 0, 0, 1.15) (sinusoid) and at a bent posture (task circle)
START = {"iiwa7": {"joint_sinusoid": None, "task_circle": None},
         "wam4": {"joint_sinusoid": (0.0, 0.0, 0.0, 1.15), "task_circle": (0.0, 0.6, 0.0, 1.6)}}


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc run controllers``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    seconds : float, optional
        Simulated time per run [s]. Full run: ``10.0``; quick run: ``2.0``.
    robots : tuple of str, optional
        Robots.
    controllers : tuple of str, optional
        Controllers.
    """
    seconds: float = param(10.0, "simulated time per run", unit="s", lo=SKIP + 0.1, lo_open=True, hi=600.0,
                           quick=2.0)
    robots: tuple[str, ...] = param(ROBOTS, "robots", choices=ROBOTS)
    controllers: tuple[str, ...] = param(CONTROLLERS, "controllers", choices=CONTROLLERS)


class _Timed:
    """Times ``compute`` of the wrapped stack into a preallocated array (perf_counter_ns, ~0.1 µs overhead)."""

    def __init__(self, inner, steps: int, layer=None):
        self.inner, self.n = inner, inner.n
        self.outputs = inner.outputs
        self.ns = np.zeros(steps, dtype=np.int64)
        self.k = 0
        self.layer = layer          # the JointLimitAvoidance inside the stack (counts the steps it acts)
        self.layer_steps = 0

    def reset(self):
        self.k = 0
        self.layer_steps = 0
        self.inner.reset()

    def compute(self, t, state, ref, out):
        t0 = time.perf_counter_ns()
        self.inner.compute(t, state, ref, out)
        if self.k < self.ns.shape[0]:
            self.ns[self.k] = time.perf_counter_ns() - t0
            self.k += 1
        if self.layer is not None and (self.layer.active.any() or self.layer.braking.any()):
            self.layer_steps += 1
        return out


def make_controller(name: str, model, robot, q_ref0, omega: float = OMEGA, safety: bool = True):
    """One law of the comparison with the documented gains, wrapped in the safety stack.

    Gains: K_P = ω², K_D = 2ω (critically damped), scaled by the nominal M̂_ii at ``q_ref0`` for the
    torque-gain laws.

    Parameters
    ----------
    name : str
        The law (one of ``CONTROLLERS``).
    model : robots.NominalModel
        The nominal model the law uses.
    robot : robots.Robot
        The robot.
    q_ref0 : array_like
        Posture where M̂_ii is evaluated (the reference's start).
    omega : float, optional
        Closed-loop bandwidth ω [rad/s].
    safety : bool, optional
        Wrap in joint-limit avoidance and torque saturation (``False``: the bare law).

    Returns
    -------
    gp_control.types.Controller
        The law, or the safety stack around it.
    """
    from gp_control import control as C

    n = robot.n
    kp, kd = C.critically_damped_gains(omega, n)
    m_ii = np.diag(model.mass_matrix(np.asarray(q_ref0, dtype=float)))
    if name == "feedforward_pd":
        law = C.FeedforwardPD(model, kp * m_ii, kd * m_ii)
    elif name == "feedforward_variable_pd":
        law = C.FeedforwardVariablePD(model, kp, kd)
    elif name == "computed_torque":
        law = C.ComputedTorque(model, kp, kd)
    elif name == "fl_pid":
        law = C.ComputedTorquePID(model, kp, kd, np.full(n, omega ** 3 / 4.0))
    elif name == "passivity":
        law = C.PassivityBased(model, kp * m_ii, kd * m_ii)
    elif name == "pd_gravity":
        law = C.PDGravity(model, kp * m_ii, kd * m_ii)
    elif name == "sliding_mode":
        K = C.SlidingMode.switching_gain(robot)
        law = C.SlidingMode(model, omega, K, K / (20.0 * omega * m_ii))
    else:
        raise ValueError(f"unknown controller {name!r}; expected one of {CONTROLLERS}")
    if not safety:
        return law
    law = C.JointLimitAvoidance.for_robot(law, robot, model)
    return C.TorqueSaturation.for_robot(law, robot)


def _trajectory(robot, name, seconds, model_exact):
    from gp_control.trajectories import JointSinusoid, TaskSpaceTrajectory

    start = START[robot.name][name]
    if name == "joint_sinusoid":
        tr = JointSinusoid.default_for(robot, duration=seconds, center=start)
    elif name == "task_circle":
        tr = TaskSpaceTrajectory.figure(model_exact, "circle", q_start=start, radius=0.1, omega=2.0,
                                        duration=seconds + 0.01)
    else:
        raise ValueError(f"unknown trajectory {name!r}")
    tr.validate(robot)
    return tr


def run_one(robot, traj_name, traj, condition, ctrl_name, seconds, seed, model_exact, model_pert, dt=1e-3,
            label=None):
    """One closed-loop run -> (metrics row, decimated series for the plots).

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    traj_name : str
        Name of the reference motion.
    traj : gp_control.types.Trajectory
        The reference.
    condition : str
        Which errors are on (one of ``PARTS``: ``exact``, ``mismatch``, ``model_only``, ``friction_only``,
        ``estimation_only``).
    ctrl_name : str
        The law (:func:`make_controller`).
    seconds : float
        Duration [s].
    seed : int
        Seed of the plant's encoder noise.
    model_exact : robots.NominalModel
        The exact model (and the Cartesian metric's kinematics).
    model_pert : robots.NominalModel
        The perturbed model.
    dt : float, optional
        Control period [s].
    label : str, optional
        Name of the row (default ``ctrl_name``).

    Returns
    -------
    row : dict
        The metrics (``diverged`` when the law blew up).
    series : dict or None
        Decimated error and torque norms for the plots (``None`` after a divergence).
    """
    import robots
    from gp_control.experiments.metrics import cartesian_rms_error, tracking_metrics
    from gp_control.experiments.runner import simulate
    from gp_control.types import Reference

    substeps = max(1, int(math.ceil(dt / MAX_SUBSTEP - 1e-9)))
    if condition not in PARTS:
        raise ValueError(f"unknown condition {condition!r}; expected one of {sorted(PARTS)}")
    perturbed, friction, kalman = PARTS[condition]
    plant = robots.Plant(robot, dt=dt, substeps=substeps, friction="default" if friction else None, seed=seed)
    model = model_pert if perturbed else model_exact

    ref0 = Reference(robot.n)
    traj.sample(0.0, ref0)
    steps = int(round(seconds / dt))
    stack = make_controller(ctrl_name, model, robot, ref0.q)
    ctrl = _Timed(stack, steps, layer=stack.inner)
    est = "kalman" if kalman else "truth"
    try:
        rec = simulate(plant, ctrl, traj, seconds, estimator=est)
    except FloatingPointError as exc:  # an unstable law under a long sampling time: report, don't hide
        return ({"robot": robot.name, "controller": label or ctrl_name, "trajectory": traj_name,
                 "condition": condition, "dt": dt, "diverged": True, "diverged_reason": str(exc)[:160]}, None)
    k0 = min(int(round(SKIP / dt)), steps - 2)
    m = tracking_metrics(rec, skip=k0 * dt)
    row = {
        "robot": robot.name, "controller": label or ctrl_name, "trajectory": traj_name, "condition": condition,
        "rms_error_norm": m["rms_error_norm"],
        "max_error_overall": m["max_error_overall"],
        "rms_cartesian_error": cartesian_rms_error(rec, model_exact, getattr(traj, "cartesian", None),
                                                   max(1, int(round(5e-3 / dt))), k0),
        "peak_torque_overall": m["peak_torque_overall"],
        "chattering_mean": float(np.mean(m["chattering"])),
        "us_per_step": float(np.median(ctrl.ns[: ctrl.k])) / 1e3,
        "rms_error": m["rms_error"], "max_error": m["max_error"], "peak_torque": m["peak_torque"],
        "chattering": m["chattering"],
        "saturated_fraction": float(np.mean(np.abs(rec.tau - rec.tau_applied) > 1e-9)),
        "limit_layer_active_fraction": ctrl.layer_steps / max(ctrl.k, 1),
        "dt": dt, "substeps": substeps, "seconds": seconds, "estimator": rec.meta["estimator"],
        "diverged": False,
    }
    # decimated to 10 ms windows for the figures: the error norm is smooth (sampled); the torque norm of a
    # chattering law is not, so its window mean and min/max envelope are kept (no aliasing into a sawtooth)
    w = max(1, int(round(10e-3 / dt)))
    kk = (rec.t.shape[0] // w) * w
    tau_n = np.linalg.norm(rec.tau_applied, axis=1)[:kk].reshape(-1, w)
    series = {"t": rec.t[:kk:w], "e_norm": np.linalg.norm(rec.e, axis=1)[:kk:w], "tau_mean": tau_n.mean(1),
              "tau_min": tau_n.min(1), "tau_max": tau_n.max(1)}
    return row, series


def smc_cost(robot, model, repeats: int = 2000) -> dict:
    """Median µs of one :class:`SlidingMode` compute against its peer in the same process.

    The compute is CRBA + Coriolis matrix + gravity; the peer is six sequential inverse-dynamics (RNEA)
    calls — the thesis' implementation, limited to 150 Hz.

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    model : robots.NominalModel
        The model both evaluate.
    repeats : int, optional
        Timed calls of each.

    Returns
    -------
    dict
        ``sliding_mode_us``, ``six_rnea_us`` and their ratio ``ratio_six_rnea_over_smc``.
    """
    from gp_control import control as C
    from gp_control.types import JointState, Reference

    n = robot.n
    smc = C.SlidingMode(model, OMEGA, 1.0, 0.1)
    state, ref, out = JointState(n), Reference(n), np.zeros(n)
    state.set(np.asarray(robot.q_center, float) + 0.1, np.full(n, 0.2))
    ref.set(np.asarray(robot.q_center, float), np.zeros(n), np.ones(n))
    q, v, a = state.q, state.v, ref.a

    def six_rnea():
        for _ in range(6):
            model.inverse_dynamics(q, v, a, out)

    res = {}
    for name, fn in (("sliding_mode_us", lambda: smc.compute(0.0, state, ref, out)), ("six_rnea_us", six_rnea)):
        for _ in range(100):
            fn()
        ts = np.empty(repeats)
        for i in range(repeats):
            t0 = time.perf_counter_ns()
            fn()
            ts[i] = time.perf_counter_ns() - t0
        res[name] = float(np.median(ts)) / 1e3
    res["ratio_six_rnea_over_smc"] = res["six_rnea_us"] / res["sliding_mode_us"]
    return res


def run(config: Config, progress: bool = False):
    """Every law on every robot, trajectory and error condition, plus the sampling-time sweep.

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
    import robots
    from tqdm import tqdm

    from gp_control.estimation.kalman import DEFAULT_JERK_DENSITY
    from gp_control.experiments.results import Results

    c = config
    seconds, robots_, controllers = c.seconds, c.robots, c.controllers
    setups = {}
    for rn in robots_:
        robot = robots.load(rn)
        mx = robots.NominalModel(robot)
        mp = mx.perturbed(MODEL_ERROR, c.seed)
        setups[rn] = (robot, mx, mp, {tn: _trajectory(robot, tn, seconds, mx) for tn in TRAJECTORIES})
    specs = [(rn, tn, cond, cn, 1e-3, None) for rn in robots_ for tn in TRAJECTORIES for cond in CONDITIONS
             for cn in controllers]
    if "computed_torque" in controllers:
        specs += [(rn, "joint_sinusoid", cond, "computed_torque", tc, f"computed_torque@Tc={tc * 1e3:g}ms")
                  for rn in robots_ for cond in CONDITIONS for tc in SWEEP_TC]
    n_main = len(specs)
    if "computed_torque" in controllers:
        specs += [(rn, "joint_sinusoid", part, "computed_torque", 1e-3, None) for rn in robots_
                  for part in ("model_only", "friction_only", "estimation_only")]
    rows, series = [], {}
    for rn, tn, cond, cn, dt, label in tqdm(specs, desc="controllers", unit="run", disable=not progress,
                                            mininterval=0.5):
        robot, mx, mp, trajs = setups[rn]
        row, s = run_one(robot, tn, trajs[tn], cond, cn, seconds, c.seed, mx, mp, dt, label)
        rows.append(row)
        if s is not None and label is None:
            series[(rn, tn, cond, cn)] = s
    rows, breakdown = rows[:n_main], rows[n_main:]
    est_name = next((r["estimator"] for r in rows if r.get("condition") == "mismatch" and "estimator" in r), None)
    metrics = {
        "seconds_per_run": seconds, "skip_s": SKIP, "omega": OMEGA, "model_error": MODEL_ERROR,
        "estimator": {"exact": "truth", "mismatch": est_name, "kalman_jerk_density": DEFAULT_JERK_DENSITY},
        "sweep_tc_s": list(SWEEP_TC), "results": rows, "mismatch_breakdown": breakdown,
        "smc_cost": {rn: smc_cost(setups[rn][0], setups[rn][1]) for rn in robots_},
    }
    return Results(
        metrics=metrics,
        units={"skip_s": "s", "omega": "rad/s", "model_error": "1", "sweep_tc_s": "s", "us_per_step": "µs",
               "seconds_per_run": "s", "dt": "s",
               "chattering_mean": "N·m per step (mean over joints)", "kalman_jerk_density": "rad²/s⁵",
               "saturated_fraction": "1", "limit_layer_active_fraction": "1",
               "sliding_mode_us": "µs", "six_rnea_us": "µs"},
        keys={"results": "one row per (robot, trajectory, condition, controller) run and per sampling time "
                         "of computed torque (controller 'computed_torque@Tc=…'); metrics after skip_s",
              "mismatch_breakdown": "computed torque on the sinusoid with one ingredient of the mismatch at a time",
              "smc_cost": "median µs of one sliding-mode compute vs six sequential RNEA calls (same process)",
              "diverged": "true when the run stopped because the simulation diverged (diverged_reason says why)"},
        figures={"error_norms.png": lambda: _plot_series(series, robots_, controllers, "e_norm"),
                 "torques.png": lambda: _plot_series(series, robots_, controllers, "tau"),
                 "sampling_sweep.png": lambda: _plot_sweep(rows, robots_)},
        data={f"{rn}/{tn}/{cond}/{cn}/{k}": v for (rn, tn, cond, cn), s in series.items() for k, v in s.items()},
    )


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
    cols = ["robot", "trajectory", "condition", "controller", "rms_error_norm", "max_error_overall",
            "rms_cartesian_error", "peak_torque_overall", "chattering_mean", "us_per_step"]
    f = {"rms_error_norm": "{:.3e}", "max_error_overall": "{:.3e}", "rms_cartesian_error": "{:.3e}",
         "peak_torque_overall": "{:.1f}", "chattering_mean": "{:.3f}", "us_per_step": "{:.1f}"}
    lines = [format_table(m["results"], cols, f), "",
             "mismatch ingredients one at a time (computed torque, joint sinusoid):",
             format_table(m["mismatch_breakdown"], ["robot", "condition", "rms_error_norm", "max_error_overall",
                                                    "chattering_mean"], f)]
    for rn, c in m["smc_cost"].items():
        lines.append(f"{rn}: sliding mode {c['sliding_mode_us']:.1f} us/step vs six sequential RNEA calls "
                     f"{c['six_rnea_us']:.1f} us ({c['ratio_six_rnea_over_smc']:.2f}x)")
    lines.append(f"{len(m['results'])} runs of {m['seconds_per_run']:g} s")
    return "\n".join(lines)


def _plot_series(series, robots_, controllers, key):
    """One panel per (robot, trajectory, condition); one shared legend. ``key`` "e_norm" (log scale) or "tau"
    (10 ms window mean with its min–max envelope)."""
    from gp_control.experiments.plotting import figure

    panels = [(rn, tn, cond) for rn in robots_ for tn in TRAJECTORIES for cond in CONDITIONS]
    rows = (len(panels) + 1) // 2
    fig, axes = figure(rows, 2, figsize=(13, 2.7 * rows), squeeze=False, sharex=True)
    styles = ["-", "--", "-.", ":"]
    handles = {}
    for ax, (rn, tn, cond) in zip(axes.ravel(), panels):
        for i, cn in enumerate(controllers):
            s = series.get((rn, tn, cond, cn))
            if s is None:
                continue
            ls = styles[i % len(styles)]
            if key == "e_norm":
                (h,) = ax.plot(s["t"], np.maximum(s["e_norm"], 1e-9), ls, color=f"C{i}", lw=1.0, label=cn)
            else:
                (h,) = ax.plot(s["t"], s["tau_mean"], ls, color=f"C{i}", lw=1.0, label=cn)
                ax.fill_between(s["t"], s["tau_min"], s["tau_max"], color=f"C{i}", alpha=0.15, lw=0)
            handles[cn] = h
        if key == "e_norm":
            ax.set_yscale("log")
            ax.set_ylabel("||q_d - q|| [rad]", fontsize=8)
        else:
            ax.set_ylabel("||tau|| [N m]", fontsize=8)
        ax.set_title(f"{rn} / {tn} / {cond}", fontsize=9)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.grid(alpha=0.3, which="both")
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    title = ("tracking error norm" if key == "e_norm"
             else "torque norm: 10 ms window mean, shaded min–max within the window")
    fig.suptitle(title, fontsize=10)
    fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=min(len(handles), 7),
               fontsize=8)
    return fig


def _plot_sweep(rows, robots_):
    from gp_control.experiments.plotting import figure

    fig, ax = figure(1, 1, figsize=(6.5, 4.5))
    for rn in robots_:
        for cond in CONDITIONS:
            pts = [(r["dt"] * 1e3, r["rms_error_norm"]) for r in rows
                   if r["robot"] == rn and r["condition"] == cond and r["controller"].startswith("computed_torque@")
                   and not r.get("diverged")]
            if pts:
                x, y = zip(*sorted(pts))
                ax.loglog(x, y, "o-", label=f"{rn} {cond}")
    ticks = [tc * 1e3 for tc in SWEEP_TC]
    ax.set_xticks(ticks)
    ax.set_xticklabels([f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.set_xlabel("sampling time Tc [ms]")
    ax.set_ylabel("RMS ||q_d - q|| [rad]")
    ax.set_title("computed torque: sampling-time sweep")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig
