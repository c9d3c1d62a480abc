r"""Cleaning a published URDF into the one description both engines load.

URDFs as vendors and ROS description packages publish them carry much that rigid-body dynamics does not need
and that keeps one engine or the other from loading them: ``package://`` meshes, gripper fingers branching off
the arm, ``<dynamics>`` tags that MuJoCo would turn into its own damping, ``<transmission>`` and ``<gazebo>``
blocks. :func:`clean_urdf` reads such a file and returns one cleaned URDF text that Pinocchio
(``buildModelFromXML``) and MuJoCo (``MjSpec.from_string``) both load, so plant and model cannot drift apart:

* every ``<visual>`` and ``<collision>`` is dropped (contacts are off in the plant and inertia comes from
  ``<inertial>``; MuJoCo would otherwise derive the inertia of an inertial-less link from its collision
  geometry, which Pinocchio never does), and every top-level element other than ``<link>``/``<joint>``
  (``<transmission>``, ``<gazebo>``, ``<material>``, ``<ros2_control>``, ``<mujoco>`` …);
* the main chain is the path from the root link to the end-effector link (``ee_frame``, or by default the end
  of the longest chain of moving joints; when several ends tie, as two fingers do, their deepest common link).
  Every other moving joint is *locked*: turned into a fixed joint whose origin is the original origin composed
  with the joint's motion at the locked value, as ``pinocchio.buildReducedModel`` does. The locked value is
  ``lock[name]`` when given, else the value a ``<mimic>`` tag implies from its locked master, else 0 clipped
  into the joint's limits. Joints named in ``lock`` are locked even on the main chain;
* ``<dynamics damping friction>`` of the main chain are read (they become the plant's viscous and Coulomb
  friction, see :func:`robots.from_description`) and stripped, as are ``<calibration>``,
  ``<safety_controller>`` and ``<mimic>`` (a mimic joint on the main chain moves on its own, as it does in
  Pinocchio's and MuJoCo's URDF readers by default). A ``continuous`` joint of the main chain becomes a
  ``revolute`` one with limits ±1e10 rad (Pinocchio would give it two coordinates, cos and sin); its
  ``Robot`` limits stay ±inf;
* every moved link (child of a main-chain joint, or rigidly attached to one, locked branches included) is
  checked for physical consistency (:func:`robots.inertia.consistency_violations`): mass > 0, inertia positive
  definite, triangle inequalities. A rigidly attached link may be a massless frame: no ``<inertial>``, or a
  zero tensor with a mass of at most :data:`MASSLESS` (the 1e-9 kg placeholders ROS exporters write for tool
  frames); a real mass with a zero tensor is refused (an inertia left out). Links fixed to the world do not
  enter the dynamics and are not checked;
* an end-of-chain gripper: when ``ee_frame`` is not given, the last moving joints of the main chain whose names
  say gripper, finger or jaw (``jointGripper``, ``gripper``, ``finger_joint``) are locked like the branches —
  they open a hand, they do not move the arm — unless every moving joint of the chain is so named (a finger
  robot). The notice names them; ``ee_frame=`` a link beyond them keeps them moving.

What was dropped and what was locked is said once per load, each as one :class:`DescriptionNotice` (a
``UserWarning``: filter it with ``warnings.filterwarnings("ignore", category=robots.DescriptionNotice)``).
The cleaned text lives in memory only (``Robot.urdf``); nothing is written next to the user's file.
"""
from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robots.inertia import consistency_violations
from robots.rotations import axis_angle, matrix_rpy, rpy_matrix

__all__ = ["DescriptionNotice", "CleanURDF", "clean_urdf"]

MOVING = ("revolute", "prismatic", "continuous")
_GRIPPER = re.compile(r"gripper|finger|jaw", re.IGNORECASE)
MASSLESS = 1e-6
"""[kg] A rigidly attached link with a zero inertia tensor and at most this mass is a massless frame."""
_JOINT_KEEP = ("parent", "child", "origin", "axis", "limit")
_UNBOUNDED = 1e10   # limits written for a continuous joint turned revolute [rad]; never reached


class DescriptionNotice(UserWarning):
    """What :func:`robots.from_description` changed in a description to load it (geometry dropped, joints locked)."""


