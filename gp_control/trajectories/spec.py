r"""A periodic reference motion described in a YAML file (``--trajectory FILE``), checked against a robot's limits.

One mapping with a ``kind`` and the fields of that kind (angles in rad, times in s, lengths in m)::

    kind: multisine          # q_d = c + Σ_k A_k sin(2π f_k t + φ_k)   (JointSinusoid)
    center: home             # home | center | [q_1, …, q_n]   (optional; default home)
    amplitude: [[0.3, 0.2, 0.0, 0.4, 0.0, 0.2, 0.0]]           # K rows of n [rad] (or one row)
    frequency: [[0.25, 0.5, 0.25, 0.25, 0.5, 0.5, 0.5]]        # [Hz], multiples of 1 mHz, same shape
    phase: 0.0                                                 # [rad] (optional)

    kind: fourier            # q_d = c + Σ_l a_l/(ω_f l) sin(ω_f l t) − b_l/(ω_f l) cos(ω_f l t)   (FourierSeries)
    period: 10.0             # 2π/ω_f [s]
    a: [[…n…], …]            # N rows of n [rad/s]
    b: [[…n…], …]

    kind: circle             # or figure8: a task-space path in the world Y–Z plane from FK(start posture)
    radius: 0.05             # [m]
    period: 4.0              # one cycle [s] (ω = 2π/period)
    center: home             # the start posture (optional; default home)

The motion's period is the multi-sine's common period (1/gcd of its frequencies), the Fourier series' ``period``
or one cycle of the path: the experiments score the last such period. :meth:`TrajectorySpec.build` samples the
motion every millisecond over the requested duration and raises ``ValueError`` naming the joint, the time and the
value of the first position, velocity or acceleration limit violation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

__all__ = ["KINDS", "MAX_PERIOD", "TrajectorySpec", "common_period", "load_spec", "spec_from_dict"]

KINDS = ("multisine", "fourier", "circle", "figure8")
_FIELDS = {"multisine": {"amplitude", "frequency"}, "fourier": {"period", "a", "b"},
           "circle": {"radius", "period"}, "figure8": {"radius", "period"}}
_OPTIONAL = {"multisine": {"phase", "center"}, "fourier": {"center"}, "circle": {"center"}, "figure8": {"center"}}
MAX_PERIOD = 600.0  # s


def common_period(f, where: str = "frequencies") -> float:
    """The common period of sines of the given frequencies: 1 / gcd of the nonzero ones [s].

    Parameters
    ----------
    f : array_like
        Frequencies [Hz], each a multiple of 1 mHz (zeros ignored).
    where : str, optional
        What the frequencies belong to (for messages).

    Returns
    -------
    float
        The period [s], at most :data:`MAX_PERIOD`.
    """
    nz = [float(x) for x in np.ravel(f) if x > 0]
    if not nz:
        raise ValueError(f"{where}: every frequency is 0: nothing moves")
    fr = [Fraction(x).limit_denominator(1000) for x in nz]
    for x, q in zip(nz, fr):
        if abs(float(q) - x) > 1e-9 * max(1.0, x):
            raise ValueError(f"{where}: frequency {x!r} Hz is not a multiple of 1 mHz, so the motion has no period")
    den = math.lcm(*(q.denominator for q in fr))
    g = Fraction(math.gcd(*(int(q * den) for q in fr)), den)
    period = float(1 / g)
    if period > MAX_PERIOD:
        raise ValueError(f"{where}: the frequencies have a common period of {period:g} s, more than {MAX_PERIOD:g} s")
    return period


def _matrix(d: dict, key: str, n: int, where: str) -> np.ndarray:
    try:
        X = np.atleast_2d(np.asarray(d[key], dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {key} must be a list of numbers or of rows of {n} numbers; got {d[key]!r}") \
            from None
    if X.ndim != 2 or X.shape[1] != n:
        raise ValueError(f"{where}: {key} must have rows of {n} numbers (one per joint); got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{where}: {key} must be finite; got {d[key]!r}")
    return X


def _positive(d: dict, key: str, where: str) -> float:
    x = d[key]
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x > 0):
        raise ValueError(f"{where}: {key} must be a number > 0; got {x!r}")
    return float(x)


@dataclass(frozen=True)
class TrajectorySpec:
    """A validated description of a periodic motion for one robot (see the module docstring).

    Parameters
    ----------
    kind : {"multisine", "fourier", "circle", "figure8"}
        The motion.
    period : float
        Its period [s].
    params : dict
        Its fields (arrays in rad, rad/s, Hz or m).
    source : str, optional
        Where it was read (for messages).
    """

    kind: str
    period: float
    params: dict = field(default_factory=dict)
    source: str = "<dict>"

    def center(self, robot) -> np.ndarray:
        """The centre (joint-space) or start posture (task-space) [rad], shape ``(n,)``.

        Parameters
        ----------
        robot : robots.Robot
            The robot (its home and centre postures).

        Returns
        -------
        numpy.ndarray
            The posture.
        """
        c = self.params.get("center", "home")
        if isinstance(c, str):
            return np.array(robot.q_home if c == "home" else robot.q_center, float)
        return np.array(c, float)

    def build(self, robot, duration: float, center=None, model=None):
        """The trajectory over ``duration`` seconds, checked against the robot's limits.

        Parameters
        ----------
        robot : robots.Robot
            The robot.
        duration : float
            Length [s].
        center : array_like, optional
            Another centre / start posture [rad] (default: the file's).
        model : robots.NominalModel, optional
            Kinematics of a task-space path (default: built from ``robot``).

        Returns
        -------
        gp_control.types.Trajectory
            The reference.

        Raises
        ------
        ValueError
            At the first limit violation: the joint, the time and the value.
        """
        from gp_control.trajectories import FourierSeries, JointSinusoid, TaskSpaceTrajectory

        q0 = self.center(robot) if center is None else np.array(center, float)
        p = self.params
        if self.kind == "multisine":
            tr = JointSinusoid(q0, p["amplitude"], p["frequency"], p.get("phase", 0.0), duration=duration)
        elif self.kind == "fourier":
            tr = FourierSeries(q0, p["a"], p["b"], 2 * math.pi / self.period, duration=duration)
        else:
            if model is None:
                import robots

                model = robots.NominalModel(robot)
            tr = TaskSpaceTrajectory.figure(model, self.kind, q_start=q0, radius=p["radius"],
                                            omega=2 * math.pi / self.period, duration=duration)
        try:
            tr.validate(robot, horizon=duration)
        except ValueError as err:
            raise ValueError(f"{self.source}: {err}") from None
        return tr

    def describe(self) -> dict:
        """A JSON-able record of the motion (``metrics.json``).

        Returns
        -------
        dict
            Kind, period, file and fields.
        """
        out = {"kind": self.kind, "period": self.period, "file": self.source}
        for k, v in self.params.items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


def _center(d: dict, n: int, where: str):
    c = d.get("center", "home")
    if isinstance(c, str):
        if c not in ("home", "center"):
            raise ValueError(f"{where}: center must be 'home', 'center' or a list of {n} angles; got {c!r}")
        return c
    q = _matrix({"center": c}, "center", n, where)
    if q.shape[0] != 1:
        raise ValueError(f"{where}: center must be one posture of {n} angles; got shape {q.shape}")
    return q[0]


def spec_from_dict(d: dict, robot, source: str = "<dict>") -> TrajectorySpec:
    """Check a motion description against the robot's joint count and return it as a :class:`TrajectorySpec`.

    Parameters
    ----------
    d : dict
        The description (module docstring).
    robot : robots.Robot
        The robot (its number of joints).
    source : str, optional
        Where it came from (for messages).

    Returns
    -------
    TrajectorySpec
        The checked description (its limits are checked by :meth:`TrajectorySpec.build`).
    """
    if not isinstance(d, dict):
        raise ValueError(f"{source}: must be a mapping with a 'kind' ({', '.join(KINDS)}); got {type(d).__name__}")
    kind = d.get("kind")
    if kind not in KINDS:
        raise ValueError(f"{source}: kind must be one of {', '.join(KINDS)}; got {kind!r}")
    missing = sorted(_FIELDS[kind] - set(d))
    unknown = sorted(set(d) - _FIELDS[kind] - _OPTIONAL[kind] - {"kind"})
    if missing or unknown:
        raise ValueError(f"{source}: a {kind} needs {', '.join(sorted(_FIELDS[kind]))} (optional: "
                         f"{', '.join(sorted(_OPTIONAL[kind]))}); " +
                         (f"missing {', '.join(missing)}" if missing else f"unknown {', '.join(unknown)}"))
    n = robot.n
    p = {"center": _center(d, n, source)}
    if kind == "multisine":
        A, f = _matrix(d, "amplitude", n, source), _matrix(d, "frequency", n, source)
        if f.shape != A.shape or np.any(f < 0):
            raise ValueError(f"{source}: frequency must be >= 0 Hz with the shape of amplitude {A.shape}; got "
                             f"{f.shape}")
        p.update(amplitude=A, frequency=f, phase=_matrix(d, "phase", n, source) if "phase" in d else 0.0)
        period = common_period(f[A != 0], source)
    elif kind == "fourier":
        period = _positive(d, "period", source)
        a, b = _matrix(d, "a", n, source), _matrix(d, "b", n, source)
        if a.shape != b.shape:
            raise ValueError(f"{source}: a and b must have the same shape; got {a.shape} and {b.shape}")
        p.update(a=a, b=b)
    else:
        period = _positive(d, "period", source)
        p["radius"] = _positive(d, "radius", source)
    return TrajectorySpec(kind, period, p, source)


def load_spec(path, robot) -> TrajectorySpec:
    """Read a YAML motion file (module docstring) for ``robot``.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    robot : robots.Robot
        The robot.

    Returns
    -------
    TrajectorySpec
        The checked description; :meth:`TrajectorySpec.build` makes the trajectory and checks the limits.
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"trajectory file {str(path)!r} does not exist")
    try:
        d = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: not valid YAML: {' '.join(str(err).split())}") from None
    return spec_from_dict(d, robot, str(path))
