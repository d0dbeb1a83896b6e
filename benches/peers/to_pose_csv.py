#!/usr/bin/env python3
"""Converts a benches/peers/gen_axyb.py dataset to armcal's pose-pair CSV (docs/data-format.md).

    to_pose_csv.py DATA.json OUT.csv

robot.* = gripper2base (T_base_gripper), camera.* = target2cam (T_camera_target); positions in
millimetres (the dataset's unit), Hamilton quaternions [w, x, y, z] with w >= 0. Prints the
ground truth (cam2gripper = T_gripper_camera, target2base = T_base_target) as xyz (mm) and
quaternion, for the example's SOURCE file.
"""
import json
import math
import sys


def quaternion(r):
    """Rotation matrix -> unit quaternion [w, x, y, z] (Shepperd's method), w >= 0."""
    t = r[0][0] + r[1][1] + r[2][2]
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s]
    else:
        i = max(range(3), key=lambda k: r[k][k])
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i][i] - r[j][j] - r[k][k])
        q = [0.0] * 4
        q[0] = (r[k][j] - r[j][k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j][i] + r[i][j]) / s
        q[1 + k] = (r[k][i] + r[i][k]) / s
    if q[0] < 0:
        q = [-v for v in q]
    n = math.sqrt(sum(v * v for v in q))
    return [v / n for v in q]


def cells(m):
    return [m[0][3], m[1][3], m[2][3], *quaternion(m)]


def main():
    data, out = sys.argv[1], sys.argv[2]
    d = json.load(open(data))
    head = [f"{p}.{c}" for p in ("robot", "camera") for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    with open(out, "w") as f:
        f.write(",".join(head) + "\n")
        for a, b in zip(d["hand_eye"]["gripper2base"], d["hand_eye"]["target2cam"]):
            f.write(",".join(f"{v:.6f}" if k % 7 < 3 else f"{v:.9f}" for k, v in enumerate(cells(a) + cells(b))) + "\n")
    for name in ("cam2gripper", "target2base"):
        c = cells(d["ground_truth"][name])
        print(f"{name}: xyz = [{c[0]:.6f}, {c[1]:.6f}, {c[2]:.6f}] mm, quat_wxyz = [{c[3]:.9f}, {c[4]:.9f}, {c[5]:.9f}, {c[6]:.9f}]")


if __name__ == "__main__":
    main()
