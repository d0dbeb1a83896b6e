"""Independent forward-kinematics reference for the vendored URDF robots.

Pinocchio (https://github.com/stack-of-tasks/pinocchio), a C++ rigid-body library with its own
URDF parser (urdfdom), computes base_from_tip for joint values spread within each joint's
limits. Run from the repository root in a virtual environment:

    pip install pin==4.1.0 example-robot-data==6.0.0
    python crates/urdf/tests/data/fk_reference.py > crates/urdf/tests/data/fk_reference.csv

Columns: robot, q1..q7 (rad; empty past the robot's joints), then base_from_tip row-major
(m11..m34, metres), printed with 17 significant digits.
"""

import sys

import numpy as np
import pinocchio as pin

ROBOTS = [
    ("ur5", "scenarios/robots/ur5.urdf", "base_link", "tool0"),
    ("panda", "scenarios/robots/panda.urdf", "panda_link0", "panda_hand_tcp"),
]
SAMPLES = 20


def main():
    rng = np.random.default_rng(2026)
    header = ["robot"] + [f"q{j}" for j in range(1, 8)]
    header += [f"m{r}{c}" for r in range(1, 4) for c in range(1, 5)]
    print(",".join(header))
    for name, path, base, tip in ROBOTS:
        model = pin.buildModelFromUrdf(path)
        data = model.createData()
        base_id, tip_id = model.getFrameId(base), model.getFrameId(tip)
        # Only the arm's revolute joints (the Panda's fingers are off the base-tip chain).
        arm = [j for j in range(1, model.njoints) if model.names[j].startswith(("panda_joint", "shoulder", "elbow", "wrist"))]
        for _ in range(SAMPLES):
            q = pin.neutral(model)
            values = []
            for j in arm:
                idx = model.joints[j].idx_q
                lo, hi = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
                lo, hi = max(lo, -np.pi), min(hi, np.pi)
                q[idx] = rng.uniform(lo, hi)
                values.append(q[idx])
            pin.framesForwardKinematics(model, data, q)
            m = (data.oMf[base_id].inverse() * data.oMf[tip_id]).homogeneous
            row = [name] + [repr(float(v)) for v in values] + [""] * (7 - len(values))
            row += ["%.17g" % m[r, c] for r in range(3) for c in range(4)]
            print(",".join(row))


if __name__ == "__main__":
    sys.exit(main())
