"""A ROS 2 bag written by rosbags itself (sqlite3 and MCAP storage) from synthetic clouds and
depth images replays through the replay camera: same points, stamps and TF pose."""

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from zgrasp.services.camera.backends.replay import ReplayCamera, ReplayConfig

TS = get_typestore(Stores.ROS2_HUMBLE)
T_ = TS.types


def stamp(t):
    return T_["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t % 1) * 1e9)))


def cloud_msg(points, t, frame):
    fields = [T_["sensor_msgs/msg/PointField"](name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
    h, w = points.shape[:2]
    return T_["sensor_msgs/msg/PointCloud2"](
        header=T_["std_msgs/msg/Header"](stamp=stamp(t), frame_id=frame), height=h, width=w, fields=fields,
        is_bigendian=False, point_step=12, row_step=12 * w, data=points.reshape(-1).view(np.uint8), is_dense=False)


def static_tf(parent, child, xyz, quat):
    translation = T_["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2])
    rotation = T_["geometry_msgs/msg/Quaternion"](x=quat[0], y=quat[1], z=quat[2], w=quat[3])
    tr = T_["geometry_msgs/msg/Transform"](translation=translation, rotation=rotation)
    ts = T_["geometry_msgs/msg/TransformStamped"](header=T_["std_msgs/msg/Header"](stamp=stamp(0), frame_id=parent),
                                                  child_frame_id=child, transform=tr)
    return T_["tf2_msgs/msg/TFMessage"](transforms=[ts])


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_pointcloud2_bag_replays_bit_identical_with_its_tf_pose(tmp_path, storage):
    rng = np.random.default_rng(1)
    clouds = [rng.uniform(-1, 1, (4, 6, 3)).astype(np.float32) for _ in range(3)]
    clouds[1][0, 0] = np.nan
    quat = Rotation.from_euler("xyz", [0.1, -0.2, 0.3]).as_quat()
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=storage) as w:
        tf = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=TS)
        pc = w.add_connection("/cam/points", "sensor_msgs/msg/PointCloud2", typestore=TS)
        w.write(tf, 0, TS.serialize_cdr(static_tf("base_link", "cam_optical", [0.4, 0.0, 0.5], quat), "tf2_msgs/msg/TFMessage"))
        for k, c in enumerate(clouds):
            t = 10.0 + 0.5 * k
            w.write(pc, int(t * 1e9), TS.serialize_cdr(cloud_msg(c, t, "cam_optical"), "sensor_msgs/msg/PointCloud2"))
    cam = ReplayCamera(ReplayConfig(path=str(bag), cloud_topic="/cam/points", world_frame="base_link"))
    frames = [cam.capture(k) for k in range(4)]
    cam.close()
    for k in range(3):
        assert frames[k].points.tobytes() == clouds[k].tobytes()
        assert frames[k].stamp == pytest.approx(10.0 + 0.5 * k, abs=1e-9)
        np.testing.assert_allclose(frames[k].T_world_sensor[:3, :3], Rotation.from_quat(quat).as_matrix(), atol=1e-12)
        np.testing.assert_allclose(frames[k].T_world_sensor[:3, 3], [0.4, 0.0, 0.5])
    assert frames[3].points.tobytes() == clouds[0].tobytes()  # loops


def test_depth_image_bag_is_deprojected_with_its_camera_info(tmp_path):
    depth = np.full((4, 5), 1200, np.uint16)  # 1.2 m at 1 mm per count
    depth[1, 1] = 0
    K = np.array([300.0, 0, 2.0, 0, 310.0, 1.5, 0, 0, 1])
    hdr = T_["std_msgs/msg/Header"](stamp=stamp(3.0), frame_id="cam_optical")
    img = T_["sensor_msgs/msg/Image"](header=hdr, height=4, width=5, encoding="16UC1", is_bigendian=0, step=10,
                                      data=depth.reshape(-1).view(np.uint8))
    roi = T_["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    info = T_["sensor_msgs/msg/CameraInfo"](header=hdr, height=4, width=5, distortion_model="plumb_bob", d=np.zeros(5),
                                            k=K, r=np.eye(3).ravel(), p=np.zeros(12), binning_x=0, binning_y=0, roi=roi)
    bag = tmp_path / "depth"
    with Writer(bag, version=9) as w:
        ci = w.add_connection("/cam/info", "sensor_msgs/msg/CameraInfo", typestore=TS)
        im = w.add_connection("/cam/depth", "sensor_msgs/msg/Image", typestore=TS)
        w.write(ci, 3_000_000_000, TS.serialize_cdr(info, "sensor_msgs/msg/CameraInfo"))
        w.write(im, 3_000_000_000, TS.serialize_cdr(img, "sensor_msgs/msg/Image"))
    cam = ReplayCamera(ReplayConfig(path=str(bag), depth_topic="/cam/depth", camera_info_topic="/cam/info"))
    f = cam.capture(1)
    cam.close()
    assert f.points.shape == (4, 5, 3) and np.isnan(f.points[1, 1]).all()
    np.testing.assert_allclose(f.points[3, 4], [1.2 * (4 - 2.0) / 300.0, 1.2 * (3 - 1.5) / 310.0, 1.2], rtol=1e-6)
    assert f.intrinsics.fx == 300.0 and f.intrinsics.depth_scale_m == 0.001
    assert f.T_world_sensor is None  # no TF: the service stamps it by forward kinematics


def test_npz_folder_replays_in_name_order_and_loops(tmp_path):
    clouds = [np.full((2, 3, 3), k, np.float32) for k in range(3)]
    for k, c in enumerate(clouds):  # written out of order: names decide
        np.savez(tmp_path / f"cloud_{2 - k:02d}.npz", points=clouds[2 - k], stamp=float(2 - k))
    cam = ReplayCamera(ReplayConfig(path=str(tmp_path)))
    frames = [cam.capture(k) for k in range(4)]
    assert [f.points[0, 0, 0] for f in frames] == [0, 1, 2, 0]
    assert [f.stamp for f in frames[:3]] == [0.0, 1.0, 2.0]
    assert all(f.T_world_sensor is None for f in frames)  # posed by the arm's joints, as live


def test_a_bag_with_only_clouds_replays_and_leaves_the_pose_to_the_arm(tmp_path):
    cloud = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)
    with Writer(tmp_path / "only", version=9) as w:
        pc = w.add_connection("/camera/depth/points", "sensor_msgs/msg/PointCloud2", typestore=TS)
        w.write(pc, 5, TS.serialize_cdr(cloud_msg(cloud, 5e-9, "cam_optical"), "sensor_msgs/msg/PointCloud2"))
    cam = ReplayCamera(ReplayConfig(path=str(tmp_path / "only")))
    frame = cam.capture(1)
    cam.close()
    assert frame.points.tobytes() == cloud.tobytes() and frame.T_world_sensor is None and frame.intrinsics is None
