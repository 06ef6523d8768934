"""Issue 12: decoding a cloud makes no copy of its points: they are a numpy view on the received bytes."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages import PointCloud, decode, encode
from common.messages.codec import MessageError


def test_decoded_points_are_a_read_only_view_on_the_payload():
    points = np.random.default_rng(0).normal(size=(480, 640, 3)).astype(np.float32)
    payload, attachment = encode(PointCloud(points=points, seq=3))
    cloud = decode(payload, attachment, PointCloud)
    view = np.frombuffer(payload, np.uint8)
    assert np.shares_memory(cloud.points, view)
    assert not cloud.points.flags.writeable
    assert cloud.points.tobytes() == points.tobytes()


def test_a_view_never_reaches_past_the_payload():
    payload, attachment = encode(PointCloud(points=np.ones((4, 3), np.float32)))
    with pytest.raises(MessageError, match="runs past the end"):
        decode(payload[:-1], attachment, PointCloud)
