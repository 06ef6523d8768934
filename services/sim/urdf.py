"""A UR5 + parallel-jaw gripper + wrist camera URDF, generated from ``RobotModel`` and ``GripperSpec``.

Kinematics are the model's standard DH parameters, exactly: URDF link ``L_i`` is DH frame ``i-1``
turned by ``q_i`` about its z axis, so joint ``i``'s origin is the constant part of DH link ``i-1``,
``Tz(d) Tx(a) Rx(alpha)`` (xyz = (a, 0, d), rpy = (alpha, 0, 0)). ``flange`` is DH frame 6,
``tcp_link`` is the docs/DESIGN.md TCP frame (z approach, y closing) at ``T_flange_tcp`` and
``camera_link`` the sensor optical frame (z forward, x right, y down) at ``T_flange_sensor``.

Shapes are simple and UR5-sized (cylinders and boxes); masses are the published UR5 link masses,
inertias those of solid cylinders. Pure text generation: no sapien import here.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from zgrasp.common.gripper import GripperSpec
from zgrasp.common.robot_model import RobotModel
from zgrasp.services.sim.params import SimParams

ARM_LINKS = ("base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link")
FLANGE, TCP, CAMERA = "flange", "tcp_link", "camera_link"
FINGERS = ("finger_left", "finger_right")  # left moves along +y of the TCP frame, right along -y
FINGER_JOINTS = ("finger_left_joint", "finger_right_joint")

# Physical offsets of the real UR5 links along the joint axes (the DH model keeps them on the axes).
SHOULDER_OFFSET_M = 0.13585
ELBOW_OFFSET_M = 0.1197


def _f(x: float) -> str:
    return repr(float(x))


def _v(xs) -> str:
    return " ".join(_f(x) for x in xs)


@dataclass
class _Shape:
    kind: str  # box | cylinder | sphere
    size: tuple[float, ...]  # box: full sizes; cylinder: (radius, length); sphere: (radius,)
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    collide: bool = True

    def geometry(self) -> str:
        if self.kind == "box":
            return f'<box size="{_v(self.size)}"/>'
        if self.kind == "cylinder":
            return f'<cylinder radius="{_f(self.size[0])}" length="{_f(self.size[1])}"/>'
        return f'<sphere radius="{_f(self.size[0])}"/>'


@dataclass
class _Link:
    name: str
    mass_kg: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]  # principal moments about the COM, link axes
    shapes: list[_Shape] = field(default_factory=list)
    color: tuple[float, float, float, float] = (0.7, 0.7, 0.72, 1.0)

    def xml(self, visuals: bool = True) -> str:
        ixx, iyy, izz = self.inertia
        out = [f'  <link name="{self.name}">',
               f'    <inertial><origin xyz="{_v(self.com)}" rpy="0 0 0"/><mass value="{_f(self.mass_kg)}"/>'
               f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/></inertial>']
        for s in self.shapes:
            origin = f'<origin xyz="{_v(s.xyz)}" rpy="{_v(s.rpy)}"/>'
            if visuals:
                out.append(f'    <visual>{origin}<geometry>{s.geometry()}</geometry>'
                           f'<material name="{self.name}_mat"><color rgba="{_v(self.color)}"/></material></visual>')
            if s.collide:
                out.append(f'    <collision>{origin}<geometry>{s.geometry()}</geometry></collision>')
        out.append("  </link>")
        return "\n".join(out)


def _joint(name: str, kind: str, parent: str, child: str, T: np.ndarray, axis=(0, 0, 1), limits=None) -> str:
    xyz = T[:3, 3]
    rpy = Rotation.from_matrix(T[:3, :3]).as_euler("xyz")  # URDF rpy: fixed-axis x, y, z
    out = [f'  <joint name="{name}" type="{kind}">', f'    <parent link="{parent}"/><child link="{child}"/>',
           f'    <origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>']
    if kind != "fixed":
        lo, hi, vel, effort = limits
        out.append(f'    <axis xyz="{_v(axis)}"/>')
        out.append(f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" velocity="{_f(vel)}" effort="{_f(effort)}"/>')
    out.append("  </joint>")
    return "\n".join(out)


def _cyl_inertia(mass: float, radius: float, length: float, axis: int) -> tuple[float, float, float]:
    axial = 0.5 * mass * radius**2
    trans = mass * (3 * radius**2 + length**2) / 12.0
    out = [trans, trans, trans]
    out[axis] = axial
    return tuple(out)


def _box_inertia(mass: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (mass * (sy**2 + sz**2) / 12, mass * (sx**2 + sz**2) / 12, mass * (sx**2 + sy**2) / 12)


def _dh_const(d: float, a: float, alpha: float) -> np.ndarray:
    """Tz(d) Tx(a) Rx(alpha): the part of a standard DH link transform after the joint rotation."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("x", alpha).as_matrix()
    T[:3, 3] = (a, 0.0, d)
    return T


