"""Robot descriptions: one URDF per robot that both engines load, plus an actuator-level sidecar.

A :class:`Robot` is a frozen, validated description (Pinocchio's ``Model`` / MuJoCo's ``MjModel`` idea): names,
limits, actuated mask, end-effector frame, the plant's default friction, armature and encoder resolution. It owns
nothing mutable; the nominal model (:mod:`robots.nominal`) and the plant (:mod:`robots.plant`) are built from it.

Shipped robots (``robots.load(name)``): ``iiwa7`` (KUKA LBR iiwa 7 R800), ``pendubot`` (2-DoF, joint 2 passive),
``wam4`` (Barrett WAM 4-DoF). Any fixed-base URDF with inertials, as vendors publish it (meshes, gripper
branches, ``<dynamics>``, transmissions: cleaned by :mod:`robots.urdf`), or a serial MJCF:
:func:`from_description`, or ``robots.load(path)``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from gp_control.validation import as_vector, check_positive
from robots.urdf import clean_urdf

DESCRIPTIONS = Path(__file__).resolve().parent / "descriptions"
SHIPPED = ("iiwa7", "pendubot", "wam4")

__all__ = ["Robot", "FrictionParams", "load", "from_description", "from_sidecar", "SIDECAR_EXTRAS", "SHIPPED", "DESCRIPTIONS"]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class FrictionParams:
    r"""Per-joint friction of the plant (never known to the nominal model).

    .. math::
        \tau_{f,i}(\dot q_i) = -\Big[b_i \dot q_i + \big(f_{c,i} + (f_{s,i} - f_{c,i})
        e^{-(\dot q_i / v_{s,i})^2}\big)\tanh(\dot q_i / v_{\epsilon,i})\Big]

    The tanh replaces sign(q̇) so the law is smooth enough to integrate explicitly (its stiffness is f_s / v_eps).

    Parameters
    ----------
    viscous : numpy.ndarray
        Viscous coefficients ``b`` [N·m·s/rad], shape ``(n,)``.
    coulomb : numpy.ndarray
        Coulomb levels ``f_c`` [N·m], shape ``(n,)``.
    static : numpy.ndarray
        Static (breakaway) levels ``f_s >= f_c`` [N·m], shape ``(n,)``.
    v_stribeck : numpy.ndarray
        Stribeck velocities ``v_s`` [rad/s], shape ``(n,)``.
    v_smooth : numpy.ndarray
        Smoothing velocities ``v_eps`` of the tanh [rad/s], shape ``(n,)``.
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    static: np.ndarray
    v_stribeck: np.ndarray
    v_smooth: np.ndarray

    @staticmethod
    def create(n: int, viscous=0.0, coulomb=0.0, static=None, v_stribeck=0.05, v_smooth=0.01) -> "FrictionParams":
        """Validated friction parameters for ``n`` joints from scalars or per-joint vectors.

        Parameters
        ----------
        n : int
            Number of joints.
        viscous : float or array_like, optional
            Viscous coefficients [N·m·s/rad], >= 0.
        coulomb : float or array_like, optional
            Coulomb levels [N·m], >= 0.
        static : float or array_like, optional
            Static levels [N·m], >= the Coulomb levels; default equal to ``coulomb`` (no Stribeck peak).
        v_stribeck : float or array_like, optional
            Stribeck velocities [rad/s], > 0.
        v_smooth : float or array_like, optional
            Smoothing velocities of the tanh [rad/s], > 0.

        Returns
        -------
        FrictionParams
            The frozen parameters; ``ValueError`` names the first entry out of range.
        """
        b = as_vector("friction.viscous", viscous, n)
        fc = as_vector("friction.coulomb", coulomb, n)
        fs = fc.copy() if static is None else as_vector("friction.static", static, n)
        vs = as_vector("friction.v_stribeck", v_stribeck, n)
        ve = as_vector("friction.v_smooth", v_smooth, n)
        check_positive("friction.viscous", b, strict=False)
        check_positive("friction.coulomb", fc, strict=False)
        check_positive("friction.v_stribeck", vs)
        check_positive("friction.v_smooth", ve)
        if np.any(fs < fc):
            raise ValueError(f"friction.static must be >= friction.coulomb per joint; got static={fs}, coulomb={fc}")
        return FrictionParams(_frozen(b), _frozen(fc), _frozen(fs), _frozen(vs), _frozen(ve))

    @staticmethod
    def zero(n: int) -> "FrictionParams":
        """Frictionless parameters for ``n`` joints.

        Parameters
        ----------
        n : int
            Number of joints.

        Returns
        -------
        FrictionParams
            All levels and coefficients zero.
        """
        return FrictionParams.create(n)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.viscous.shape[0]

    @property
    def is_zero(self) -> bool:
        """Whether every viscous, Coulomb and static level is zero (the plant then skips the friction term)."""
        return not (np.any(self.viscous) or np.any(self.coulomb) or np.any(self.static))

    def scaled(self, factor: float) -> "FrictionParams":
        """The same law with the viscous, Coulomb and static levels multiplied by ``factor``.

        Parameters
        ----------
        factor : float
            Non-negative scale of the levels; the Stribeck and smoothing velocities are kept.

        Returns
        -------
        FrictionParams
            The scaled parameters (a new object).
        """
        return FrictionParams.create(self.n, self.viscous * factor, self.coulomb * factor, self.static * factor,
                                     self.v_stribeck, self.v_smooth)

    def torque(self, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Friction generalized force at velocity ``v`` (opposes motion).

        Parameters
        ----------
        v : numpy.ndarray
            Joint velocities, shape ``(n,)`` [rad/s].
        out : numpy.ndarray, optional
            Output buffer of shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            ``tau_f(v)`` [N·m]; see :func:`robots.friction.friction_torque`.
        """
        from robots.friction import friction_torque

        return friction_torque(self, v, out)


@dataclass(frozen=True)
class Robot:
    """Frozen description of a fixed-base serial robot.

    Parameters
    ----------
    name : str
        Short name (a shipped robot's, or the file stem).
    description_path : pathlib.Path
        The user's description file (URDF or MJCF).
    joint_names : tuple of str
        The ``n`` moving joints of the main chain, root to tip.
    q_min, q_max : numpy.ndarray
        Position limits [rad], shape ``(n,)``.
    v_max : numpy.ndarray
        Velocity limits [rad/s], shape ``(n,)``.
    tau_max : numpy.ndarray
        Torque limits [N·m], shape ``(n,)``; the plant saturates at them.
    actuated : numpy.ndarray
        Boolean mask, shape ``(n,)``; passive joints receive zero torque.
    ee_frame : str
        End-effector link or frame.
    q_home : numpy.ndarray
        Home configuration [rad], shape ``(n,)``.
    armature : numpy.ndarray
        Reflected rotor inertia [kg·m²], shape ``(n,)``, added to the diagonal of M by the plant.
    friction : FrictionParams
        The plant's friction (the nominal model never sees it).
    counts_per_rev : int
        Encoder resolution.
    extras : dict, optional
        Robot-specific data from the sidecar (e.g. ``q_center``), read-only.
    urdf : str or None, optional
        The cleaned URDF text both engines load; ``None`` for MJCF, which they load from the file.
    locked : types.MappingProxyType, optional
        The joints locked off the main chain and their values.
    a_max : numpy.ndarray or None, optional
        Acceleration limits [rad/s²] (``None``: none; :attr:`accel_max` reads them as inf).
    """

    name: str
    description_path: Path
    joint_names: tuple[str, ...]
    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    tau_max: np.ndarray
    actuated: np.ndarray
    ee_frame: str
    q_home: np.ndarray
    armature: np.ndarray
    friction: FrictionParams
    counts_per_rev: int
    extras: dict = field(default_factory=dict, compare=False)
    urdf: str | None = field(default=None, repr=False, compare=False)   # cleaned URDF both engines load
    locked: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))  # joint -> locked value
    a_max: np.ndarray | None = field(default=None, compare=False)   # acceleration limits [rad/s²]; None: none

    @property
    def accel_max(self) -> np.ndarray:
        """Per-joint acceleration limit [rad/s² or m/s²] (+inf where the description gives none)."""
        return _frozen(np.full(self.n, np.inf) if self.a_max is None else self.a_max)

    @property
    def n(self) -> int:
        """Number of moving joints of the main chain."""
        return len(self.joint_names)

    @property
    def q_range(self) -> np.ndarray:
        """Width of the joint range ``q_max - q_min`` [rad], shape ``(n,)``."""
        return self.q_max - self.q_min

    @property
    def q_center(self) -> np.ndarray:
        """Centre of the workspace [rad]: the sidecar's ``q_center`` if given, else the middle of the joint range."""
        c = self.extras.get("q_center")
        return _frozen(c) if c is not None else _frozen(0.5 * (self.q_min + self.q_max))

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, description={self.description_path.name})"


def from_description(path, *, name: str | None = None, ee_frame: str | None = None, lock: dict | None = None,
                     armature=0.0, friction: FrictionParams | dict | None = None, counts_per_rev: int = 2 ** 18,
                     q_home=None, a_max=None, extras: dict | None = None) -> Robot:
    """Build a :class:`Robot` from a fixed-base URDF with inertials (a user's own robot, a vendor's URDF).

    A URDF is cleaned first (:mod:`robots.urdf`): geometry and non-dynamics blocks dropped, moving joints off the
    main chain locked, ``<dynamics>`` read, every moved link checked for physical consistency (``ValueError``
    naming the link otherwise). What was dropped or locked is said in one :class:`~robots.DescriptionNotice`
    each. Both engines load the cleaned text (``Robot.urdf``, in memory only).

    Parameters
    ----------
    path : str or pathlib.Path
        URDF file (``.urdf``). MJCF (``.xml``) is accepted when it has a single serial chain of hinge joints;
        Pinocchio reads it with ``buildModelFromMJCF`` (no cleaning, no locking).
    name : str, optional
        The robot's name (default: the file stem).
    ee_frame : str, optional
        End-effector link; the main chain runs from the root to it (default: the end of the longest chain
        of moving joints; when ends tie, as two fingers do, their deepest common link).
    lock : dict, optional
        ``{joint: value}`` [rad or m] for locked joints (default: 0 clipped into the joint's limits, or what
        a ``<mimic>`` implies); a joint named here is locked even on the main chain.
    armature : float or array_like, optional
        Plant-side reflected rotor inertia [kg·m²] (the URDF cannot carry it).
    friction : FrictionParams or dict, optional
        The plant's friction. Default: viscous = ``<dynamics damping>``, Coulomb = static =
        ``<dynamics friction>`` (0 where absent). A dict overrides those entries (the others keep the URDF's
        values); a :class:`FrictionParams` replaces them all.
    counts_per_rev : int, optional
        Plant-side encoder resolution.
    q_home : array_like, optional
        Home configuration [rad]. The default is 0 on every joint where 0 lies at least 10 % of the range inside
        the limits, else the middle of the range (a vendor's joint whose range starts at 0 — Z1's elbow, Kinova's
        shoulder — would otherwise rest on its stop, where no motion about it fits inside the limits).
    a_max : array_like, optional
        Acceleration limits [rad/s²] (a URDF has none; default +inf), respected by the default motions.
    extras : dict, optional
        Robot-specific data kept in :attr:`Robot.extras`.

    Returns
    -------
    Robot
        The frozen description.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"robot description {str(path)!r} does not exist")
    joint_names, lim, ee, actuated, urdf, locked, from_file = _read_description(path, ee_frame, lock, name)
    n = len(joint_names)
    if n == 0:
        raise ValueError(f"{path}: no moving joints" + (f" left after locking {', '.join(locked)}" if locked else ""))
    fr = _friction(friction, from_file, n, path)
    arm = as_vector("armature", armature, n)
    check_positive("armature", arm, strict=False)
    if int(counts_per_rev) < 2:
        raise ValueError(f"counts_per_rev must be an integer >= 2; got {counts_per_rev!r}")
    qh = _default_home(lim["q_min"], lim["q_max"]) if q_home is None else as_vector("q_home", q_home, n)
    am = None if a_max is None else _frozen(as_vector("a_max", a_max, n, finite=False))
    if am is not None and not np.all(am > 0):   # +inf (no limit on that joint) is fine; nan, 0, < 0 are not
        raise ValueError(f"a_max must be > 0 [rad/s²] per joint (inf: no limit); got {am}")
    robot = Robot(
        name=name or path.stem, description_path=path, joint_names=joint_names,
        q_min=_frozen(lim["q_min"]), q_max=_frozen(lim["q_max"]), v_max=_frozen(lim["v_max"]),
        tau_max=_frozen(lim["tau_max"]), actuated=_frozen(actuated).astype(bool), ee_frame=ee,
        q_home=_frozen(qh), armature=_frozen(arm), friction=fr, counts_per_rev=int(counts_per_rev),
        extras=dict(extras or {}), urdf=urdf, locked=MappingProxyType(dict(locked)), a_max=am,
    )
    robot.actuated.setflags(write=False)
    if np.any(robot.q_home < robot.q_min) or np.any(robot.q_home > robot.q_max):
        raise ValueError(f"{robot.name}: q_home {robot.q_home} lies outside the joint limits")
    return robot


def _read_description(path: Path, ee_frame, lock, name):
    """Joint names, limits, end effector, actuated mask, cleaned URDF text, locked joints and the file's friction."""
    if path.suffix.lower() == ".urdf":
        clean = clean_urdf(path, ee_frame=ee_frame, lock=lock, name=name)
        lim = clean.limits
        return (tuple(j.get("name") for j in clean.joints), lim, clean.ee_frame, lim["tau_max"] > 0, clean.xml,
                clean.locked, {"viscous": clean.damping, "coulomb": clean.friction})
    if path.suffix.lower() == ".xml":
        if lock:
            raise ValueError(f"lock= is supported for URDF descriptions only; {path} is MJCF")
        joint_names, lim, ee, actuated = _from_mjcf(path, ee_frame)
        return joint_names, lim, ee, actuated, None, {}, {}
    raise ValueError(f"robot description {str(path)!r}: expected a .urdf or MJCF .xml file")


def _friction(friction, from_file: dict, n: int, path: Path) -> FrictionParams:
    """The plant's friction: a FrictionParams as given, else the file's values with the dict's entries over them."""
    if isinstance(friction, FrictionParams):
        fr = friction
    elif friction is None or isinstance(friction, dict):
        fr = FrictionParams.create(n, **{**from_file, **(friction or {})})
    else:
        raise TypeError(f"friction must be None, a dict or a FrictionParams; got {type(friction).__name__}")
    if fr.n != n:
        raise ValueError(f"friction has {fr.n} joints; {path} has {n} moving joints on the main chain")
    return fr


def _default_home(q_min: np.ndarray, q_max: np.ndarray) -> np.ndarray:
    """0 where it is at least 10 % of the range inside the limits, else mid-range (0 clipped if unbounded)."""
    rng = q_max - q_min
    with np.errstate(invalid="ignore"):   # ±inf limits: nan here, replaced below
        inside = (q_min + 0.1 * rng <= 0.0) & (0.0 <= q_max - 0.1 * rng)
        mid = np.where(np.isfinite(rng), 0.5 * (q_min + q_max), np.clip(0.0, q_min, q_max))
    return np.where(inside | ~np.isfinite(rng), np.clip(0.0, q_min, q_max), mid)


def _from_mjcf(path: Path, ee_frame):
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(path))
    if m.nq != m.nv or np.any(m.jnt_type != mujoco.mjtJoint.mjJNT_HINGE):
        raise ValueError(f"{path}: only hinge joints on a fixed base are supported")
    names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt))
    lo = np.where(m.jnt_limited, m.jnt_range[:, 0], -np.inf)
    hi = np.where(m.jnt_limited, m.jnt_range[:, 1], np.inf)
    tau = np.full(m.njnt, np.inf)
    for a in range(m.nu):
        j = m.actuator_trnid[a, 0]
        if m.actuator_forcelimited[a]:
            tau[j] = m.actuator_forcerange[a, 1]
    for b in range(1, m.nbody):
        if m.body_dofnum[b] > 0 and m.body_mass[b] <= 0:
            raise ValueError(f"{path}: body {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)!r} has no mass")
    ee = ee_frame or mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody - 1)
    return names, {"q_min": lo, "q_max": hi, "v_max": np.full(m.njnt, np.inf), "tau_max": tau}, ee, tau > 0


