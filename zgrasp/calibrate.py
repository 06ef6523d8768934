"""``grasp calibrate FILE``: bring a hand-eye calibration into ``config/robot.toml``.

FILE is either a 4x4 matrix (text: 16 numbers, ``.npy``, or JSON/YAML nested lists) giving
T_flange_sensor, or the YAML of a hand-eye tool in the easy_handeye style (``eye_on_hand: true``,
``robot_effector_frame``, ``tracking_base_frame``, ``transformation: {x, y, z, qx, qy, qz, qw}``;
easy_handeye2's ``transform: {translation, rotation}`` too).

Frames: the parent must be the UR flange as ROS names it (``tool0``: the DH frame 6, z out of the
flange), the child the depth sensor's **optical** frame (x right, y down, z forward). A child in
the ROS body convention (``camera_link``, x forward, z up) is rotated into the optical frame with
``--body-frame``. The transform must be rigid (orthonormal rotation, unit quaternion) or nothing
is written. Only ``flange_to_sensor_xyz_m`` / ``flange_to_sensor_rpy_rad`` change; comments and
every other line of the file stay.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from zgrasp.common.geometry import make_transform, rigid_transform_error
from zgrasp.common.robot_model import ROBOT_TOML
from zgrasp.services.camera.frames import body_to_optical

FLANGE_FRAMES = ("tool0", "tool0_controller", "flange_dh")
_UNIT_QUATERNION_TOLERANCE = 1e-3


class CalibrationError(ValueError):
    """A calibration file that cannot be used, with one line saying why."""


def read_calibration(path: Path) -> tuple[np.ndarray, dict]:
    """(T_flange_sensor as given, the YAML's frame fields or {}) from a matrix or a hand-eye YAML."""
    if path.suffix == ".npy":
        return _matrix(np.load(path)), {}
    text = path.read_text()
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        data = None
    if isinstance(data, dict):
        return _from_handeye_yaml(data), data
    if isinstance(data, list):
        return _matrix(data), {}
    try:
        return _matrix([float(v) for v in re.split(r"[\s,;\[\]]+", text) if v]), {}
    except ValueError as e:
        raise CalibrationError(f"{path}: neither a hand-eye YAML nor 16 numbers ({e})") from None


def _matrix(values) -> np.ndarray:
    T = np.asarray(values, float)
    if T.size != 16:
        raise CalibrationError(f"a 4x4 matrix needs 16 numbers, got {T.size}")
    return T.reshape(4, 4)


def _from_handeye_yaml(data: dict) -> np.ndarray:
    t = data.get("transformation") or data.get("transform") or data.get("parameters", {}).get("transform")
    if not isinstance(t, dict):
        raise CalibrationError("hand-eye YAML has no 'transformation' (x y z qx qy qz qw) or 'transform' section")
    try:
        if "translation" in t:
            p, r = t["translation"], t["rotation"]
            xyz, q = [p["x"], p["y"], p["z"]], [r["x"], r["y"], r["z"], r["w"]]
        else:
            xyz, q = [t["x"], t["y"], t["z"]], [t["qx"], t["qy"], t["qz"], t["qw"]]
        xyz, q = np.asarray(xyz, float), np.asarray(q, float)
    except (KeyError, TypeError, ValueError) as e:
        raise CalibrationError(f"hand-eye YAML transform is missing or has a bad value: {e}") from None
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > _UNIT_QUATERNION_TOLERANCE:
        raise CalibrationError(f"quaternion norm is {norm:.6f}, not 1: not a rotation")
    return make_transform(Rotation.from_quat(q / norm).as_matrix(), xyz)


def check_frames(meta: dict, body_frame: bool) -> None:
    """Refuse calibrations of another set-up: eye-to-hand, another effector frame, a body frame."""
    if meta.get("eye_on_hand") is False:
        raise CalibrationError("this is an eye-to-hand calibration; zgrasp's camera is on the wrist (eye_on_hand)")
    effector = meta.get("robot_effector_frame")
    if effector and effector not in FLANGE_FRAMES:
        raise CalibrationError(f"effector frame {effector!r} is not the flange ({', '.join(FLANGE_FRAMES)})")
    sensor = meta.get("tracking_base_frame", "")
    if sensor and "optical" not in sensor and not body_frame:
        raise CalibrationError(f"sensor frame {sensor!r} is not an optical frame: pass --body-frame "
                               "if it is a ROS body frame (x forward, z up)")


def write_hand_eye(robot_toml: Path, T: np.ndarray) -> str:
    """Replace the two hand-eye lines of ``robot_toml``; returns the new lines."""
    xyz = [round(float(v), 9) for v in T[:3, 3]]
    rpy = [round(float(v), 12) for v in Rotation.from_matrix(T[:3, :3]).as_euler("xyz")]
    text = robot_toml.read_text()
    lines = {"flange_to_sensor_xyz_m": xyz, "flange_to_sensor_rpy_rad": rpy}
    for key, value in lines.items():
        text, n = re.subn(rf"(?m)^{key}\s*=.*$", f"{key} = {json.dumps(value)}", text)
        if n != 1:
            raise CalibrationError(f"{robot_toml} has {n} lines '{key} = ...', expected one")
    robot_toml.write_text(text)
    return "\n".join(f"{k} = {json.dumps(v)}" for k, v in lines.items())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="grasp calibrate", description=__doc__.split("\n\n")[0])
    p.add_argument("calibration", type=Path, help="4x4 matrix file or hand-eye YAML")
    p.add_argument("--robot-toml", type=Path, default=ROBOT_TOML, help="the robot description to update")
    p.add_argument("--body-frame", action="store_true", help="the sensor frame is a ROS body frame: rotate to optical")
    p.add_argument("--dry-run", action="store_true", help="check and print, write nothing")
    args = p.parse_args(argv)
    try:
        if not args.calibration.exists():
            raise CalibrationError(f"no calibration file at {args.calibration}")
        T, meta = read_calibration(args.calibration)
        check_frames(meta, args.body_frame)
        error = rigid_transform_error(T)
        if error:
            raise CalibrationError(f"not a rigid transform: {error}")
        if args.body_frame:
            T = body_to_optical(T)
        if args.dry_run:
            print(f"T_flange_sensor =\n{np.array2string(T, precision=6)}")
            return 0
        print(f"grasp calibrate: {args.robot_toml}:\n{write_hand_eye(args.robot_toml, T)}")
        return 0
    except (CalibrationError, OSError) as e:
        print(f"grasp calibrate: {e}", file=sys.stderr)
        return 1
