"""Pendubot robots from a parameter file: the hardware set is data, not code.

A parameter file (JSON) holds the physical parameters of the two links in the benchmark's terms — masses ``m``,
link lengths ``l``, COM distances from the joint ``r``, inertias about the joint axes ``I`` (each a pair for links
1, 2) — plus the motor torque limit ``tau_max`` [N·m] of joint 1, the plant's per-joint ``friction`` (``viscous``
[N·m·s/rad], ``coulomb`` [N·m], optional ``static``, ``v_stribeck``, ``v_smooth``), ``counts_per_rev``,
``v_max`` [rad/s], ``name`` and free-text ``source``/``notes``. :func:`from_params` writes the URDF (the
conventions of the shipped ``pendubot``: plane x–z, gravity −z, joints about +y, angles from the downward vertical,
q2 relative to link 1, joint 2 passive) into a cache folder and returns the :class:`~robots.Robot`; plant and
nominal model are built from it as for any robot. The in-plane moments about the COM follow from
``I − m r²``; the two out-of-plane moments are chosen as for the shipped file (a slender rod along the link: the
moment about the link axis 1e-4 kg·m²) and do not enter planar motion.

Rotors: a file may give the motors' rotor inertia ``Ir`` [kg·m²] and gear ratio ``gr`` (both or neither; one
value for both motors, as the benchmark's files do). The benchmark's plant (the double_pendulum repository,
``src/python/double_pendulum/model/plant.py``, ``mass_matrix``) adds to the link mass matrix
M₁₁ += gr²·Ir + Ir, M₂₂ += gr²·Ir, M₁₂ = M₂₁ −= gr·Ir (motor 1's rotor through its gear on joint 1; motor 2's
rotor, carried by link 1, turning at −gr·q̇₂ relative to it). A diagonal armature reproduces that exactly when
link 2's inertia about its joint is lowered by gr·Ir: the URDF's link 2 has I₂ − gr·Ir, and the armature is
(Ir·(gr² + gr + 1), Ir·(gr² + gr)) — the reflected gr²·Ir on each joint plus the coupling terms. Without
``Ir``/``gr`` the armature is 0 (as before).

Shipped parameter files (``robots/descriptions``): ``pendubot_c1.json`` (the benchmark design C.1 of the shipped
``pendubot``); the measured goal sets ``pendubot_a0.json`` (design A.0, model 2.0, as published) and
``pendubot_c0.json`` (design C.0, model 3.0, as the dynamically equivalent consistent body: the published I₂ is
below m₂r₂²; the mapping is in the file's ``source``); ``pendubot_heavy_light.json`` (a made-up STRESS CASE,
not a goal set, documented in the file: heavier link 1, lighter link 2, more friction).
"""
from __future__ import annotations

import hashlib
import os
import json
import math
import tempfile
from pathlib import Path

from robots.robot import DESCRIPTIONS, Robot, from_description

__all__ = ["from_params", "load_params", "pendubot_urdf", "rotor_armature", "PARAM_FILES"]

PARAM_FILES = {"c1": DESCRIPTIONS / "pendubot_c1.json", "a0": DESCRIPTIONS / "pendubot_a0.json",
               "c0": DESCRIPTIONS / "pendubot_c0.json", "heavy-light": DESCRIPTIONS / "pendubot_heavy_light.json"}

_PAIRS = ("m", "l", "r", "I")
_AXIAL = 1e-4  # moment about the link's own axis [kg m²] (does not enter planar motion)


