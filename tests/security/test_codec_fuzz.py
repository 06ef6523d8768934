"""The codec against hostile input: every malformed message is a MessageError with one line, nothing else."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zgrasp.common.messages import EpisodeEvent, MessageError, PointCloud, decode, encode

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
json_values = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-(2**80), max_value=2**80) | st.floats() | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=20,
)


def good_cloud() -> tuple[bytes, dict]:
    payload, attachment = encode(PointCloud(points=np.ones((4, 3), np.float32)))
    return payload, json.loads(attachment)


def assert_rejected(payload: bytes, header: dict | bytes, model=PointCloud) -> str:
    attachment = header if isinstance(header, bytes) else json.dumps(header).encode()
    with pytest.raises(MessageError) as e:
        decode(payload, attachment, model)
    text = str(e.value)
    assert text and "\n" not in text
    return text


@FUZZ
@given(spec=json_values)
def test_any_array_spec_is_rejected_cleanly(spec):
    payload, header = good_cloud()
    header["arrays"] = [spec]
    assert_rejected(payload, header)


@FUZZ
@given(field=st.sampled_from(["shape", "dtype", "offset", "nbytes", "name"]), value=json_values)
def test_any_value_in_an_array_spec_decodes_or_is_rejected_cleanly(field, value):
    payload, header = good_cloud()
    header["arrays"][0][field] = value
    try:
        cloud = decode(payload, json.dumps(header).encode(), PointCloud)
    except MessageError as e:
        assert "\n" not in str(e)
        return
    assert cloud.points.shape == (4, 3)  # only a value equal to the original can decode


@FUZZ
@given(fields=st.dictionaries(st.sampled_from(["episode_id", "phase", "detail", "t_s", "recording_id", "x"]),
                              json_values, max_size=6))
def test_any_event_fields_decode_or_are_rejected_cleanly(fields):
    header = {"schema": EpisodeEvent.SCHEMA, "version": EpisodeEvent.VERSION, "fields": fields, "arrays": []}
    try:
        decode(b"", json.dumps(header).encode(), EpisodeEvent)
    except MessageError as e:
        assert "\n" not in str(e)


@FUZZ
@given(header=json_values, payload=st.binary(max_size=64))
def test_any_header_is_rejected_cleanly(header, payload):
    assert_rejected(payload, header)


@pytest.mark.parametrize("shape", [[2**32, 2**32, 3], [2**70, 3], [2**63, 2], [True, 3], [-1, 3], [4.0, 3]])
def test_overflowing_or_odd_shapes_are_named(shape):
    payload, header = good_cloud()
    header["arrays"][0]["shape"] = shape
    assert "array 'points'" in assert_rejected(payload, header)


def test_a_header_nested_200000_deep_is_rejected():
    payload, header = good_cloud()
    deep = b'{"schema":"zgrasp/PointCloud","version":1,"fields":' + b"[" * 200_000 + b"]" * 200_000 + b"}"
    assert "nested too deeply" in assert_rejected(payload, deep)
    nested = copy.deepcopy(header)
    nested["fields"]["seq"] = json.loads("[" * 500 + "]" * 500)
    assert_rejected(payload, nested)


def test_a_non_object_in_arrays_is_rejected():
    payload, header = good_cloud()
    header["arrays"] = [header["arrays"][0], 7]
    assert "list of objects" in assert_rejected(payload, header)
