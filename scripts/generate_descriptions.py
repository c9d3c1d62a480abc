"""Generate the shipped robot descriptions in robots/descriptions/ from the data sheets.

Run ``python scripts/generate_descriptions.py`` to regenerate. The URDF files are what both engines load
(MuJoCo as the plant, Pinocchio as the nominal model); the JSON sidecars hold what URDF cannot carry:
reflected rotor inertia (armature), the plant's friction law, encoder resolution, home posture and the
end-effector frame. Source of every number: ../shared/reference/robots.md; values marked "chosen" are
plausible choices where the data sheet is silent.

The sidecars' ``presets`` block (per-experiment start postures, motions and gains, read by the experiments; see
the "Your own robot" sections of the experiment pages) is experiment data, not a description: it is edited in the
sidecar itself, and regenerating a sidecar keeps the shipped file's block as it is (:func:`write_sidecar`).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "robots" / "descriptions"
#: Where the shipped sidecars are read for their ``presets`` block (fixed: ``OUT`` may point elsewhere).
SHIPPED = Path(__file__).resolve().parents[1] / "robots" / "descriptions"


def write_sidecar(name: str, side: dict) -> None:
    """Write ``OUT/<name>.json``, keeping the ``presets`` block of the shipped sidecar of that name (if any)."""
    shipped = SHIPPED / f"{name}.json"
    if shipped.is_file():
        presets = json.loads(shipped.read_text()).get("presets")
        if presets is not None:
            side = {**side, "presets": presets}
    (OUT / f"{name}.json").write_text(json.dumps(side, indent=2) + "\n")


def _fmt(v) -> str:
    return " ".join(f"{float(x):.12g}" for x in v)


def _rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    # URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)
    pitch = math.asin(-max(-1.0, min(1.0, R[2, 0])))
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock
        roll = math.atan2(-R[1, 2], R[1, 1])
        yaw = 0.0
    return roll, pitch, yaw


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


class Urdf:
    def __init__(self, name: str):
        self.lines = [f'<?xml version="1.0"?>', f'<robot name="{name}">']

    def comment(self, text: str):
        self.lines.append(f"  <!-- {text} -->")

    def link(self, name, mass=None, com=(0, 0, 0), inertia=None):
        if mass is None:
            self.lines.append(f'  <link name="{name}"/>')
            return
        I = np.asarray(inertia, dtype=float)
        self.lines += [
            f'  <link name="{name}">',
            "    <inertial>",
            f'      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>',
            f'      <mass value="{mass:.12g}"/>',
            f'      <inertia ixx="{I[0,0]:.12g}" ixy="{I[0,1]:.12g}" ixz="{I[0,2]:.12g}" '
            f'iyy="{I[1,1]:.12g}" iyz="{I[1,2]:.12g}" izz="{I[2,2]:.12g}"/>',
            "    </inertial>",
            "  </link>",
        ]

    def joint(self, name, parent, child, xyz, rpy, axis=(0, 0, 1), lower=None, upper=None,
              effort=None, velocity=None, fixed=False):
        kind = "fixed" if fixed else "revolute"
        self.lines += [
            f'  <joint name="{name}" type="{kind}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>',
            f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>',
        ]
        if not fixed:
            self.lines += [
                f'    <axis xyz="{_fmt(axis)}"/>',
                f'    <limit lower="{lower:.12g}" upper="{upper:.12g}" effort="{effort:.12g}" velocity="{velocity:.12g}"/>',
            ]
        self.lines.append("  </joint>")

    def write(self, path: Path):
        self.lines.append("</robot>")
        path.write_text("\n".join(self.lines) + "\n")


def iiwa7():
    u = Urdf("iiwa7")
    u.comment("KUKA LBR iiwa 7 R800: kinematics and CAD inertials of the widely used open description "
              "(shared/reference/robots.md). Inertia about the link COM, in the link frame.")
    joints = [  # xyz, rpy, limit deg
        ((0, 0, 0.15), (0, 0, 0), 170),
        ((0, 0, 0.19), (math.pi / 2, 0, math.pi), 120),
        ((0, 0.21, 0), (math.pi / 2, 0, math.pi), 170),
        ((0, 0, 0.19), (math.pi / 2, 0, 0), 120),
        ((0, 0.21, 0), (-math.pi / 2, math.pi, 0), 170),
        ((0, 0.0607, 0.19), (math.pi / 2, 0, 0), 120),
        ((0, 0.081, 0.0607), (-math.pi / 2, math.pi, 0), 175),
    ]
    links = [
        (5.0, (-0.1, 0, 0.07), (0.05, 0.06, 0.03)),
        (4.0, (0, -0.03, 0.12), (0.1, 0.09, 0.02)),
        (4.0, (0.0003, 0.059, 0.042), (0.05, 0.018, 0.044)),
        (3.0, (0, 0.03, 0.13), (0.08, 0.075, 0.01)),
        (2.7, (0, 0.067, 0.034), (0.03, 0.01, 0.029)),
        (1.7, (0.0001, 0.021, 0.076), (0.02, 0.018, 0.005)),
        (1.8, (0, 0.0006, 0.0004), (0.005, 0.0036, 0.0047)),
        (0.3, (0, 0, 0.02), (0.001, 0.001, 0.001)),
    ]
    tau = (176, 176, 110, 110, 110, 40, 40)
    vel = (98, 98, 100, 130, 140, 180, 180)
    for i, (m, c, d) in enumerate(links):
        u.link(f"link_{i}", m, c, np.diag(d))
        if i > 0:
            xyz, rpy, lim = joints[i - 1]
            u.joint(f"joint_{i}", f"link_{i-1}", f"link_{i}", xyz, rpy, lower=-math.radians(lim),
                    upper=math.radians(lim), effort=tau[i - 1], velocity=math.radians(vel[i - 1]))
    u.link("ee_link")
    u.joint("flange", "link_7", "ee_link", (0, 0, 0.045), (0, 0, 0), fixed=True)
    u.write(OUT / "iiwa7.urdf")
    side = {
        "name": "iiwa7",
        "urdf": "iiwa7.urdf",
        "ee_frame": "ee_link",
        "q_home": [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0],
        "armature": [0.4, 0.4, 0.3, 0.3, 0.2, 0.1, 0.1],
        "friction": {
            "viscous": [0.5] * 7,
            "coulomb": [1.5, 1.5, 1.0, 1.0, 0.8, 0.5, 0.5],
            "static": [2.0, 2.0, 1.3, 1.3, 1.0, 0.65, 0.65],
            "v_stribeck": [0.05] * 7,
            "v_smooth": [0.01] * 7,
        },
        "counts_per_rev": 2 ** 18,
        "elastic": {"stiffness": [15000.0, 15000.0, 10000.0, 10000.0, 5000.0, 5000.0, 5000.0]},
        "notes": {
            "armature": "chosen: reflected rotor inertia of a 160:1 harmonic drive, about 1.5e-5 kg m^2 rotor x 160^2 "
                        "on the base joints, less on the wrist; the nominal model knows it (it is a data-sheet value) "
                        "and gets it perturbed like every other parameter",
            "friction": "chosen within the data sheet's 0.5-2 N m Coulomb and 0.5 N m s/rad viscous; static = 1.3 x Coulomb",
            "q_home": "chosen: a bent posture away from singularities and limits",
            "counts_per_rev": "chosen: joint-side absolute encoder of 18 bits",
            "elastic": "joint stiffness of the harmonic drive + torque sensor in series (robots.ElasticPlant): order "
                       "1e4 N m/rad on the base joints, a few 1e3 on the wrist, the range reported for the DLR/KUKA "
                       "lightweight robots (Albu-Schaeffer, Ott, Hirzinger, IJRR 26(1), 2007); KUKA publishes no "
                       "per-joint values; the motor inertia is the armature above",
        },
    }
    write_sidecar("iiwa7", side)


def pendubot():
    # Parameter set "design C.1" of the public underactuated-robotics benchmark.
    m1, m2, l1, l2, r1, r2, I1, I2 = 0.5235, 0.6256, 0.2, 0.3, 0.2, 0.2557, 0.03189, 0.05087
    u = Urdf("pendubot")
    u.comment("Pendubot (benchmark design C.1). Plane x-z, gravity -z, both joints rotate about +y. "
              "Angles from the DOWNWARD vertical: q = (0, 0) hangs down (down-down); q2 is RELATIVE to link 1. "
              "up-up = (pi, 0), down-up = (0, pi). Joint 2 is passive (effort 0).")
    u.comment(f"Inertias about the joint axes I1={I1}, I2={I2} converted to the COM (I - m r^2); "
              "the in-plane moments are chosen as a slender rod along the link (Ixx = Izz... see generator).")
    u.link("base_link", 1.0, (0, 0, 0), np.diag((1e-3, 1e-3, 1e-3)))
    for i, (m, l, r, Ij, parent, xyz) in enumerate(
            [(m1, l1, r1, I1, "base_link", (0, 0, 0)), (m2, l2, r2, I2, "link_1", (0, 0, -l1))], start=1):
        Iyy = Ij - m * r * r  # about the joint axis (y) at the COM
        Ixx = Iyy  # slender rod along z: the two transverse moments are equal
        Izz = 1e-4  # chosen: small moment about the rod's own axis (triangle inequalities hold)
        u.link(f"link_{i}", m, (0, 0, -r), np.diag((Ixx, Iyy, Izz)))
        u.joint(f"joint_{i}", parent, f"link_{i}", xyz, (0, 0, 0), axis=(0, 1, 0), lower=-2 * math.pi,
                upper=2 * math.pi, effort=6.0 if i == 1 else 0.0, velocity=30.0)
    u.link("ee_link")
    u.joint("tip", "link_2", "ee_link", (0, 0, -l2), (0, 0, 0), fixed=True)
    u.write(OUT / "pendubot.urdf")
    side = {
        "name": "pendubot",
        "urdf": "pendubot.urdf",
        "ee_frame": "ee_link",
        "q_home": [0.0, 0.0],
        "armature": [0.0, 0.0],
        "friction": {
            "viscous": [0.035, 0.035],
            "coulomb": [0.06, 0.06],
            "static": [0.08, 0.08],
            "v_stribeck": [0.1, 0.1],
            "v_smooth": [0.01, 0.01],
        },
        "counts_per_rev": 2 ** 14,
        "notes": {
            "friction": "within the identified b = 0.02-0.05 N m s/rad and cf = 0.03-0.09 N m of the data sheet",
            "limits": "chosen: +-2 pi position range, 30 rad/s velocity (the data sheet gives none)",
            "armature": "chosen 0: direct drive; the motor rotor is lumped in I1",
            "counts_per_rev": "chosen: 14-bit optical encoders",
        },
    }
    write_sidecar("pendubot", side)


def wam4():
    # Standard DH (alpha, a, d) and the manufacturer's inertials in DH link frames.
    dh = [(-math.pi / 2, 0, 0), (math.pi / 2, 0, 0), (-math.pi / 2, 0.045, 0.55), (math.pi / 2, -0.045, 0)]
    tool = (0.0, 0.0, 0.36)
    mass = [10.7677, 3.8749, 1.8023, 1.0651]
    com = [(-0.00443, 0.12189, -0.00066), (-0.00237, 0.03106, 0.01542), (-0.03826, 0.20751, 0.00003),
           (0.01095, -0.00003, 0.14054)]
    inert = [  # Ixx Ixy Ixz Iyy Iyz Izz, x 1e-6
        (134880.33, -2130.41, -124.85, 113283.69, 685.55, 90463.30),
        (21409.58, 271.72, 24.61, 13778.75, -1819.20, 15589.06),
        (59110.77, -2496.12, 7.38, 3245.50, -17.67, 59270.43),
        (18485.77, 2.19, -1608.68, 18916.58, 5.15, 1975.17),
    ]
    lower, upper = (-2.6, -2.0, -2.8, -0.9), (2.6, 2.0, 2.8, 3.2)
    effort = (25, 20, 15, 15)
    u = Urdf("wam4")
    u.comment("Barrett WAM 4-DoF, manufacturer's inertial specification (2008), standard DH. URDF link i is DH frame "
              "i-1 rotated by theta_i, so joint i+1's origin is Tz(d_i) Tx(a_i) Rx(alpha_i) and the inertials given "
              "in DH frame i are mapped through that transform.")
    u.link("base_link", 10.0, (0, 0, 0), np.diag((0.1, 0.1, 0.1)))  # chosen: fixed, dynamically irrelevant
    for i in range(4):
        alpha, a, d = dh[i]
        R = _rx(alpha)
        p = np.array([a, 0.0, d])
        c = R @ np.array(com[i]) + p
        ixx, ixy, ixz, iyy, iyz, izz = (x * 1e-6 for x in inert[i])
        I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        u.link(f"link_{i+1}", mass[i], c, R @ I @ R.T)
        if i == 0:
            xyz, rpy = (0, 0, 0), (0, 0, 0)
        else:
            pa, pa_a, pa_d = dh[i - 1]
            xyz, rpy = (pa_a, 0, pa_d), (pa, 0, 0)
        u.joint(f"joint_{i+1}", "base_link" if i == 0 else f"link_{i}", f"link_{i+1}", xyz, rpy,
                lower=lower[i], upper=upper[i], effort=effort[i], velocity=4.0)
    alpha, a, d = dh[3]
    # tool plate: Tz(d4) Tx(a4) Rx(alpha4) then the tool's Tz(0.36)
    R = _rx(alpha)
    p = np.array([a, 0.0, d]) + R @ np.array(tool)
    u.link("ee_link")
    u.joint("tool_plate", "link_4", "ee_link", p, _rpy_from_matrix(R), fixed=True)
    u.write(OUT / "wam4.urdf")
    side = {
        "name": "wam4",
        "urdf": "wam4.urdf",
        "ee_frame": "ee_link",
        "q_home": [0.0, -1.96, 0.0, 3.15],
        "q_center": [0.0, 0.0, 0.0, 1.15],
        "armature": [0.2, 0.2, 0.05, 0.05],
        "friction": {
            "viscous": [1.0, 1.0, 0.5, 0.5],
            "coulomb": [1.2, 1.2, 0.6, 0.6],
            "static": [1.6, 1.6, 0.8, 0.8],
            "v_stribeck": [0.05] * 4,
            "v_smooth": [0.01] * 4,
        },
        "counts_per_rev": 2 ** 18,
        "notes": {
            "armature": "chosen: reflected rotor inertia of the cable reductions (~1e-4 kg m^2 rotors, ratios 20-40)",
            "friction": "chosen: cable drives have low, mostly viscous friction",
            "velocity": "chosen: 4 rad/s on every joint (the data sheet gives none)",
            "q_center": "centre of the thesis' exploration trajectories",
        },
    }
    write_sidecar("wam4", side)


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    iiwa7()
    pendubot()
    wam4()
    print("wrote", sorted(p.name for p in OUT.iterdir()))