def _arm_links(robot: RobotModel, p: SimParams) -> list[_Link]:
    m, r = p.arm_link_masses_kg, p.arm_link_radius_m
    d, a = robot.dh_d_m, robot.dh_a_m
    ax_y = (-np.pi / 2, 0.0, 0.0)  # URDF cylinders run along z; this turns one to run along y
    ax_x = (0.0, np.pi / 2, 0.0)  # ... along x
    links = []
    # base: a squat cylinder on the table (frame 0, z up)
    h0 = d[0] * 0.9
    links.append(_Link(ARM_LINKS[0], m[0], (0, 0, h0 / 2), _cyl_inertia(m[0], r[0], h0, 2),
                       [_Shape("cylinder", (r[0], h0), (0, 0, h0 / 2))]))
    # shoulder (L1 = frame 0 turned by q1): column up to the shoulder axis, housing along -y (joint 2 axis)
    L = d[0] + r[1]
    links.append(_Link(ARM_LINKS[1], m[1], (0, 0, d[0] / 2), _cyl_inertia(m[1], r[1], L, 2),
                       [_Shape("cylinder", (r[1], d[0] + 0.01), (0, 0, d[0] / 2 + 0.005)),
                        _Shape("cylinder", (r[1], 2 * r[1] + 0.02), (0, -SHOULDER_OFFSET_M / 2, d[0]), ax_y)]))
    # upper arm (L2, z = joint 2 axis): tube along -x for |a2|, offset along z by the shoulder offset
    z2 = SHOULDER_OFFSET_M
    links.append(_Link(ARM_LINKS[2], m[2], (a[1] / 2, 0, z2), _cyl_inertia(m[2], r[2], abs(a[1]), 0),
                       [_Shape("cylinder", (r[2], abs(a[1])), (a[1] / 2, 0, z2), ax_x),
                        _Shape("cylinder", (r[2] * 1.1, 2 * r[2]), (0, 0, z2 - r[2])),
                        _Shape("cylinder", (r[3] * 1.1, z2 - (SHOULDER_OFFSET_M - ELBOW_OFFSET_M) + r[3]),
                               (a[1], 0, (z2 + SHOULDER_OFFSET_M - ELBOW_OFFSET_M) / 2))]))
    # forearm (L3, z = joint 3 axis): tube along -x for |a3| at the elbow offset
    z3 = SHOULDER_OFFSET_M - ELBOW_OFFSET_M
    links.append(_Link(ARM_LINKS[3], m[3], (a[2] / 2, 0, z3), _cyl_inertia(m[3], r[3], abs(a[2]), 0),
                       [_Shape("cylinder", (r[3], abs(a[2])), (a[2] / 2, 0, z3), ax_x)]))
    # wrist 1 (L4, z = joint 4 axis): column from the forearm up to wrist 2 at z = d4
    links.append(_Link(ARM_LINKS[4], m[4], (0, 0, d[3] / 2), _cyl_inertia(m[4], r[4], d[3] + r[4], 2),
                       [_Shape("cylinder", (r[4], d[3] + r[4] - z3), ((0, 0, (d[3] + r[4] + z3) / 2)))]))
    # wrist 2 (L5, z = joint 5 axis): column up to wrist 3 at z = d5
    links.append(_Link(ARM_LINKS[5], m[5], (0, 0, d[4] / 2), _cyl_inertia(m[5], r[5], d[4] + r[5], 2),
                       [_Shape("cylinder", (r[5], d[4] + r[5]), (0, 0, (d[4] - r[5]) / 2))]))
    # wrist 3 (L6, z = joint 6 axis): short disc ending at the flange (z = d6)
    links.append(_Link(ARM_LINKS[6], m[6], (0, 0, d[5] / 2), _cyl_inertia(m[6], r[6], d[5], 2),
                       [_Shape("cylinder", (r[6], d[5] - 0.004), (0, 0, (d[5] - 0.004) / 2))]))
    return links


