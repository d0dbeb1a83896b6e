"""Tests of the armcal Python binding on the reference scenario (the paper's two robots).

Paths are relative to the repository root, found from this file.
"""

import json
import pathlib

import numpy as np
import pytest

import armcal

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "zhu2019_dual_reinovo.toml"

# An error within this many of its predicted standard deviations (a 3-vector's RSS σ) is
# consistent: a chi(3) variable exceeds 5 with probability about 3e-5.
K_SIGMA = 5.0


@pytest.fixture(scope="module")
def scenario():
    return armcal.load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def data(scenario):
    return scenario.simulate()


@pytest.fixture(scope="module")
def lm(scenario, data):
    return scenario.calibrate(data, solver="lm")


def rotation_angle_deg(a, b):
    """The angle of the rotation between the rotation parts of two 4×4 transforms."""
    r = a[:3, :3].T @ b[:3, :3]
    return np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))


def assert_rigid(t):
    assert t.shape == (4, 4)
    assert np.array_equal(t[3], [0.0, 0.0, 0.0, 1.0])
    r = t[:3, :3]
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-9)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-9)


def test_scenario_properties(scenario):
    assert scenario.name == "zhu2019_dual_reinovo"
    assert scenario.robots == ["active", "passive"]
    assert scenario.dof == {"active": 6, "passive": 6}
    assert scenario.unknowns == {"active.base": "passive.base", "camera": "active.flange"}
    assert scenario.length_unit == "mm"
    assert scenario.solvers == ["zhu2019"]
    assert scenario.seed == 2019
    assert scenario.columns[0] == "constraint"
    for t in scenario.nominal.values():
        assert_rigid(t)


def test_simulate(scenario, data):
    # [simulation]: 7 lines × 4 points, validation 2 × 7.
    assert len(data) == 28
    assert data.seed == 2019
    assert set(data.joints) == {"active", "passive"}
    for q in data.joints.values():
        assert q.shape == (28, 6) and q.dtype == np.float64
        assert np.all(np.isfinite(q))
    assert sorted(set(data.line.tolist())) == list(range(1, 8))
    assert data.validation is not None and len(data.validation) == 14
    assert set(data.truth) == {"active.base", "camera"}
    # Deterministic: the same seed draws the same data, another seed other data.
    again = scenario.simulate()
    assert np.array_equal(again.joints["active"], data.joints["active"])
    other = scenario.simulate(seed=7)
    assert other.seed == 7
    assert not np.array_equal(other.joints["passive"], data.joints["passive"])


def test_calibrate_lm_close_to_truth(scenario, data, lm):
    assert lm.solver == "lm"
    assert lm.status == "converged" and lm.converged
    assert set(lm.transforms) == {"active.base", "camera"}
    assert lm.parents == {"active.base": "passive.base", "camera": "active.flange"}
    for t in lm.transforms.values():
        assert_rigid(t)
    truth = data.truth
    sigma = lm.sigma

    # The base-base transform is fully observable: its whole error against σ.
    est, true = lm.transforms["active.base"], truth["active.base"]
    s_rot = np.linalg.norm(sigma["active.base"]["rot_deg"])
    s_pos = np.linalg.norm(sigma["active.base"]["pos_mm"])
    assert 0 < s_rot < 0.01 and 0 < s_pos < 0.1  # the bound's scale (README's study)
    rot_err = rotation_angle_deg(est, true)
    pos_err = np.linalg.norm(est[:3, 3] - true[:3, 3])  # mm: the scenario's unit
    assert rot_err < K_SIGMA * s_rot
    assert pos_err < K_SIGMA * s_pos
    # The library's truth errors say the same.
    errors = lm.truth_errors
    assert errors["active.base"]["rot_deg"] == pytest.approx(rot_err, rel=1e-6, abs=1e-9)
    assert errors["active.base"]["pos_mm"] == pytest.approx(pos_err, rel=1e-9)

    # The camera: its roll and its depth along the optical axis are unobservable (NaN σ,
    # listed); its axis direction and its position across the axis are determined.
    cam = sigma["camera"]
    assert np.isnan(cam["rot_deg"][2]) and np.isnan(cam["pos_mm"][2])
    unobservable = {u["parameter"] for u in lm.unobservable}
    assert {"camera.rot_z", "camera.pos_z"} <= unobservable
    est, true = lm.transforms["camera"], truth["camera"]
    axis_err = np.degrees(np.arccos(np.clip(est[:3, 2] @ true[:3, 2], -1.0, 1.0)))
    d = est[:3, 3] - true[:3, 3]
    z = true[:3, 2]
    perp_err = np.linalg.norm(d - (d @ z) * z)
    assert axis_err < K_SIGMA * np.linalg.norm(cam["rot_deg"][:2])
    assert perp_err < K_SIGMA * np.linalg.norm(cam["pos_mm"][:2])
    assert errors["camera"]["axis_deg"] == pytest.approx(axis_err, rel=1e-5, abs=1e-9)

    assert lm.residual_rms is not None and lm.residual_rms > 0
    assert lm.mismatch["after_mean"] < lm.mismatch["before_mean"]


