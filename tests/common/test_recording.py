"""common/recording.py: each service's part of an episode recording, and the merge, read back."""

from __future__ import annotations

import time

import pytest
import rerun as rr
from rerun.chunk import RrdReader

from zgrasp.common.recording import (
    APP_ID,
    EPISODE_TIMELINE,
    EpisodeRecorder,
    merge_parts,
    part_path,
)


def logged(rrd) -> dict[str, list]:
    """``{entity path: [episode_time values (s)]}`` of every non-static row in an .rrd file."""
    rows: dict[str, list] = {}
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        if EPISODE_TIMELINE not in batch.schema.names:
            continue
        ns = batch.column(EPISODE_TIMELINE).cast("int64").to_pylist()     # a duration timeline, in ns
        rows.setdefault(str(chunk.entity_path), []).extend(t * 1e-9 for t in ns)
    return rows


def test_nothing_is_written_between_episodes(tmp_path):
    rec = EpisodeRecorder("camera")
    assert not rec.active
    rec.log("seq", rr.Scalars(1.0))
    rec.with_stream(lambda stream: pytest.fail("no stream between episodes"))
    rec.end()                                      # ending without a beginning is harmless
    assert not any(tmp_path.iterdir())


def test_a_part_is_partial_until_the_episode_ends(tmp_path):
    rec = EpisodeRecorder("gripper")
    rec.begin("ep", "rec-1", str(tmp_path), time.time())
    assert rec.active and rec.episode_id == "ep"
    rec.log("width_m", rr.Scalars(0.05))
    final = part_path(tmp_path, "gripper")
    assert not final.exists() and part_path(tmp_path, "gripper.partial").exists()
    rec.end()
    assert final.exists() and not part_path(tmp_path, "gripper.partial").exists()
    assert not rec.active and rec.episode_id == ""
    assert "/gripper/width_m" in logged(final)


def test_episode_time_counts_from_the_episode_start(tmp_path):
    rec = EpisodeRecorder("arm")
    started = time.time() - 5.0                     # the episode began five seconds ago
    rec.begin("ep", "rec-2", str(tmp_path), started)
    rec.log("a", rr.Scalars(1.0))
    rec.with_stream(lambda stream: stream.log("/arm/b", rr.Scalars(2.0)))
    rec.end()
    rows = logged(part_path(tmp_path, "arm"))
    elapsed = time.time() - started
    for entity in ("/arm/a", "/arm/b"):
        assert all(5.0 <= t <= elapsed for t in rows[entity]), (entity, rows[entity])


def test_parts_of_several_services_merge_into_one_recording(tmp_path):
    recorders = [EpisodeRecorder(name) for name in ("sim", "planner", "executive")]
    for rec in recorders:
        rec.begin("ep", "rec-3", str(tmp_path), time.time())
    recorders[0].log("/world/table", rr.Points3D([[0.0, 0.0, 0.0]]))   # absolute paths stay as they are
    recorders[1].log("xoy/hull", rr.LineStrips2D([[[0, 0], [1, 1]]]))
    recorders[2].log("events", rr.TextLog("begin"))
    for rec in recorders:
        rec.end()
    out = merge_parts(tmp_path)
    assert out == tmp_path / "episode.rrd"
    reader = RrdReader(out)
    assert [(r.application_id, r.recording_id) for r in reader.recordings()] == [(APP_ID, "rec-3")]
    assert {"/world/table", "/planner/xoy/hull", "/executive/events"} <= set(logged(out))


def test_a_new_episode_closes_the_previous_part(tmp_path):
    rec = EpisodeRecorder("camera")
    rec.begin("first", "rec-a", str(tmp_path / "first"), time.time())
    rec.log("seq", rr.Scalars(1.0))
    rec.begin("second", "rec-b", str(tmp_path / "second"), time.time())
    rec.log("seq", rr.Scalars(2.0))
    rec.end()
    for name, rid in (("first", "rec-a"), ("second", "rec-b")):
        part = part_path(tmp_path / name, "camera")
        assert [r.recording_id for r in RrdReader(part).recordings()] == [rid]
        assert len(logged(part)["/camera/seq"]) == 1


def test_merging_nothing_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no recording parts"):
        merge_parts(tmp_path)