@dataclass(frozen=True)
class CleanURDF:
    """Result of :func:`clean_urdf`: the cleaned text and what the main chain is.

    Parameters
    ----------
    xml : str
        The cleaned URDF text.
    joints : tuple of xml.etree.ElementTree.Element
        Moving joints of the main chain, root to end effector (cleaned elements).
    limits : dict
        ``q_min``, ``q_max``, ``v_max``, ``tau_max`` of the main chain.
    ee_frame : str
        The end-effector link.
    locked : dict
        Locked joint name -> value [rad or m].
    damping : numpy.ndarray
        ``<dynamics damping>`` per main-chain joint [N·m·s/rad].
    friction : numpy.ndarray
        ``<dynamics friction>`` per main-chain joint [N·m].
    """

    xml: str
    joints: tuple[ET.Element, ...]   # moving joints of the main chain, root to end effector (cleaned elements)
    limits: dict                     # q_min, q_max, v_max, tau_max of the main chain
    ee_frame: str
    locked: dict                     # locked joint name -> value [rad or m]
    damping: np.ndarray              # <dynamics damping> per main-chain joint [N·m·s/rad]
    friction: np.ndarray             # <dynamics friction> per main-chain joint [N·m]


def _floats(text: str | None, n: int, default: float, what: str) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    try:
        v = np.array([float(x) for x in text.split()])
    except ValueError:
        raise ValueError(f"{what}: expected {n} numbers; got {text!r}") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{what}: expected {n} finite numbers; got {text!r}")
    return v


def _attr(el: ET.Element | None, key: str, default: float, what: str) -> float:
    if el is None or el.get(key) is None:
        return default
    return float(_floats(el.get(key), 1, default, f"{what} {key}")[0])


def _fmt(v: np.ndarray) -> str:
    return " ".join(repr(float(x)) for x in v)   # repr round-trips a float64 exactly


class _Tree:
    """Links and joints of a URDF, with the parent joint of every link."""

    def __init__(self, path: Path, root: ET.Element):
        self.path = path
        self.links = {link.get("name"): link for link in root.findall("link")}
        self.joints = root.findall("joint")
        self.parent_joint: dict[str, ET.Element] = {}
        self.child_joints: dict[str, list[ET.Element]] = {name: [] for name in self.links}
        for j in self.joints:
            name, jtype = j.get("name"), j.get("type")
            if jtype in ("floating", "planar"):
                raise ValueError(f"{path}: joint {name!r} is {jtype}; only fixed-base robots are supported")
            if jtype not in MOVING + ("fixed",):
                raise ValueError(f"{path}: joint {name!r} has type {jtype!r}; expected one of "
                                 f"{', '.join(MOVING + ('fixed',))}")
            pe, ce = j.find("parent"), j.find("child")
            if pe is None or ce is None:
                raise ValueError(f"{path}: joint {name!r} needs a <parent link=...> and a <child link=...>")
            parent, child = pe.get("link"), ce.get("link")
            for link in (parent, child):
                if link not in self.links:
                    raise ValueError(f"{path}: joint {name!r} refers to link {link!r}, which is not defined")
            if child in self.parent_joint:
                raise ValueError(f"{path}: link {child!r} is the child of two joints "
                                 f"({self.parent_joint[child].get('name')!r}, {name!r}); a URDF is a tree")
            self.parent_joint[child] = j
            self.child_joints[parent].append(j)
        if not self.links:
            raise ValueError(f"{path}: the URDF defines no <link> (an empty <robot>, as a xacro file expanded "
                             "without calling its macro is)")
        roots = [name for name in self.links if name not in self.parent_joint]
        if len(roots) != 1:
            raise ValueError(f"{path}: expected one root link; found {roots}")
        self.root = roots[0]

    def path_to(self, link: str) -> list[ET.Element]:
        """Joints from the root link down to ``link``."""
        out = []
        while link in self.parent_joint:
            j = self.parent_joint[link]
            out.append(j)
            link = j.find("parent").get("link")
        return out[::-1]

    def default_ee(self) -> str:
        """End of the longest chain of moving joints; on a tie, the deepest link common to the tied ends."""
        leaves = [name for name, kids in self.child_joints.items() if not kids]
        if not self.joints:
            raise ValueError(f"{self.path}: URDF has no joints")
        depth = {leaf: sum(j.get("type") in MOVING for j in self.path_to(leaf)) for leaf in leaves}
        best = max(depth.values())
        paths = [self.path_to(leaf) for leaf in leaves if depth[leaf] == best]
        common = 0
        while all(len(p) > common and p[common] is paths[0][common] for p in paths):
            common += 1
        return paths[0][common - 1].find("child").get("link") if common else self.root