def test_default_solver_and_json(scenario, data):
    result = scenario.calibrate(data)
    assert result.solver == "zhu2019"
    # The README's seed-2019 run: a suboptimal estimate, inconsistent with the noise.
    assert result.status == "inconsistent" and not result.converged
    assert result.verdict["kind"] == "suboptimal"
    assert result.verdict["summary"].startswith("suboptimal estimate")
    assert result.sigma == {}  # zhu2019 computes no covariance
    report = json.loads(result.to_json())
    assert report["solver"] == "zhu2019"
    assert report["units"] == {"length": "mm"}
    for name, t in result.transforms.items():
        assert_rigid(t)
        assert np.array_equal(np.array(report["transforms"][name]["matrix"]), t)
    assert "elapsed_secs" in report and "elapsed_secs" not in json.loads(
        result.to_json(timings=False)
    )
    assert report["verdict"] == result.verdict
    assert report["unobservable"] == result.unobservable


def test_from_arrays_gives_the_same_result(scenario, data, lm):
    arrays = armcal.Data.from_arrays(
        scenario,
        joints={"active": data.joints["active"], "passive": data.joints["passive"]},
        line=data.line,
        block=data.block,
        validation=data.validation,
    )
    assert len(arrays) == len(data)
    assert np.array_equal(arrays.joints["active"], data.joints["active"])
    again = scenario.calibrate(arrays, solver="lm")
    for name, t in lm.transforms.items():
        assert np.array_equal(again.transforms[name], t)
    assert again.status == lm.status
    assert again.residual_rms == lm.residual_rms
    assert again.mismatch == lm.mismatch


def test_csv_round_trip(scenario, data, lm, tmp_path):
    path = tmp_path / "measurements.csv"
    data.to_csv(path)
    logged = armcal.Data.from_csv(scenario, path)
    assert logged.source == path
    assert logged.truth is None
    assert np.array_equal(logged.joints["passive"], data.joints["passive"])
    result = scenario.calibrate(path, solver="lm")
    for name, t in lm.transforms.items():
        assert np.array_equal(result.transforms[name], t)


def test_from_arrays_errors_name_row_and_column(scenario, data):
    joints = {k: v.copy() for k, v in data.joints.items()}
    joints["active"][3, 1] = 4.0  # radians: beyond the ±170° limits
    with pytest.raises(armcal.DataError) as e:
        armcal.Data.from_arrays(scenario, joints=joints, line=data.line)
    message = str(e.value)
    assert "arrays, row 3: column `active.q2`" in message
    assert "outside the joint's limits" in message
    with pytest.raises(ValueError, match=r"shape \(28, 6\)"):
        armcal.Data.from_arrays(
            scenario, joints={"active": joints["active"][:, :5]}, line=data.line
        )
    with pytest.raises(ValueError, match="integers"):
        armcal.Data.from_arrays(scenario, joints=joints, line=data.line + 0.5)


