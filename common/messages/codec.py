"""Encode/decode: header JSON as the Zenoh attachment, arrays as raw little-endian payload bytes."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator
from pydantic_core import from_json

from zgrasp.common.limits import MAX_PAYLOAD_BYTES

MAX_ATTACHMENT_BYTES = 1024 * 1024
MAX_ARRAY_DIMS = 8
ALLOWED_DTYPES = ("float32", "float64", "uint8", "uint16", "int32", "int64", "bool")

M = TypeVar("M", bound="Message")
# NaN and infinities as json.dumps writes them (NaN, Infinity), not pydantic's default null: every
# header float reads back as it was sent. Nested models of the messages set it too.
JSON_INF_NAN = "constants"


class MessageError(ValueError):
    """A message that cannot be decoded or does not satisfy its schema."""


@dataclass(frozen=True)
class ArrayRule:
    """What an array field may hold: dtype, allowed ranks, fixed trailing dims (None = any)."""

    dtype: str
    ndims: tuple[int, ...]
    trailing: tuple[int | None, ...] = ()
    max_bytes: int = MAX_PAYLOAD_BYTES

    def check(self, name: str, a: np.ndarray) -> None:
        if a.dtype != np.dtype(self.dtype):
            raise MessageError(f"array {name!r} must be {self.dtype}, got {a.dtype}")
        if a.ndim not in self.ndims:
            raise MessageError(f"array {name!r} must have {' or '.join(map(str, self.ndims))} dims, got shape {a.shape}")
        tail = a.shape[a.ndim - len(self.trailing):] if self.trailing else ()
        if any(want is not None and got != want for want, got in zip(self.trailing, tail)):
            raise MessageError(f"array {name!r} must end in shape {self.trailing}, got {a.shape}")
        if a.nbytes > self.max_bytes:
            raise MessageError(f"array {name!r} is {a.nbytes} bytes, over the cap of {self.max_bytes}")


class Message(BaseModel):
    """Base of every message: a schema name and version, JSON fields, and declared array fields."""

    model_config = ConfigDict(arbitrary_types_allowed=True, extra="forbid", ser_json_inf_nan=JSON_INF_NAN)

    SCHEMA: ClassVar[str] = "zgrasp/Message"
    VERSION: ClassVar[int] = 1
    ARRAYS: ClassVar[dict[str, ArrayRule]] = {}

    @model_validator(mode="after")
    def _check_arrays(self) -> "Message":
        for name, rule in self.ARRAYS.items():
            value = getattr(self, name)
            if not isinstance(value, np.ndarray):
                raise MessageError(f"field {name!r} must be a numpy array")
            rule.check(name, value)
        return self

    def header_fields(self) -> dict[str, Any]:
        return self.model_dump(mode="json", exclude=set(self.ARRAYS))

    def header_json(self) -> str:
        """:meth:`header_fields` as JSON, written by pydantic's own serializer (several times faster
        than ``json.dumps`` of the dict on a plan's poses and scores)."""
        return self.model_dump_json(exclude=set(self.ARRAYS))


class ErrorReply(Message):
    """What a queryable answers instead of a result: a machine-readable code and one clear line."""

    SCHEMA: ClassVar[str] = "zgrasp/Error"
    code: str
    message: str


def encode(msg: Message, lease: dict[str, Any] | None = None) -> tuple[bytes | bytearray, bytes]:
    """``(payload, attachment)`` for a message: arrays' bytes back to back, and the JSON header
    (with the sender's episode-lease credential, ``common/messages/lease.py``, when it has one)."""
    chunks, specs, offset = [], [], 0
    for name in msg.ARRAYS:
        a = np.ascontiguousarray(getattr(msg, name))
        a = a.astype(a.dtype.newbyteorder("<"), copy=False)
        specs.append({"name": name, "dtype": str(a.dtype.name), "shape": list(a.shape), "offset": offset, "nbytes": a.nbytes})
        chunks.append(_payload_bytes(a))
        offset += a.nbytes
    header = {"schema": msg.SCHEMA, "version": msg.VERSION, "arrays": specs}
    if lease:
        header["lease"] = lease
    text = json.dumps(header, separators=(",", ":"))[:-1] + ',"fields":' + msg.header_json() + "}"
    return chunks[0] if len(chunks) == 1 else b"".join(chunks), text.encode()