def _strip(root: ET.Element) -> tuple[int, int, dict[str, int]]:
    """Drop geometry and non-dynamics blocks in place; return (geometries, meshes, {other tag: count})."""
    geometries = meshes = 0
    blocks: dict[str, int] = {}
    for el in list(root):
        if el.tag not in ("link", "joint"):
            blocks[el.tag] = blocks.get(el.tag, 0) + 1
            root.remove(el)
    for link in root.findall("link"):
        for el in list(link):
            if el.tag in ("visual", "collision"):
                geometries += 1
                meshes += len(el.findall("geometry/mesh"))
            if el.tag != "inertial":
                link.remove(el)
    return geometries, meshes, blocks


def _inertial(link: ET.Element, what: str) -> tuple[float, np.ndarray] | None:
    inertial = link.find("inertial")
    if inertial is None:
        return None
    mass = _attr(inertial.find("mass"), "value", 0.0, f"{what} <mass>")
    I = np.zeros((3, 3))
    t = inertial.find("inertia")
    if t is not None:
        g = {k: _attr(t, k, 0.0, f"{what} <inertia>") for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        I = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
    return mass, I


def _check_consistency(tree: _Tree, main: list[ET.Element]) -> None:
    """Every link moved by a main-chain joint must be physically consistent (see the module docstring)."""
    path = tree.path
    stack = [(j.find("child").get("link"), j) for j in main]
    first = {id(j) for j in main}
    seen = set()
    while stack:
        link, mover = stack.pop()
        if link in seen:
            continue
        seen.add(link)
        moved_directly = id(tree.parent_joint[link]) in first
        info = _inertial(tree.links[link], f"{path}: link {link!r}")
        if moved_directly and (info is None or info[0] == 0.0 and not np.any(info[1])):
            raise ValueError(
                f"{path}: link {link!r} (moved by joint {mover.get('name')!r}) has no <inertial> with mass > 0 "
                "and an <inertia> tensor; dynamics need inertials on every moving link")
        point_frame = (info is not None and not moved_directly and not np.any(info[1])
                       and 0.0 <= info[0] <= MASSLESS)
        if info is not None and (info[0] != 0.0 or np.any(info[1])) and not point_frame:
            why = consistency_violations(*info)
            if not np.any(info[1]) and info[0] > 0:   # a real mass, no tensor: say what is missing
                why = [f"mass {info[0]:g} kg with a zero inertia tensor (its rotational inertia is missing; only a "
                       f"massless frame, mass <= {MASSLESS:g} kg, may have none)"]
            if why:
                how = (f"moved by joint {mover.get('name')!r}" if moved_directly
                       else f"rigidly attached to a link moved by joint {mover.get('name')!r}")
                raise ValueError(f"{path}: link {link!r} ({how}) is not physically consistent: {'; '.join(why)}")
        for j in tree.child_joints[link]:
            if id(j) not in first:
                stack.append((j.find("child").get("link"), mover))


def _limits(path: Path, joints: list[ET.Element]) -> dict[str, np.ndarray]:
    n = len(joints)
    q_min, q_max = np.full(n, -np.inf), np.full(n, np.inf)
    v_max, tau_max = np.full(n, np.inf), np.full(n, np.inf)
    for i, j in enumerate(joints):
        lim, what = j.find("limit"), f"{path}: joint {j.get('name')!r} <limit>"
        if j.get("type") != "continuous":
            q_min[i] = _attr(lim, "lower", -np.inf, what)
            q_max[i] = _attr(lim, "upper", np.inf, what)
        v_max[i] = _attr(lim, "velocity", np.inf, what)
        tau_max[i] = _attr(lim, "effort", np.inf, what)
        if not q_min[i] < q_max[i]:
            raise ValueError(f"{path}: joint {j.get('name')!r} has lower limit {q_min[i]} >= upper {q_max[i]}")
        if v_max[i] <= 0:
            if tau_max[i] > 0:
                raise ValueError(f"{path}: joint {j.get('name')!r} is actuated (effort {tau_max[i]:g}) but its "
                                 f"<limit velocity> is {v_max[i]:g}: it could not move")
            v_max[i] = np.inf   # a passive joint's velocity="0": no limit given (ROS writes 0 for "unset")
    return {"q_min": q_min, "q_max": q_max, "v_max": v_max, "tau_max": tau_max}


def _lock_values(tree: _Tree, to_lock: list[ET.Element], lock: dict) -> dict[str, float]:
    """Value of every locked joint: explicit, else implied by a locked mimic master, else 0 clipped into limits."""
    limits = {j.get("name"): _limits(tree.path, [j]) for j in to_lock}
    values: dict[str, float] = {}

    def value(j: ET.Element, visiting=()) -> float:
        name = j.get("name")
        if name in values:
            return values[name]
        lo, hi = limits[name]["q_min"][0], limits[name]["q_max"][0]
        mimic = j.find("mimic")
        master = next((m for m in to_lock if mimic is not None and m.get("name") == mimic.get("joint")), None)
        if name in lock:
            q = lock[name]
        elif master is not None and name not in visiting:
            what = f"{tree.path}: joint {name!r} <mimic>"
            q = (_attr(mimic, "multiplier", 1.0, what) * value(master, visiting + (name,))
                 + _attr(mimic, "offset", 0.0, what))
            q = float(np.clip(q, lo, hi))
        else:
            q = float(np.clip(0.0, lo, hi))
        if not lo <= q <= hi:
            raise ValueError(f"lock[{name!r}] = {q!r} is outside the joint's limits [{lo:.6g}, {hi:.6g}]")
        values[name] = q
        return q

    for j in to_lock:
        value(j)
    return values


def _fix(joint: ET.Element, q: float, what: str) -> None:
    """Turn a moving joint into a fixed one at ``q``: origin ← origin · motion(q) (as buildReducedModel)."""
    o = joint.find("origin")
    xyz = _floats(None if o is None else o.get("xyz"), 3, 0.0, f"{what} <origin xyz>")
    rpy = _floats(None if o is None else o.get("rpy"), 3, 0.0, f"{what} <origin rpy>")
    ax = joint.find("axis")
    axis = _floats(None if ax is None else ax.get("xyz"), 3, 0.0, f"{what} <axis xyz>")
    if ax is None:
        axis = np.array([1.0, 0.0, 0.0])   # the URDF default axis
    norm = np.linalg.norm(axis)
    if norm == 0:
        raise ValueError(f"{what}: <axis xyz> must be non-zero")
    axis = axis / norm
    R = rpy_matrix(rpy)
    if joint.get("type") == "prismatic":
        xyz = xyz + R @ (q * axis)           # p = p_o + R_o a q
    else:
        R = R @ axis_angle(axis, q)                # R = R_o Rot(a, q)
        rpy = matrix_rpy(R)
    for el in list(joint):
        if el.tag not in ("parent", "child"):
            joint.remove(el)
    joint.set("type", "fixed")
    ET.SubElement(joint, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))


