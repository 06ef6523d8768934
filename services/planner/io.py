"""Reading and validating planner input: clouds (.npz, .ply, .pcd) and sensor poses (JSON).

Every problem becomes a :class:`CloudError` whose message is one line a person can act on; the CLI
prints it and exits 2. Units are metres: clouds that look like millimetres are refused.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from zgrasp.common.geometry import rigid_transform_error
from zgrasp.common.limits import MAX_PAYLOAD_BYTES
from zgrasp.services.planner.arrays import finite_rows, median

# Kinect/Xtion-class sensors measure below ~10 m: a larger median depth means the cloud is in mm.
MAX_PLAUSIBLE_DEPTH_M = 20.0
# A wrist camera is within metres of the robot base: a larger translation means the pose is in mm.
MAX_PLAUSIBLE_TRANSLATION_M = 50.0
CLOUD_SUFFIXES = (".npz", ".ply", ".pcd")


# The unit and frame checks look at an evenly strided sample of about this many points: a received
# cloud is cold in the cache, and touching every point costs more than the checks need.
VALIDATION_SAMPLE_POINTS = 1024
# A cloud file may hold what one message may carry: size checks run on headers, before any allocation.
MAX_CLOUD_BYTES = MAX_PAYLOAD_BYTES
MAX_HEADER_LINES = 64
MIN_ASCII_POINT_BYTES = 6  # "0 0 0\n": the shortest text line a point can take
PLY_TYPE_BYTES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
                  "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


class CloudError(ValueError):
    """Input the planner cannot use; ``str(error)`` is one line saying why."""


@dataclass(frozen=True)
class CloudInput:
    """A validated cloud: ``points`` float32 (H, W, 3) or (N, 3) in the sensor frame (m) and its pose."""

    points: np.ndarray
    T_world_sensor: np.ndarray
    source: str


def validate_points(points: object, source: str = "cloud") -> np.ndarray:
    """``points`` as float32 (H, W, 3) or (N, 3) metres with at least one finite point in front."""
    array = np.asarray(points)
    if array.dtype.kind != "f":
        raise CloudError(f"{source}: points dtype is {array.dtype}, expected float32 metres")
    if not ((array.ndim == 2 and array.shape[1] == 3) or (array.ndim == 3 and array.shape[2] == 3)):
        raise CloudError(f"{source}: points shape is {array.shape}, expected (H, W, 3) or (N, 3)")
    if array.size == 0:
        raise CloudError(f"{source}: the cloud is empty")
    flat = array.reshape(-1, 3)
    sample = flat[::max(1, len(flat) // VALIDATION_SAMPLE_POINTS)]
    finite = finite_rows(sample)
    if not finite.any():
        sample = flat
        finite = finite_rows(flat)
    if not finite.any():
        raise CloudError(f"{source}: the cloud has no finite point (all NaN or infinite)")
    depth = sample[finite, 2]
    if not (depth > 0).any():
        raise CloudError(f"{source}: no point has z > 0; points must be in the sensor optical frame (z forward)")
    median_depth = median(np.abs(depth))   # arrays.median: half np.median's time here
    if median_depth > MAX_PLAUSIBLE_DEPTH_M:
        raise CloudError(f"{source}: median depth is {median_depth:.0f}, which looks like millimetres; points must be in metres")
    return array.astype(np.float32, copy=False)


def validate_pose(pose: object, source: str = "pose") -> np.ndarray:
    """``pose`` as a rigid 4x4 float64 transform in metres."""
    try:
        T = np.asarray(pose, dtype=float)
    except (TypeError, ValueError):
        raise CloudError(f"{source}: T_world_sensor is not a numeric 4x4 matrix") from None
    why = rigid_transform_error(T)
    if why is not None:
        raise CloudError(f"{source}: T_world_sensor is not a rigid transform: {why}")
    return validate_pose_units(T, source)


def validate_pose_units(T: np.ndarray, source: str = "pose") -> np.ndarray:
    """``T`` (a rigid 4x4 transform, already checked) unchanged when its translation is plausibly
    in metres; CloudError when it looks like millimetres."""
    distance = math.hypot(*T[:3, 3].tolist())
    if distance > MAX_PLAUSIBLE_TRANSLATION_M:
        raise CloudError(f"{source}: T_world_sensor translation is {distance:.0f}, which looks like millimetres; "
                         "use metres")
    return T


def read_pose_json(path: str | Path) -> np.ndarray:
    """A 4x4 pose from JSON: a nested list, or an object with a ``T_world_sensor`` entry."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise CloudError(f"{path}: sensor pose file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CloudError(f"{path}: sensor pose is not readable JSON ({e.__class__.__name__})") from None
    if isinstance(data, dict):
        if "T_world_sensor" not in data:
            raise CloudError(f"{path}: sensor pose JSON has no T_world_sensor entry")
        data = data["T_world_sensor"]
    return validate_pose(data, str(path))