def load_params(path) -> dict:
    """Read and validate a parameter file (errors name the file and the field).

    Parameters
    ----------
    path : str or pathlib.Path
        The parameter file.

    Returns
    -------
    dict
        The validated parameters.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Pendubot parameter file {str(path)!r} does not exist")
    try:
        p = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(p, dict):
        raise ValueError(f"{path}: expected a JSON object")
    for key in _PAIRS:
        v = p.get(key)
        if not (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and math.isfinite(x) and x > 0
                                                            for x in v)):
            raise ValueError(f"{path}: {key!r} must be a pair of positive numbers (links 1, 2); got {v!r}")
    if ("Ir" in p) != ("gr" in p):
        raise ValueError(f"{path}: give the rotor inertia 'Ir' and the gear ratio 'gr' together; got only "
                         f"{'Ir' if 'Ir' in p else 'gr'}")
    if "Ir" in p:
        ir, gr = p["Ir"], p["gr"]
        if not (isinstance(ir, (int, float)) and math.isfinite(ir) and ir >= 0):
            raise ValueError(f"{path}: 'Ir' must be a number >= 0 [kg·m²]; got {ir!r}")
        if not (isinstance(gr, (int, float)) and math.isfinite(gr) and gr > 0):
            raise ValueError(f"{path}: 'gr' must be a positive number; got {gr!r}")
    shift = _link2_shift(p)
    for i in range(2):
        if p["r"][i] > p["l"][i] * 1.5:
            raise ValueError(f"{path}: r[{i}] = {p['r'][i]} m is implausibly far beyond the link length l[{i}]")
        Ic = p["I"][i] - (shift if i == 1 else 0.0) - p["m"][i] * p["r"][i] ** 2
        if Ic <= 0:
            extra = f" + gr·Ir = {shift:.6g} (the rotor coupling, see robots.pendubot)" if i == 1 and shift else ""
            raise ValueError(f"{path}: I[{i}] = {p['I'][i]} kg·m² is below m r² = {p['m'][i] * p['r'][i] ** 2:.6g}"
                             f"{extra}: the inertia about the joint must include the COM term")
    for key in ("tau_max", "v_max"):
        v = p.get(key)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{path}: {key!r} must be a positive number; got {v!r}")
    if not isinstance(p.get("friction", {}), dict):
        raise ValueError(f"{path}: 'friction' must be an object of per-joint pairs")
    p.setdefault("name", path.stem)
    p.setdefault("counts_per_rev", 16384)
    return p


def _link2_shift(p: dict) -> float:
    """gr·Ir: how much of the published I₂ is the rotor coupling (0 without rotor data)."""
    return float(p["gr"]) * float(p["Ir"]) if "Ir" in p else 0.0


def rotor_armature(p: dict) -> tuple[float, float]:
    """The diagonal armature [kg·m²] that reproduces the benchmark's rotor terms (module docstring).

    Parameters
    ----------
    p : dict
        Validated parameters (:func:`load_params`); without ``Ir``/``gr`` the armature is zero.

    Returns
    -------
    tuple of float
        ``(Ir·(gr² + gr + 1), Ir·(gr² + gr))`` for joints 1, 2; with link 2's inertia about its joint lowered by
        ``gr·Ir`` in the URDF (:func:`pendubot_urdf`) the mass matrix equals the benchmark's.
    """
    if "Ir" not in p:
        return (0.0, 0.0)
    ir, gr = float(p["Ir"]), float(p["gr"])
    return (ir * (gr * gr + gr + 1.0), ir * (gr * gr + gr))


def pendubot_urdf(p: dict) -> str:
    """URDF text of a validated parameter set (:func:`load_params`).

    Parameters
    ----------
    p : dict
        The parameters.

    Returns
    -------
    str
        The URDF text.
    """
    links = []
    for i in range(2):
        m, r, I = p["m"][i], p["r"][i], p["I"][i] - (_link2_shift(p) if i == 1 else 0.0)
        Ic = I - m * r * r                                    # in-plane moment about the COM: I − m r²
        links.append(f"""  <link name="link_{i + 1}">
    <inertial>
      <origin xyz="0 0 {-r:.12g}" rpy="0 0 0"/>
      <mass value="{m:.12g}"/>
      <inertia ixx="{Ic:.12g}" ixy="0" ixz="0" iyy="{Ic:.12g}" iyz="0" izz="{_AXIAL:g}"/>
    </inertial>
  </link>""")
    two_pi = f"{2 * math.pi:.12g}"
    return f"""<?xml version="1.0"?>
<robot name="{p['name']}">
  <!-- generated by robots.pendubot from a parameter file; Pendubot convention: angles from the downward vertical,
       q2 relative to link 1, joint 2 passive -->
  <link name="base_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
{links[0]}
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="link_1"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-{two_pi}" upper="{two_pi}" effort="{p['tau_max']:.12g}" velocity="{p['v_max']:.12g}"/>
  </joint>
{links[1]}
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/><origin xyz="0 0 {-p['l'][0]:.12g}" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-{two_pi}" upper="{two_pi}" effort="0" velocity="{p['v_max']:.12g}"/>
  </joint>
  <link name="ee_link"/>
  <joint name="tip" type="fixed">
    <parent link="link_2"/><child link="ee_link"/><origin xyz="0 0 {-p['l'][1]:.12g}" rpy="0 0 0"/>
  </joint>
</robot>
"""


def from_params(path) -> Robot:
    """The :class:`~robots.Robot` of a Pendubot parameter file (URDF written to a per-content cache file).

    Parameters
    ----------
    path : str or pathlib.Path
        The parameter file.

    Returns
    -------
    Robot
        The robot.
    """
    p = load_params(path)
    text = pendubot_urdf(p)
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    folder = Path(tempfile.gettempdir()) / "gp_control_pendubot"
    folder.mkdir(parents=True, exist_ok=True)
    urdf = folder / f"{p['name']}-{digest}.urdf"
    if not urdf.is_file():
        tmp = urdf.with_suffix(f".tmp-{os.getpid()}")           # unique per process (parallel sweep workers)
        tmp.write_text(text)
        tmp.replace(urdf)                                     # atomic: parallel runs never see a partial file
    fr = p.get("friction", {})
    friction = {k: fr[k] for k in ("viscous", "coulomb", "static", "v_stribeck", "v_smooth") if k in fr}
    return from_description(urdf, name=p["name"], ee_frame="ee_link", armature=list(rotor_armature(p)),
                            friction=friction,
                            counts_per_rev=int(p["counts_per_rev"]), q_home=[0.0, 0.0],
                            extras={"params": p, "param_file": str(Path(path).resolve())})