def _end_grippers(main: list[ET.Element]) -> list[ET.Element]:
    """The trailing joints of the main chain named like a gripper's, unless the whole chain is so named."""
    k = len(main)
    while k > 0 and _GRIPPER.search(main[k - 1].get("name") or ""):
        k -= 1
    return main[k:] if k > 0 else []


_STACK = 5   # _notify -> clean_urdf -> _read_description -> from_description -> its caller


def _check_lock(lock, moving: dict, path: Path) -> dict:
    """``lock=`` checked against the moving joints of the file: ``{joint: float value}``."""
    lock = {} if lock is None else lock
    if not isinstance(lock, dict):
        raise TypeError(f"lock must be a dict {{joint name: value}}; got {type(lock).__name__}")
    for jn, q in lock.items():
        if jn not in moving:
            raise ValueError(f"lock names joint {jn!r}, which is not a moving joint of {path}; moving joints are "
                             f"{', '.join(moving) or 'none'}")
        if not isinstance(q, (int, float, np.integer, np.floating)) or not math.isfinite(q):
            raise ValueError(f"lock[{jn!r}] must be a finite number [rad or m]; got {q!r}")
    return {jn: float(q) for jn, q in lock.items()}


def _dynamics(path: Path, main: list) -> tuple[np.ndarray, np.ndarray]:
    """``<dynamics damping friction>`` of the main chain (0 where absent); a continuous joint becomes an unbounded
    revolute one (Pinocchio would give it nq = 2, cos and sin; both engines: a hinge)."""
    damping, friction = np.zeros(len(main)), np.zeros(len(main))
    for i, j in enumerate(main):
        what = f"{path}: joint {j.get('name')!r} <dynamics>"
        dyn = j.find("dynamics")
        damping[i] = _attr(dyn, "damping", 0.0, what)
        friction[i] = _attr(dyn, "friction", 0.0, what)
        if damping[i] < 0 or friction[i] < 0:
            raise ValueError(f"{what}: damping and friction must be >= 0; got damping={damping[i]}, "
                             f"friction={friction[i]}")
        if j.get("type") == "continuous":   # Pinocchio would give it nq = 2 (cos, sin); both engines: a hinge
            j.set("type", "revolute")
            lim = j.find("limit")
            lim = ET.SubElement(j, "limit") if lim is None else lim
            lim.set("lower", repr(-_UNBOUNDED))
            lim.set("upper", repr(_UNBOUNDED))
    return damping, friction