def _gripper_links(robot: RobotModel, g: GripperSpec, p: SimParams) -> list[_Link]:
    """The hand in the TCP frame: coupling from the flange, palm, two fingers whose inner faces are the pads."""
    flange_z = -float(robot.T_flange_tcp[2, 3])  # the flange sits here along the TCP z axis
    palm_near = g.palm_near_face_z_m
    palm_far = palm_near - g.palm_size_z_m
    body_len = palm_far - flange_z
    body = _Link(TCP, p.gripper_body_mass_kg, (0, 0, (flange_z + palm_near) / 2),
                 _cyl_inertia(p.gripper_body_mass_kg, p.gripper_body_radius_m, palm_near - flange_z, 2),
                 [_Shape("cylinder", (p.gripper_body_radius_m, body_len), (0, 0, flange_z + body_len / 2)),
                  _Shape("box", (g.palm_size_x_m, g.palm_size_y_m, g.palm_size_z_m), (0, 0, (palm_near + palm_far) / 2))],
                 color=(0.2, 0.2, 0.22, 1.0))
    fingers = []
    finger_len = g.pad_length_m / 2 - palm_near  # from the palm's near face to the pad tips
    zc = (g.pad_length_m / 2 + palm_near) / 2
    for name, sign in zip(FINGERS, (1.0, -1.0)):
        yc = sign * g.finger_thickness_m / 2  # the finger frame's origin is on its pad face
        fingers.append(_Link(name, p.gripper_finger_mass_kg, (0, yc, zc),
                             _box_inertia(p.gripper_finger_mass_kg, g.pad_width_m, g.finger_thickness_m, finger_len),
                             [_Shape("box", (g.pad_width_m, g.finger_thickness_m, finger_len), (0, yc, zc))],
                             color=(0.1, 0.1, 0.1, 1.0)))
    return [body, *fingers]


def make_urdf(robot: RobotModel, gripper: GripperSpec, params: SimParams, visuals: bool = True) -> str:
    """The URDF text: arm from DH, flange, gripper (TCP frame link + 2 prismatic fingers), camera link."""
    n = len(robot.joint_names)
    links = _arm_links(robot, params)
    T_flange_tcp, T_flange_sensor = robot.T_flange_tcp, robot.T_flange_sensor
    flange = _Link(FLANGE, 0.01, (0, 0, 0), (1e-6, 1e-6, 1e-6))
    camera = _Link(CAMERA, params.camera_mass_kg, (0, 0, -0.015), _box_inertia(params.camera_mass_kg, 0.09, 0.03, 0.03),
                   [_Shape("box", (0.09, 0.03, 0.03), (0, 0, -0.016), collide=False)], color=(0.15, 0.15, 0.6, 1.0))
    hand = _gripper_links(robot, gripper, params)
    body = ['<?xml version="1.0"?>', f'<robot name="{robot.name}_zgrasp">']
    body += [lk.xml(visuals) for lk in (*links, flange, *hand, camera)]
    for i in range(n):
        origin = np.eye(4) if i == 0 else _dh_const(robot.dh_d_m[i - 1], robot.dh_a_m[i - 1], robot.dh_alpha_rad[i - 1])
        limits = (robot.joint_lower_rad[i], robot.joint_upper_rad[i], robot.joint_max_velocity_rad_s[i],
                  params.arm_force_limit_nm[i])
        body.append(_joint(robot.joint_names[i], "revolute", ARM_LINKS[i], ARM_LINKS[i + 1], origin, limits=limits))
    last_link = _dh_const(robot.dh_d_m[-1], robot.dh_a_m[-1], robot.dh_alpha_rad[-1])
    body.append(_joint("flange_joint", "fixed", ARM_LINKS[-1], FLANGE, last_link))
    body.append(_joint("tcp_joint", "fixed", FLANGE, TCP, T_flange_tcp))
    body.append(_joint("camera_joint", "fixed", FLANGE, CAMERA, T_flange_sensor))
    half = gripper.max_opening_m / 2
    for name, jname, sign in zip(FINGERS, FINGER_JOINTS, (1.0, -1.0)):
        body.append(_joint(jname, "prismatic", TCP, name, np.eye(4), axis=(0, sign, 0),
                           limits=(0.0, half, params.gripper_speed_m_s, gripper.max_force_n)))
    body.append("</robot>\n")
    return "\n".join(body)


def write_urdf(robot: RobotModel, gripper: GripperSpec, params: SimParams, visuals: bool = True) -> Path:
    """Write the URDF into the cache dir (name keyed by its content) and return its path."""
    text = make_urdf(robot, gripper, params, visuals)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = params.cache_path / "urdf" / f"{robot.name}_zgrasp_{digest}.urdf"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{np.random.randint(1 << 30)}")
        tmp.write_text(text)
        tmp.replace(path)
    return path