#: The sidecar keys kept in :attr:`Robot.extras` (read by the layers above; ``presets`` holds per-experiment data).
SIDECAR_EXTRAS = ("q_center", "elastic", "presets")


def from_sidecar(path, **kwargs) -> Robot:
    """A robot from its actuator-level sidecar (JSON), whose ``urdf`` entry names the description beside it.

    The sidecar holds what a URDF cannot: ``ee_frame``, ``armature``, ``friction``, ``counts_per_rev``,
    ``q_home``, optionally ``a_max``, ``q_center``, ``elastic``, ``notes`` and ``presets`` (per-experiment data
    such as start postures, test motions and gains, keyed by experiment; each experiment documents its keys and
    derives what is missing from the robot's limits).

    Parameters
    ----------
    path : str or pathlib.Path
        The sidecar file.
    **kwargs
        Keyword arguments of :func:`from_description`; they override the sidecar's values.

    Returns
    -------
    Robot
        The frozen description.

    Raises
    ------
    ValueError
        The sidecar is not valid JSON or lacks its ``urdf`` entry.
    """
    path = Path(path)
    try:
        side = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"robot sidecar {path}: not valid JSON ({exc})") from None
    if not isinstance(side, dict) or "urdf" not in side:
        raise ValueError(f"robot sidecar {path}: expected a JSON object with a 'urdf' entry naming the description")
    extras = {k: side[k] for k in SIDECAR_EXTRAS if k in side}
    extras["notes"] = side.get("notes", {})
    known = {k: side[k] for k in ("ee_frame", "armature", "friction", "counts_per_rev", "q_home", "a_max", "lock")
             if k in side}
    return from_description(path.parent / side["urdf"], **{"name": side.get("name", path.stem), **known,
                                                           "extras": extras, **kwargs})


def load(spec: str | Path, **kwargs) -> Robot:
    """A shipped robot by name (``"iiwa7"``, ``"pendubot"``, ``"wam4"``), a sidecar ``.json`` or a ``.urdf``/``.xml`` file by path.

    Parameters
    ----------
    spec : str or pathlib.Path
        A shipped robot's name, a sidecar's path (see :func:`from_sidecar`) or a description file's path.
    **kwargs
        Keyword arguments of :func:`from_description`; for a shipped robot they override its sidecar's values.

    Returns
    -------
    Robot
        The frozen description.
    """
    if isinstance(spec, str) and spec in SHIPPED:
        return from_sidecar(DESCRIPTIONS / f"{spec}.json", **{"name": spec, **kwargs})
    if isinstance(spec, (str, Path)) and Path(spec).is_file():
        if Path(spec).suffix == ".json":
            return from_sidecar(spec, **kwargs)
        return from_description(spec, **kwargs)
    raise ValueError(f"unknown robot {str(spec) if isinstance(spec, Path) else spec!r}: neither a shipped robot "
                     f"({', '.join(SHIPPED)}) nor an existing .urdf/.xml file")