def test_bad_scenario_path_and_key(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(armcal.ScenarioError) as e:
        armcal.load_scenario(missing)
    assert str(missing) in str(e.value)
    assert "cannot read the scenario file" in str(e.value)
    assert isinstance(e.value, armcal.ArmcalError)

    text = SCENARIO.read_text()
    bad = text.replace("sigma = 0.0165", 'sigma = "small"')
    line = bad.splitlines().index('sigma = "small"') + 1
    path = tmp_path / "bad.toml"
    path.write_text(bad)
    with pytest.raises(armcal.ScenarioError) as e:
        armcal.load_scenario(path)
    message = str(e.value)
    assert message.startswith(f"{path}:{line}:")
    assert "sigma" in message


def test_unknown_solver(scenario, data):
    with pytest.raises(armcal.CalibrationError, match="solver `nope`"):
        scenario.calibrate(data, solver="nope")


def test_run(scenario):
    run = scenario.run()
    assert [r.solver for r in run.results] == ["zhu2019"]
    report = json.loads(run.to_json(timings=False))
    assert report["simulation"]["seed"] == 2019
    assert report["simulation"]["rows"] == 28
    assert set(report["truth_errors"]) >= {"active.base"}
    assert run.results[0].truth_errors == report["truth_errors"]
    # Deterministic: the same run gives the same JSON byte for byte.
    assert scenario.run().to_json(timings=False) == run.to_json(timings=False)


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def transform(r, t):
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = t
    return out


def exact_pairs(n=12, seed=3):
    """Exact eye-in-hand pose pairs: T_base_target = A_i · X · B_i (mm)."""
    rng = np.random.default_rng(seed)
    x = transform(rotation([0.3, -0.5, 0.8], 0.7), [40.0, -25.0, 80.0])
    y = transform(rotation([-0.2, 0.9, 0.1], 1.1), [900.0, 150.0, -60.0])
    robot, camera = [], []
    for _ in range(n):
        a = transform(rotation(rng.normal(size=3), rng.uniform(0.3, 2.5)), rng.uniform(-500, 500, 3))
        robot.append(a)
        camera.append(np.linalg.inv(x) @ np.linalg.inv(a) @ y)
    return np.array(robot), np.array(camera), x, y


@pytest.mark.parametrize("method", ["park", "tsai", "daniilidis", "lm"])
def test_handeye_axxb_recovers_x(method):
    robot, camera, x, _ = exact_pairs()
    result = armcal.handeye(robot, camera, problem="axxb", method=method)
    assert result.method == method
    assert result.parents == {"camera": "gripper"}
    est = result.transforms["camera"]
    assert_rigid(est)
    assert np.abs(est - x).max() < 1e-6
    assert result.status == "converged" and result.verdict["kind"] == "trustworthy"


@pytest.mark.parametrize("method", ["shah", "li", "lm"])
def test_handeye_axyb_recovers_x_and_y(method):
    robot, camera, x, y = exact_pairs()
    result = armcal.handeye(robot, camera, problem="axyb", method=method)
    assert np.abs(result.transforms["camera"] - x).max() < 1e-6
    assert np.abs(result.transforms["target"] - y).max() < 1e-6
    assert result.parents == {"camera": "gripper", "target": "base"}


def test_handeye_metres_and_errors():
    robot, camera, x, _ = exact_pairs()
    m = robot.copy(), camera.copy()
    for a in m:
        a[:, :3, 3] /= 1e3
    result = armcal.handeye(*m, unit="m")
    assert np.abs(result.transforms["camera"][:3, 3] - x[:3, 3] / 1e3).max() < 1e-9
    with pytest.raises(armcal.HandEyeError, match="robot poses but"):
        armcal.handeye(robot, camera[:-1])
    bent = robot.copy()
    bent[2, 0, 0] += 0.1
    with pytest.raises(armcal.DataError, match=r"robot\[2\]"):
        armcal.handeye(bent, camera)
    with pytest.raises(ValueError, match="problem"):
        armcal.handeye(robot, camera, problem="axzb")


def test_study_summary():
    summary = armcal.study(
        SCENARIO, trials=3, noise=[1.0, 2.0], solvers=["zhu2019", "lm"], seed=5, threads=2
    )
    assert [level["noise"] for level in summary["levels"]] == [1.0, 2.0]
    for level in summary["levels"]:
        assert set(level["solvers"]) == {"zhu2019", "lm"}
        for solver in level["solvers"].values():
            assert sum(solver["status"].values()) == 3
    # The summary does not depend on the thread count.
    again = armcal.study(
        SCENARIO, trials=3, noise=[1.0, 2.0], solvers=["zhu2019", "lm"], seed=5, threads=1
    )
    assert again == summary


def test_several_blocks_from_arrays():
    # Three arms, an optical axis, a laser line and an AXB = YCZ block: each row's block, the
    # joints of robots off its paths empty (NaN), the blocks' measurement columns.
    mixed = armcal.load_scenario(ROOT / "scenarios" / "three_arm_mixed.toml")
    assert len(mixed.blocks) == 3
    data = mixed.simulate()
    assert set(data.block) == set(mixed.blocks)
    assert set(data.measurements) == set(mixed.measurement_columns)
    assert np.isnan(data.joints["r2"]).any()
    arrays = armcal.Data.from_arrays(
        mixed,
        joints=data.joints,
        line=data.line,
        block=data.block,
        measurements=data.measurements,
        validation=data.validation,
    )
    a = mixed.calibrate(data, solver="lm")
    b = mixed.calibrate(arrays, solver="lm")
    for name, t in a.transforms.items():
        assert_rigid(t)
        assert np.array_equal(b.transforms[name], t)
    with pytest.raises(ValueError, match="several blocks"):
        armcal.Data.from_arrays(mixed, joints=data.joints, line=data.line)


def quaternion_matrix(w, x, y, z):
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_eye_to_hand_poses_logged_the_other_way_round(tmp_path):
    # A fixed camera and a board on a UR5's flange; the user's tool logs the camera's pose in
    # the board's frame: inverted here in numpy, declared with `measured`, the same answer.
    path = ROOT / "scenarios" / "axyb_eye_to_hand_ur5.toml"
    cell = armcal.load_scenario(path)
    data = cell.simulate()
    m = data.measurements
    inverted = {k: np.array(v, dtype=float) for k, v in m.items()}
    for i in range(len(m["camera.x"])):
        r = quaternion_matrix(m["camera.qw"][i], m["camera.qx"][i], m["camera.qy"][i], m["camera.qz"][i])
        p = np.array([m["camera.x"][i], m["camera.y"][i], m["camera.z"][i]])
        inverted["camera.x"][i], inverted["camera.y"][i], inverted["camera.z"][i] = -r.T @ p
        inverted["camera.qx"][i], inverted["camera.qy"][i], inverted["camera.qz"][i] = (
            -m["camera.qx"][i],
            -m["camera.qy"][i],
            -m["camera.qz"][i],
        )
    text = path.read_text().replace(
        'urdf = "robots/ur5.urdf"', f'urdf = "{ROOT / "scenarios" / "robots" / "ur5.urdf"}"'
    )
    text = text.replace('measured = "camera_from_target"', 'measured = "target_from_camera"')
    copy = tmp_path / "inverted.toml"
    copy.write_text(text)
    turned = armcal.load_scenario(copy)
    arrays = armcal.Data.from_arrays(turned, joints=data.joints, line=data.line, measurements=inverted)
    a = cell.calibrate(data, solver="lm (kinematics free)")
    b = turned.calibrate(arrays, solver="lm (kinematics free)")
    assert a.status == b.status == "converged"
    for name in ("camera", "target"):
        assert a.transforms[name] == pytest.approx(b.transforms[name], abs=1e-8)
