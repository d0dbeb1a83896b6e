#!/usr/bin/env python3
"""Writes abb_triples.csv, armcal's pose-triple CSV (docs/data-format.md), from the published
r1_tf.txt, c2b_tf.txt and r2_tf.txt (consecutive 4x4 matrices, metres) of this folder, in the
source's own assignment A = r1, B = c2b, C = r2 (see README.md): a.* = r1,
b.* = c2b, c.* = r2; positions in mm, rotations as Hamilton quaternions [w, x, y, z]
(the eigenvector method, so that no branch of the trace formula loses digits). numpy only.

    python3 tests/data/real/raghavvs-dualarm-abb/to_triples_csv.py
"""
import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def load(name):
    return np.loadtxt(os.path.join(HERE, name)).reshape(-1, 4, 4)


def quaternion(r):
    # Bar-Itzhack: the unit eigenvector of the largest eigenvalue of K is (x, y, z, w).
    k = np.array([
        [r[0, 0] - r[1, 1] - r[2, 2], r[1, 0] + r[0, 1], r[2, 0] + r[0, 2], r[2, 1] - r[1, 2]],
        [r[1, 0] + r[0, 1], r[1, 1] - r[0, 0] - r[2, 2], r[2, 1] + r[1, 2], r[0, 2] - r[2, 0]],
        [r[2, 0] + r[0, 2], r[2, 1] + r[1, 2], r[2, 2] - r[0, 0] - r[1, 1], r[1, 0] - r[0, 1]],
        [r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1], r[0, 0] + r[1, 1] + r[2, 2]],
    ]) / 3.0
    _, v = np.linalg.eigh(k)
    x, y, z, w = v[:, -1]
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def main():
    streams = [("a", load("r1_tf.txt")), ("b", load("c2b_tf.txt")),
               ("c", load("r2_tf.txt"))]
    n = len(streams[0][1])
    assert all(len(m) == n for _, m in streams)
    header = [f"{p}.{c}" for p, _ in streams for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    rows = [",".join(header)]
    for i in range(n):
        cells = []
        for _, m in streams:
            t = m[i][:3, 3] * 1e3
            cells += [f"{v:.9f}" for v in t] + [f"{v:.12f}" for v in quaternion(m[i][:3, :3])]
        rows.append(",".join(cells))
    with open(os.path.join(HERE, "abb_triples.csv"), "w") as f:
        f.write("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
