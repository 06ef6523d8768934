"""The bridge's TF buffer: TF messages arrive on Zenoh's threads while the planning thread looks
chains up, so a lookup never sees an edge half added."""

from __future__ import annotations

import threading

import numpy as np

from zgrasp.common.geometry import make_transform
from zgrasp.services.ros_bridge import ros2


def edge(x_m: float, stamp_s: float):
    T = make_transform(np.eye(3), np.array([x_m, 0.0, 0.0]))
    return ros2.tf_message([ros2.transform_stamped(T, stamp_s, "world", "camera")])


def test_lookups_during_adds_see_whole_edges():
    buffer, errors, done = ros2.TfBuffer(), [], threading.Event()

    def look():
        while not done.is_set():
            try:
                T = buffer.lookup("world", "camera", 1e9)
                assert T is None or 0.0 <= T[0, 3] < 1.0
            except Exception as e:  # noqa: BLE001  (the test collects what the thread saw)
                errors.append(repr(e))
                return

    readers = [threading.Thread(target=look) for _ in range(2)]
    for r in readers:
        r.start()
    try:
        for i in range(3000):
            buffer.add(edge(i / 3000, float(i)))
    finally:
        done.set()
        for r in readers:
            r.join()
    assert errors == []
    np.testing.assert_allclose(buffer.lookup("world", "camera", 2999.0)[0, 3], 2999 / 3000)
    np.testing.assert_allclose(buffer.lookup("world", "camera", 10.5)[0, 3], 10 / 3000)
