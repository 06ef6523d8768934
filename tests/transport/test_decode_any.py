"""codec.decode_any: the reply's header, parsed once, chooses which of the expected messages it is."""

from __future__ import annotations

import json

import pytest

from zgrasp.common.messages import FrameRequest, GripperResult, NoGrasp, encode
from zgrasp.common.messages.codec import MessageError, decode_any

MODELS = (FrameRequest, NoGrasp)


def header(version: int, fields: dict) -> bytes:
    return json.dumps({"schema": "zgrasp/NoGrasp", "version": version, "fields": fields, "arrays": []}).encode()


def test_the_header_names_which_model_is_decoded():
    for msg in (FrameRequest(seq=3), NoGrasp(reason="A: no table", cloud_seq=3)):
        decoded = decode_any(*encode(msg), MODELS)
        assert type(decoded) is type(msg) and decoded == msg


def test_a_schema_not_expected_is_refused_naming_the_expected_ones():
    with pytest.raises(MessageError, match="expected schema zgrasp/FrameRequest or zgrasp/NoGrasp, got 'zgrasp/GripperResult'"):
        decode_any(*encode(GripperResult(ok=True, width_m=0.04, object_detected=False)), MODELS)


@pytest.mark.parametrize("attachment, needle", [
    (None, "missing header attachment (expected zgrasp/FrameRequest or zgrasp/NoGrasp)"),
    (b"[1, 2]", "header must be a JSON object"),
    (b"{not json", "header is not JSON"),
    (header(99, {}), "expected version 1, got 99"),
    (header(1, {"reason": 5}), "zgrasp/NoGrasp: reason"),
])
def test_malformed_headers_are_one_line_errors(attachment, needle):
    with pytest.raises(MessageError) as e:
        decode_any(b"", attachment, MODELS)
    assert needle in str(e.value) and "\n" not in str(e.value)
