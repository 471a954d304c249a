"""Viewer streams written by wingers, read back by the public rerun SDK.

This covers what the Rust tests cannot: that an .rrd saved by `wingers play`,
`wingers sim match` and `wingers replay` opens in rerun's own reader
(`rerun-sdk==0.36.3`), holds one recording of application `wingers` and a
blueprint, and that its entities carry exactly one row per message of the
match that was played (so nothing was dropped or doubled on the way), and
that a replay of the stored match gives the same rows as the live stream.
"""

import collections
import json
import os
import subprocess
from pathlib import Path

import pytest
import rerun.experimental as rx
from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[2]
WINGERS = os.environ.get("WINGERS_BIN", str(ROOT / "target" / "debug" / "wingers"))


def wingers(*args):
    return subprocess.run([WINGERS, *args], check=True, capture_output=True, text=True)


def topic_counts(log):
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    return {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}


def entity_rows(rrd):
    reader = rx.RrdReader(str(rrd))
    recordings = reader.recordings()
    assert len(recordings) == 1 and recordings[0].application_id == "wingers", recordings
    assert len(reader.blueprints()) == 1, "the layout goes with the stream"
    rows = collections.Counter()
    static = set()
    for chunk in reader.stream().to_chunks():
        rows[chunk.entity_path] += chunk.num_rows
        if chunk.is_static:
            static.add(chunk.entity_path)
    return rows, static


def assert_rows_match_messages(rows, counts):
    assert rows["/field/robots"] == counts["/world"]
    assert rows["/field/ball"] == counts["/world"]
    assert rows["/ai/decision"] == counts["/ai/decision"]
    assert rows["/field/paths"] == counts["/ai/commands"]
    assert rows["/stats/radio/packet_bytes"] == counts["/radio/tx"]
    assert rows["/referee"] == counts["/referee"]
    assert rows["/field/truth/robots"] == counts["/sim/truth"]
    for camera in (0, 1):
        detections = counts[f"/camera/{camera}/detections"]
        assert rows[f"/field/detections/{camera}"] == detections
        assert rows[f"/cameras/{camera}/blobs"] == detections


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    d = tmp_path_factory.mktemp("played")
    log, rrd = d / "match.mcap", d / "match.rrd"
    wingers("play", "--fast", "--duration", "3s", "--seed", "5", "--out", str(log), "--rerun", f"save={rrd}")
    return log, rrd


def test_a_played_match_saved_for_the_viewer_has_a_row_per_message(played):
    log, rrd = played
    rows, static = entity_rows(rrd)
    assert_rows_match_messages(rows, topic_counts(log))
    assert "/field/lines" in static
    # Every robot of ours got a role lane.
    assert sum(1 for e in rows if e.startswith("/ai/behaviour/robot")) == 5


def test_a_replay_gives_the_same_rows_as_the_live_stream(played, tmp_path):
    log, live_rrd = played
    replay_rrd = tmp_path / "replay.rrd"
    out = json.loads(wingers("replay", str(log), "--max", "--rerun", f"save={replay_rrd}", "--json").stdout)
    assert out["entries"] == sum(topic_counts(log).values())
    live_rows, _ = entity_rows(live_rrd)
    replay_rows, _ = entity_rows(replay_rrd)
    assert replay_rows == live_rows


def test_a_replay_can_show_a_second_log_beside_the_first(played, tmp_path):
    log, _ = played
    new_log, rrd = tmp_path / "new.mcap", tmp_path / "beside.rrd"
    wingers("check", str(log), "--write", str(new_log))
    wingers("replay", str(log), "--beside", str(new_log), "--max", "--rerun", f"save={rrd}")
    rows, _ = entity_rows(rrd)
    counts = topic_counts(log)
    assert rows["/field/robots"] == counts["/world"]
    assert rows["/beside/field/robots"] == topic_counts(new_log)["/world"]


def test_a_live_match_streams_its_timing_and_drops_nothing(tmp_path):
    log, rrd = tmp_path / "live.mcap", tmp_path / "live.rrd"
    summary = json.loads(
        wingers("play", "--duration", "2s", "--seed", "2", "--out", str(log), "--rerun", f"save={rrd}", "--json").stdout
    )
    assert summary["sink_drops"].get("viewer", 0) == 0 and not summary["sink_errors"]
    rows, _ = entity_rows(rrd)
    counts = topic_counts(log)
    assert_rows_match_messages(rows, counts)
    assert rows["/stats/latency_ms/tick_to_radio"] == counts["/timing"]


def test_rendered_frames_reach_the_camera_views(tmp_path):
    log, rrd = tmp_path / "rendered.mcap", tmp_path / "rendered.rrd"
    wingers("sim", "match", "--vision", "rendered", "--duration", "0.3s", "--out", str(log), "--rerun", f"save={rrd}")
    rows, _ = entity_rows(rrd)
    counts = topic_counts(log)
    for camera in (0, 1):
        assert rows[f"/cameras/{camera}/image"] == counts[f"/camera/{camera}/image"] > 0
        assert rows[f"/cameras/{camera}/blobs"] == counts[f"/camera/{camera}/detections"]
        assert rows[f"/stats/fps/camera{camera}"] == counts[f"/camera/{camera}/image"] - 1