def wire_array(shape: tuple[int, ...], dtype: str | np.dtype) -> np.ndarray:
    """A new zeroed little-endian array whose memory is a ``bytearray`` of its size: :func:`encode`
    sends that memory as the payload itself instead of copying the array into ``bytes`` first (a
    640x480 cloud: 3.7 MB less to copy per publication). Fill it in place (``out=``)."""
    dt = np.dtype(dtype).newbyteorder("<")
    return np.frombuffer(bytearray(math.prod(shape) * dt.itemsize), dtype=dt).reshape(shape)


def wire_copy(values: np.ndarray, dtype: str | np.dtype | None = None) -> np.ndarray:
    """``values`` copied into a new :func:`wire_array` (cast to ``dtype`` when given)."""
    out = wire_array(np.shape(values), values.dtype if dtype is None else dtype)
    out[...] = values
    return out


def _payload_bytes(a: np.ndarray) -> bytes | bytearray:
    """``a``'s bytes: the ``bytearray`` of a :func:`wire_array` itself, else a copy."""
    owner = a.base
    while isinstance(owner, np.ndarray):
        owner = owner.base
    if isinstance(owner, memoryview):
        owner = owner.obj
    if isinstance(owner, bytearray) and len(owner) == a.nbytes and a.flags.c_contiguous:
        return owner
    return a.tobytes()


def decode(payload: bytes | None, attachment: bytes | None, model: type[M]) -> M:
    """Rebuild a ``model`` message; every malformed input raises :class:`MessageError` with one line."""
    return decode_any(payload, attachment, (model,))


def decode_any(payload: bytes | None, attachment: bytes | None, models: tuple[type[Message], ...]) -> Message:
    """Rebuild the message of whichever of ``models`` the header names (the header is parsed once);
    a header naming none of them, or any malformed input, raises :class:`MessageError` with one line."""
    expected = " or ".join(m.SCHEMA for m in models)
    try:
        header = _load_header(attachment, expected)
        model = _model_named(header, models, expected)
        return _decode(payload or b"", header, model)
    except MessageError:
        raise
    except RecursionError:
        raise MessageError(f"{expected}: header nested too deeply") from None
    except Exception as e:  # anything a hostile header can still provoke is a malformed message
        raise MessageError(f"{expected}: malformed message ({type(e).__name__}: {_one_line(e)})") from None


def _decode(payload: bytes, header: dict[str, Any], model: type[M]) -> M:
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise MessageError(f"payload of {len(payload)} bytes is over the cap of {MAX_PAYLOAD_BYTES}")
    arrays = _unpack_arrays(payload, header.get("arrays", []), model)
    fields = header.get("fields")
    if not isinstance(fields, dict):
        raise MessageError("header 'fields' must be an object")
    try:
        return model.model_validate({**fields, **arrays})
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(map(str, first["loc"])) or "message"
        raise MessageError(f"{model.SCHEMA}: {where}: {_one_line(first['msg'])}") from None


def _one_line(text: object, limit: int = 200) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[:limit] + "…"


def decode_error(payload: bytes | None) -> ErrorReply:
    """Read an error reply's payload (its JSON fields), tolerating a peer that sent plain text."""
    text = (payload or b"").decode(errors="replace")
    try:
        data = json.loads(text)
        return ErrorReply(code=_one_line(data.get("code", "error"), 64), message=_one_line(data.get("message", text)))
    except (json.JSONDecodeError, AttributeError, RecursionError):
        return ErrorReply(code="error", message=_one_line(text))


