"""``grasp calibrate``: a 4x4 or an easy_handeye YAML lands in robot.toml's hand-eye lines (read back
by the robot model), non-rigid or mismatched calibrations are refused with one line."""

import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from zgrasp.calibrate import main
from zgrasp.common.robot_model import ROBOT_TOML, load_robot_model

R = Rotation.from_euler("zyx", [0.3, -0.1, 0.05]).as_matrix()
XYZ = [0.061, -0.012, 0.034]


@pytest.fixture()
def robot_toml(tmp_path):
    path = tmp_path / "robot.toml"
    shutil.copy(ROBOT_TOML, path)
    return path


def test_a_4x4_text_matrix_becomes_the_hand_eye_transform(tmp_path, robot_toml):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, XYZ
    (tmp_path / "T.txt").write_text("\n".join(" ".join(f"{v:.12f}" for v in row) for row in T))
    before = robot_toml.read_text()
    assert main([str(tmp_path / "T.txt"), "--robot-toml", str(robot_toml)]) == 0
    model = load_robot_model(robot_toml)
    np.testing.assert_allclose(model.T_flange_sensor, T, atol=1e-9)
    changed = [a for a, b in zip(before.splitlines(), robot_toml.read_text().splitlines(), strict=True) if a != b]
    assert len(changed) == 2 and all(line.startswith("flange_to_sensor_") for line in changed)


def test_an_easy_handeye_yaml_is_imported(tmp_path, robot_toml):
    qx, qy, qz, qw = Rotation.from_matrix(R).as_quat()
    (tmp_path / "cal.yaml").write_text(
        "eye_on_hand: true\nrobot_base_frame: base_link\nrobot_effector_frame: tool0\n"
        "tracking_base_frame: camera_depth_optical_frame\ntracking_marker_frame: aruco\n"
        f"transformation: {{x: {XYZ[0]}, y: {XYZ[1]}, z: {XYZ[2]}, qx: {qx}, qy: {qy}, qz: {qz}, qw: {qw}}}\n")
    assert main([str(tmp_path / "cal.yaml"), "--robot-toml", str(robot_toml)]) == 0
    T = load_robot_model(robot_toml).T_flange_sensor
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-9)
    np.testing.assert_allclose(T[:3, 3], XYZ)


@pytest.mark.parametrize(("text", "message"), [
    ("1 0 0 0\n0 2 0 0\n0 0 1 0\n0 0 0 1", "not a rigid transform: pose rotation is not orthonormal"),
    ("1 0 0\n0 1 0", "a 4x4 matrix needs 16 numbers, got 6"),
    ("eye_on_hand: false\ntransformation: {x: 0, y: 0, z: 0, qx: 0, qy: 0, qz: 0, qw: 1}", "eye-to-hand"),
    ("robot_effector_frame: wrist_3_link\ntransformation: {x: 0, y: 0, z: 0, qx: 0, qy: 0, qz: 0, qw: 1}",
     "effector frame 'wrist_3_link' is not the flange"),
    ("tracking_base_frame: camera_link\ntransformation: {x: 0, y: 0, z: 0, qx: 0, qy: 0, qz: 0, qw: 1}",
     "not an optical frame: pass --body-frame"),
    ("transformation: {x: 0, y: 0, z: 0, qx: 0, qy: 0, qz: 0.5, qw: 0.5}", "quaternion norm is 0.707107"),
])
def test_bad_calibrations_are_refused_and_nothing_is_written(tmp_path, robot_toml, capsys, text, message):
    (tmp_path / "bad.yaml").write_text(text)
    before = robot_toml.read_text()
    assert main([str(tmp_path / "bad.yaml"), "--robot-toml", str(robot_toml)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert robot_toml.read_text() == before


def test_a_body_frame_calibration_is_rotated_into_the_optical_frame(tmp_path, robot_toml):
    (tmp_path / "body.yaml").write_text("tracking_base_frame: camera_link\n"
                                        "transformation: {x: 0.05, y: 0, z: 0.02, qx: 0, qy: 0, qz: 0, qw: 1}\n")
    assert main([str(tmp_path / "body.yaml"), "--robot-toml", str(robot_toml), "--body-frame"]) == 0
    T = load_robot_model(robot_toml).T_flange_sensor
    np.testing.assert_allclose(T[:3, :3] @ [0, 0, 1], [1, 0, 0], atol=1e-9)  # optical z looks along body x
