"""Rerun recordings: one per episode, every entity path under the service that logs it."""

from __future__ import annotations

from pathlib import Path

import rerun as rr


def open_recording(app_id: str, recording_id: str, path: str | Path) -> rr.RecordingStream:
    """A recording stream that writes ``path`` (an .rrd file) and needs no viewer.

    Several processes may open the same ``recording_id``; their files merge into one recording.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(app_id, recording_id=recording_id)
    rec.set_sinks(rr.FileSink(str(path)))
    return rec
