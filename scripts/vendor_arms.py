"""Run ``gpc sim --robot FILE --seconds 10`` on every serial fixed-base arm of example-robot-data 6.0.0.

Each arm is loaded as the vendor ships it (no edits): the run either tracks (RMS ‖q_d − q‖ ≤ 0.1 rad over the
run, at the default ±20 % model error and the file's friction), does not, or is refused / ends as diverged with
one line; the table says which, with that line. Needs the registry package ``example-robot-data==6.0.0``
(``pip install example-robot-data==6.0.0``; its URDFs are found under the installed share folder, or pass
``--root``). The runs are sequential (one process at a time) and write under ``--out``.

The arms: the UR family (ur3, ur3_robot, ur3_joint_limited_robot, ur3_gripper, ur5_robot,
ur5_joint_limited_robot, ur5_gripper, ur10_robot, ur10_joint_limited_robot), panda, panda_collision, xarm7, z1,
so100, so101, kinova, talos_left_arm, and the other fixed-base serial chains there: finger_edu (a 3-DoF finger),
TwoDofs (asr_twodof), double_pendulum, double_pendulum_continuous, double_pendulum_simple. Left out: floating
bases (quadrupeds, humanoids, flying arms, b1-z1, anymal-kinova), multi-branch trees (allegro hands, baxter,
pr2, tiago*, centauro, romeo, icub, talos full bodies).

Usage::

    python scripts/vendor_arms.py [--seconds 10] [--out /tmp/vendor_arms] [--root DIR] [--only NAME ...]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

ARMS = {
    "ur3": "ur_description/urdf/ur3.urdf",
    "ur3_robot": "ur_description/urdf/ur3_robot.urdf",
    "ur3_joint_limited_robot": "ur_description/urdf/ur3_joint_limited_robot.urdf",
    "ur3_gripper": "ur_description/urdf/ur3_gripper.urdf",
    "ur5_robot": "ur_description/urdf/ur5_robot.urdf",
    "ur5_joint_limited_robot": "ur_description/urdf/ur5_joint_limited_robot.urdf",
    "ur5_gripper": "ur_description/urdf/ur5_gripper.urdf",
    "ur10_robot": "ur_description/urdf/ur10_robot.urdf",
    "ur10_joint_limited_robot": "ur_description/urdf/ur10_joint_limited_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "panda_collision": "panda_description/urdf/panda_collision.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "talos_left_arm": "talos_data/robots/talos_left_arm.urdf",
    "finger_edu": "finger_edu_description/robots/finger_edu.urdf",
    "TwoDofs": "asr_twodof_description/urdf/TwoDofs.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "double_pendulum_continuous": "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
    "double_pendulum_simple": "double_pendulum_description/urdf/double_pendulum_simple.urdf",
}
GOAL = 0.1   # rad, RMS ‖q_d − q‖


def default_root() -> Path:
    return Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"


def run_one(name: str, urdf: Path, seconds: float, out: Path, extra: list[str]) -> dict:
    cmd = [sys.executable, "-m", "gp_control", "sim", "--robot", str(urdf), "--seconds", f"{seconds:g}",
           "--no-progress", "--out", str(out / name), *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    row = {"robot": name, "n": "", "rms": None, "exit": proc.returncode, "wall_s": time.perf_counter() - t0}
    errors = [line for line in proc.stderr.splitlines() if line.startswith("gpc: error:")]
    notices = [line for line in proc.stderr.splitlines() if "gripper joint" in line]
    if proc.returncode == 0:
        m = json.loads((out / name / "metrics.json").read_text())
        row.update(n=m["n_joints"], rms=m["rms_error_norm"], complete=m.get("complete"), omega=m.get("omega"),
                   friction_feedforward_for=m.get("friction_feedforward_for", []))
        row["verdict"] = "tracks" if m["rms_error_norm"] <= GOAL else "does NOT track"
        extras = (["gripper locked"] if notices else []) + (
            [f"ω {row['omega']:.3g} rad/s"] if row["omega"] is not None else []) + (
            ["friction feedforward: " + ", ".join(row["friction_feedforward_for"])]
            if row["friction_feedforward_for"] else [])
        if extras:
            row["verdict"] += " (" + "; ".join(extras) + ")"
    else:
        row["verdict"] = (errors[-1] if errors else proc.stderr.strip().splitlines()[-1])[len("gpc: error: "):]
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--out", type=Path, default=Path("/tmp/vendor_arms"))
    ap.add_argument("--root", type=Path, default=None, help="example-robot-data's robots folder")
    ap.add_argument("--only", nargs="*", default=None, help="run only these arms")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows to this file")
    ap.add_argument("extra", nargs="*", help="more gpc sim options, after --")
    args = ap.parse_args(argv)
    root = args.root or default_root()
    if not root.is_dir():
        print(f"example-robot-data not found at {root}; pip install example-robot-data==6.0.0 or pass --root",
              file=sys.stderr)
        return 2
    rows = []
    for name, rel in ARMS.items():
        if args.only and name not in args.only:
            continue
        row = run_one(name, root / rel, args.seconds, args.out, args.extra)
        rows.append(row)
        rms = "" if row["rms"] is None else f"{row['rms']:.4g}"
        print(f"{name:28s} {row['n']!s:>2} {rms:>10}  {row['verdict']}  [{row['wall_s']:.0f} s]", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    print()
    print(f"| robot | n | RMS ‖e‖ [rad] over {args.seconds:g} s | verdict / refusal line |")
    print("|---|---|---|---|")
    for r in rows:
        rms = "" if r["rms"] is None else f"{r['rms']:.4g}"
        print(f"| {r['robot']} | {r['n']} | {rms} | {r['verdict']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
