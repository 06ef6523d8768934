"""Bulky payloads (clouds, depth frames) in Zenoh shared memory.

A payload of at least :data:`SHM_MIN_PAYLOAD_BYTES` is written once into a buffer of this process's
:class:`zenoh.shm.ShmProvider` and handed to Zenoh as that buffer: a subscriber on the same host
(whose session has shared memory on, Zenoh's default) maps the same pages instead of receiving
the bytes over the socket. Zenoh itself chooses per link: a peer that cannot see this host's
shared memory (another machine, another container, a session with
``transport/shared_memory/enabled: false``) gets the bytes over the network with no change here.

Zenoh 1.10's Python API copies a received buffer once into Python ``bytes`` (neither ``ZBytes``
nor ``ZShm`` exposes the buffer protocol); the codec then decodes numpy views on those bytes, with
no further copy. The shared buffer is released as soon as the sample is dropped.

When the provider cannot be made (no ``/dev/shm``) or the pool is full, the payload goes as
ordinary bytes: shared memory is an optimisation, never a requirement.
"""

from __future__ import annotations

import logging
import threading

import zenoh
import zenoh.shm as zshm

log = logging.getLogger("zgrasp.shm")

SHM_POOL_BYTES = 32 * 1024 * 1024    # one process's pool: several 640x480 clouds (3.7 MB each); Docker's /dev/shm is 64 MB
SHM_MIN_PAYLOAD_BYTES = 64 * 1024     # below this a socket write is as cheap as a shared buffer

_GC_THEN_DEFRAGMENT = zshm.GarbageCollect(zshm.Defragment())
_lock = threading.Lock()
_provider: zshm.ShmProvider | None = None
_unavailable = False


def provider() -> zshm.ShmProvider | None:
    """This process's shared-memory provider (made on first use), or None where there is none."""
    global _provider, _unavailable
    with _lock:
        if _provider is None and not _unavailable:
            try:
                _provider = zshm.ShmProvider.default_backend(zshm.MemoryLayout(SHM_POOL_BYTES))
            except zenoh.ZError as e:
                _unavailable = True
                log.warning("no Zenoh shared memory in this process (%s): bulky payloads go over the network", e)
        return _provider


def shared_payload(payload: bytes | bytearray) -> zenoh.ZBytes | bytes | bytearray:
    """``payload`` in a shared-memory buffer when it is bulky and the pool has room, else unchanged."""
    if len(payload) < SHM_MIN_PAYLOAD_BYTES:
        return payload
    pool = provider()
    if pool is None:
        return payload
    try:
        # Not blocking: with the pool full (receivers still holding buffers) collect freed
        # buffers and defragment once, then fall back to bytes.
        buffer = pool.alloc(zshm.MemoryLayout(len(payload)), _GC_THEN_DEFRAGMENT)
    except zenoh.ZError:
        return payload
    buffer[0:len(payload)] = payload
    return zenoh.ZBytes(buffer)


def is_shared(payload: zenoh.ZBytes | None) -> bool:
    """Whether a received payload arrived as a shared-memory buffer (not over the socket)."""
    return payload is not None and payload.as_shm() is not None