def _notify(who: str, geometries: int, meshes: int, blocks: dict, grippers: list, locked: dict, ee: str) -> None:
    """One :class:`DescriptionNotice` per kind of change, attributed to the caller of ``robots.from_description``
    (``stacklevel`` counts this function, clean_urdf, from_description's reader and from_description)."""
    dropped = ([f"{geometries} visual/collision geometries ({meshes} meshes)"] if geometries else []) + [
        f"<{tag}> x{k}" for tag, k in blocks.items()]
    if dropped:
        warnings.warn(f"{who}: dropped what rigid-body dynamics does not need: {', '.join(dropped)}",
                      DescriptionNotice, stacklevel=_STACK)
    if grippers:
        names = ", ".join(f"{j.get('name')}={locked[j.get('name')]:.6g}" for j in grippers)
        warnings.warn(f"{who}: {names}: end-of-chain gripper joint(s), locked (they open the hand, they do not "
                      f"move the arm); pass ee_frame={grippers[-1].find('child').get('link')!r} to keep them "
                      "moving, lock= to choose the value", DescriptionNotice, stacklevel=_STACK)
    branches = {jn: q for jn, q in locked.items() if all(jn != g.get("name") for g in grippers)}
    if branches:
        warnings.warn(f"{who}: locked {len(branches)} joints (off the main chain to {ee!r}, or named in lock=): "
                      + ", ".join(f"{jn}={q:.6g}" for jn, q in branches.items()), DescriptionNotice, stacklevel=_STACK)


def clean_urdf(path: Path, *, ee_frame: str | None = None, lock=None, name: str | None = None) -> CleanURDF:
    """Read ``path`` and return the cleaned description (see the module docstring); warns what it changed.

    Parameters
    ----------
    path : pathlib.Path
        The URDF file.
    ee_frame : str, optional
        End-effector link (default: the end of the longest chain of moving joints).
    lock : dict, optional
        ``{joint: value}`` for locked joints.
    name : str, optional
        The robot's name in messages.

    Returns
    -------
    CleanURDF
        The cleaned text and the main chain.
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"{path}: not a valid URDF/XML file ({exc})") from exc
    if root.tag != "robot":
        raise ValueError(f"{path}: expected a <robot> root element, got <{root.tag}>")
    geometries, meshes, blocks = _strip(root)
    tree = _Tree(path, root)
    moving = {j.get("name"): j for j in tree.joints if j.get("type") in MOVING}

    lock = _check_lock(lock, moving, path)

    if ee_frame is None:
        ee = tree.default_ee()
    elif ee_frame in tree.links:
        ee = ee_frame
    else:
        raise ValueError(f"ee_frame {ee_frame!r} is not a link of {path}; links are {', '.join(tree.links)}")
    on_chain = {id(j) for j in tree.path_to(ee)}
    main = [j for j in tree.path_to(ee) if j.get("type") in MOVING and j.get("name") not in lock]
    grippers = _end_grippers(main) if ee_frame is None else []
    main = main[:len(main) - len(grippers)]
    to_lock = [j for j in moving.values() if id(j) not in on_chain or j.get("name") in lock or j in grippers]
    locked = _lock_values(tree, to_lock, lock)

    limits = _limits(path, main)
    damping, friction = _dynamics(path, main)
    for j in tree.joints:
        for el in list(j):
            if el.tag not in _JOINT_KEEP:
                j.remove(el)
    for j in to_lock:
        _fix(j, locked[j.get("name")], f"{path}: joint {j.get('name')!r}")
    _check_consistency(tree, main)

    _notify(f"robot {name or path.stem!r} ({path.name})", geometries, meshes, blocks, grippers, locked, ee)
    return CleanURDF(xml=ET.tostring(root, encoding="unicode"), joints=tuple(main), limits=limits, ee_frame=ee,
                     locked=locked, damping=damping, friction=friction)