def encode_error(err: ErrorReply) -> bytes:
    return json.dumps(err.header_fields()).encode()


def parse_header(attachment: bytes | None, model: type[Message]) -> dict[str, Any]:
    """The JSON header of a ``model`` message, its size, schema and version checked."""
    header = _load_header(attachment, model.SCHEMA)
    _model_named(header, (model,), model.SCHEMA)
    return header


def _load_header(attachment: bytes | None, expected: str) -> dict[str, Any]:
    if not attachment:
        raise MessageError(f"missing header attachment (expected {expected})")
    if len(attachment) > MAX_ATTACHMENT_BYTES:
        raise MessageError(f"header of {len(attachment)} bytes is over the cap of {MAX_ATTACHMENT_BYTES}")
    try:
        header = from_json(attachment)   # pydantic's parser: a third of json.loads' time on a plan's header
    except ValueError as e:
        if "recursion limit" in str(e):
            raise MessageError("header is nested too deeply") from None
        raise MessageError(f"header is not JSON: {e}") from None
    if not isinstance(header, dict):
        raise MessageError("header must be a JSON object")
    return header


def _model_named(header: dict[str, Any], models: tuple[type[M], ...], expected: str) -> type[M]:
    """The one of ``models`` whose schema the header names, its version checked."""
    model = next((m for m in models if m.SCHEMA == header.get("schema")), None)
    if model is None:
        raise MessageError(f"expected schema {expected}, got {header.get('schema')!r}")
    if header.get("version") != model.VERSION:
        raise MessageError(f"{model.SCHEMA}: expected version {model.VERSION}, got {header.get('version')!r}")
    return model


def _unpack_arrays(payload: bytes, specs: Any, model: type[Message]) -> dict[str, np.ndarray]:
    if not isinstance(specs, list) or not all(isinstance(s, dict) for s in specs):
        raise MessageError("header 'arrays' must be a list of objects")
    names = [s.get("name") for s in specs]
    if sorted(map(str, names)) != sorted(model.ARRAYS) or not all(isinstance(n, str) for n in names):
        raise MessageError(f"{model.SCHEMA}: arrays must be {sorted(model.ARRAYS)}, got {_one_line(names)}")
    return {spec["name"]: _unpack_one(payload, spec) for spec in specs}


def _unpack_one(payload: bytes, spec: dict[str, Any]) -> np.ndarray:
    name, dtype, shape = spec.get("name"), spec.get("dtype"), spec.get("shape")
    offset, nbytes = spec.get("offset"), spec.get("nbytes")
    if dtype not in ALLOWED_DTYPES:
        raise MessageError(f"array {name!r}: dtype {dtype!r} not allowed")
    if not (isinstance(shape, list) and len(shape) <= MAX_ARRAY_DIMS and all(_is_count(d) for d in shape)):
        raise MessageError(f"array {name!r}: bad shape {_one_line(shape)}")
    if not (_is_count(offset) and _is_count(nbytes)):
        raise MessageError(f"array {name!r}: bad offset/nbytes")
    dt = np.dtype(dtype).newbyteorder("<")
    if nbytes > MAX_PAYLOAD_BYTES:
        raise MessageError(f"array {name!r}: {nbytes} bytes is over the cap of {MAX_PAYLOAD_BYTES}")
    if math.prod(shape) * dt.itemsize != nbytes:  # exact integers: no overflow from a hostile shape
        raise MessageError(f"array {name!r}: shape {shape} of {dtype} is not {nbytes} bytes")
    if offset + nbytes > len(payload):
        raise MessageError(f"array {name!r}: runs past the end of the {len(payload)}-byte payload")
    return np.frombuffer(payload, dtype=dt, count=nbytes // dt.itemsize, offset=offset).reshape(shape).astype(dtype, copy=False)


def _is_count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0
