"""Issue 12: decoding a cloud makes no copy of its points (a numpy view on the received bytes); bulky
payloads go in shared memory when the pool has room."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.common.messages import PointCloud, decode, encode
from zgrasp.common.messages.codec import MessageError
from zgrasp.common.shm import SHM_MIN_PAYLOAD_BYTES, SHM_POOL_BYTES, is_shared, shared_payload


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


def test_bulky_payloads_go_in_shared_memory_and_fall_back_to_bytes_when_they_do_not_fit():
    small = b"s" * (SHM_MIN_PAYLOAD_BYTES - 1)
    assert shared_payload(small) is small
    bulky = bytes(range(256)) * (SHM_MIN_PAYLOAD_BYTES // 256)
    shared = shared_payload(bulky)
    assert is_shared(shared) and shared.to_bytes() == bulky
    too_big = b"t" * (SHM_POOL_BYTES + 1)  # over the whole pool: sent as ordinary bytes
    assert shared_payload(too_big) is too_big