def check_npz_sizes(path: Path) -> None:
    """Refuse an .npz whose members would expand past :data:`MAX_CLOUD_BYTES`, from the zip directory
    and each member's .npy header alone (a 1 MB file can hold a gigabyte of zeros)."""
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            if info.file_size > MAX_CLOUD_BYTES:
                raise CloudError(f"{path}: member {info.filename} expands to {info.file_size} bytes, over the cap of "
                                 f"{MAX_CLOUD_BYTES}")
            with zf.open(info) as member:
                version = np.lib.format.read_magic(member)
                read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                shape, _, dtype = read_header(member)
            declared = math.prod(shape) * dtype.itemsize
            if declared > info.file_size:
                raise CloudError(f"{path}: member {info.filename} declares {declared} bytes of {dtype} {shape} but "
                                 f"holds {info.file_size}")


def read_npz(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """``points`` and (if present) ``T_world_sensor`` from an .npz file, sizes checked first."""
    try:
        check_npz_sizes(path)
        with np.load(path, allow_pickle=False) as data:
            if "points" not in data.files:
                raise CloudError(f"{path}: no 'points' array (found: {', '.join(data.files) or 'nothing'})")
            points = data["points"]
            pose = data["T_world_sensor"] if "T_world_sensor" in data.files else None
    except CloudError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise CloudError(f"{path}: not a readable .npz file ({e.__class__.__name__})") from None
    return points, pose


@contextmanager
def _quiet_native_output() -> Iterator[None]:
    """Silence C-level stdout/stderr (open3d prints read warnings there), restoring them after."""
    saved = [os.dup(1), os.dup(2)]
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        os.dup2(null.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def pcd_organization(path: Path) -> tuple[int, int] | None:
    """(height, width) from a PCD header when the cloud is organized (HEIGHT > 1), else None."""
    fields: dict[str, str] = {}
    with open(path, "rb") as f:
        for _ in range(20):
            line = f.readline().decode("ascii", "replace").split()
            if line:
                fields[line[0].upper()] = line[1] if len(line) > 1 else ""
            if line and line[0].upper() == "DATA":
                break
    try:
        height, width = int(fields.get("HEIGHT", "1")), int(fields.get("WIDTH", "0"))
    except ValueError:
        return None
    return (height, width) if height > 1 else None


def header_lines(path: Path, last: str) -> tuple[list[list[str]], int]:
    """The split lines of a text header up to the line starting with ``last``, and the header's size."""
    lines = []
    with open(path, "rb") as f:
        for _ in range(MAX_HEADER_LINES):
            line = f.readline(1024)
            words = line.decode("ascii", "replace").split()
            if words:
                lines.append(words)
            if words and words[0].lower() == last or not line:
                return lines, f.tell()
    raise CloudError(f"{path}: no '{last}' within the first {MAX_HEADER_LINES} header lines")


def declared_ply(path: Path) -> tuple[int, int, str]:
    """(vertices, bytes per vertex, data kind: ascii | binary) from a PLY header."""
    lines, _ = header_lines(path, "end_header")
    binary = any(w[0] == "format" and len(w) > 1 and w[1].startswith("binary") for w in lines)
    count, stride, in_vertex = 0, 0, False
    for w in lines:
        if w[0] == "element":
            in_vertex = len(w) > 2 and w[1] == "vertex"
            count = _count(path, w[2]) if in_vertex else count
        elif w[0] == "property" and in_vertex and len(w) > 2 and w[1] != "list":
            stride += PLY_TYPE_BYTES.get(w[1], 8)
    return count, stride, "binary" if binary else "ascii"


def declared_pcd(path: Path) -> tuple[int, int, str]:
    """(points, bytes per point, data kind: ascii | binary | binary_compressed) from a PCD header."""
    fields = {w[0].upper(): w[1:] for w in header_lines(path, "data")[0]}
    count = _count(path, (fields.get("POINTS") or ["0"])[0])
    sizes, counts = fields.get("SIZE", []), fields.get("COUNT", ["1"] * len(fields.get("SIZE", [])))
    stride = sum(_count(path, s) * _count(path, c) for s, c in zip(sizes, counts))
    return count, stride, (fields.get("DATA") or ["ascii"])[0].lower()


def _count(path: Path, text: str) -> int:
    if not text.isdigit():
        raise CloudError(f"{path}: header count {text[:20]!r} is not a number")
    return int(text)


def check_ply_pcd_size(path: Path) -> None:
    """Refuse a .ply/.pcd whose header declares more points than the cap or than the file can hold."""
    count, stride, kind = (declared_pcd if path.suffix.lower() == ".pcd" else declared_ply)(path)
    cap = MAX_CLOUD_BYTES // (3 * np.dtype(np.float64).itemsize)  # open3d reads points as float64 xyz
    if count > cap:
        raise CloudError(f"{path}: header declares {count} points, over the cap of {cap}")
    size = path.stat().st_size
    can_hold = {"ascii": size // MIN_ASCII_POINT_BYTES, "binary": size // max(stride, 1)}.get(kind, cap)
    if count > can_hold:
        raise CloudError(f"{path}: header declares {count} points but the {size}-byte file holds at most {can_hold}")


def read_ply_pcd(path: Path) -> np.ndarray:
    """Points of a .ply or .pcd file (organized PCDs come back as (H, W, 3)), NaNs kept; the header's
    point count is checked against the cap and the file's size before anything is read."""
    check_ply_pcd_size(path)
    import open3d as o3d  # heavy import, only for these formats

    with _quiet_native_output():
        cloud = o3d.io.read_point_cloud(str(path), remove_nan_points=False, remove_infinite_points=False)
    points = np.asarray(cloud.points)
    if len(points) == 0:
        raise CloudError(f"{path}: no points could be read (unreadable or empty {path.suffix} file)")
    if path.suffix.lower() == ".pcd":
        shape = pcd_organization(path)
        if shape and shape[0] * shape[1] == len(points):
            points = points.reshape(shape[0], shape[1], 3)
    return points.astype(np.float32)


def load_cloud(path: str | Path, sensor_pose: str | Path | None = None) -> CloudInput:
    """Read and validate a cloud file and its pose (``--sensor-pose`` wins over one in the file)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise CloudError(f"{path}: unknown cloud format {suffix or '(none)'}; expected {', '.join(CLOUD_SUFFIXES)}")
    if not path.is_file():
        raise CloudError(f"{path}: cloud file not found")
    if suffix == ".npz":
        points, pose = read_npz(path)
    else:
        points, pose = read_ply_pcd(path), None
    points = validate_points(points, str(path))
    if sensor_pose is not None:
        T = read_pose_json(sensor_pose)
    elif pose is not None:
        T = validate_pose(pose, str(path))
    else:
        raise CloudError(f"{path}: no sensor pose; pass --sensor-pose POSE.json (a 4x4 list)")
    return CloudInput(points, T, str(path))
