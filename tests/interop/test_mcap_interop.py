"""Logs written by wingers, read by the public Python MCAP reader.

This covers what the Rust tests cannot: that a reader we did not write
decodes every message of every topic with the public decoders (JSON, and
protobuf `foxglove.RawImage` through its embedded descriptor), that every
JSON message is valid against its channel's JSON Schema, that the summary
and indexes are usable, and that a log cut short by SIGKILL opens normally
once `wingers log recover` has rewritten it.
"""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

ROOT = Path(__file__).resolve().parents[2]
WINGERS = os.environ.get("WINGERS_BIN", str(ROOT / "target" / "debug" / "wingers"))


def wingers(*args, **kwargs):
    return subprocess.run([WINGERS, *args], check=True, capture_output=True, text=True, **kwargs)


def read_all(path):
    """Every message decoded: (schema, channel, message, decoded) in log-time order."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[ProtobufDecoderFactory()])
        out = []
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.message_encoding == "json":
                decoded = json.loads(message.data)
            else:
                decoded = ProtobufDecoderFactory().decoder_for(channel.message_encoding, schema)(message.data)
            out.append((schema, channel, message, decoded))
        return out


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    d = tmp_path_factory.mktemp("sample")
    log, manifest = d / "sample.mcap", d / "manifest.json"
    wingers("log", "sample", "--out", str(log), "--duration", "2s", "--width", "160", "--height", "120",
            "--seed", "3", "--manifest", str(manifest))
    return log, json.loads(manifest.read_text())


def test_every_topic_decodes_with_the_counts_written(sample):
    log, manifest = sample
    messages = read_all(log)
    counts = {}
    for schema, channel, _, _ in messages:
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        assert schema.name == manifest["topics"][channel.topic]["schema"]
    assert counts == {t: v["count"] for t, v in manifest["topics"].items()}
    assert len(counts) == 12, sorted(counts)  # 2 cameras x (image, detections) + 8 fixed topics


def test_json_messages_match_their_schema_and_what_was_written(sample):
    log, manifest = sample
    validators = {}
    seen = {}
    for schema, channel, message, decoded in read_all(log):
        if channel.message_encoding != "json":
            continue
        assert schema.encoding == "jsonschema"
        assert channel.metadata["wingers.version"] == "1"
        if channel.topic not in validators:
            validators[channel.topic] = jsonschema.Draft202012Validator(json.loads(schema.data))
        validators[channel.topic].validate(decoded)
        seen.setdefault(channel.topic, []).append((message.log_time, message.publish_time, decoded))
    for topic, items in seen.items():
        want = manifest["topics"][topic]
        first, last = items[0], items[-1]
        assert (first[0], first[1], first[2]) == (want["first"]["log_time"], want["first"]["publish_time"], want["first"]["message"])
        assert (last[0], last[1], last[2]) == (want["last"]["log_time"], want["last"]["publish_time"], want["last"]["message"])


def test_frames_decode_as_foxglove_raw_images(sample):
    log, manifest = sample
    frames = [(c, m, d) for s, c, m, d in read_all(log) if s.name == "foxglove.RawImage"]
    assert frames
    for channel, message, image in frames:
        assert image.encoding == "rgb8" and image.width == 160 and image.height == 120
        assert image.step == 160 * 3 and len(image.data) == 160 * 120 * 3
        assert image.frame_id == "camera" + channel.metadata["camera_id"]
        stamp_ns = image.timestamp.seconds * 10**9 + image.timestamp.nanos
        assert stamp_ns == message.publish_time
    for topic in ("/camera/0/image", "/camera/1/image"):
        want = manifest["topics"][topic]
        mine = [(m, d) for c, m, d in frames if c.topic == topic]
        for (message, image), expect in ((mine[0], want["first"]), (mine[-1], want["last"])):
            assert message.log_time == expect["log_time"]
            assert message.sequence == expect["message"]["sequence"]
            assert list(image.data[:16]) == expect["message"]["first_bytes"]
            assert sum(image.data) == expect["message"]["byte_sum"]


def test_summary_statistics_and_metadata(sample):
    log, manifest = sample
    with open(log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == sum(v["count"] for v in manifest["topics"].values())
        assert len(summary.chunk_indexes) == summary.statistics.chunk_count
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["wingers"]["seed"] == "3"
        assert meta["wingers"]["format_version"] == "1"
        header = reader.get_header()
        assert header.profile == "wingers"


def test_the_stored_logs_in_the_repository_decode():
    """Every stored log decodes in full; every one has the world and ticks, and the
    corpus as a whole holds camera video (detection-level matches have none)."""
    stored = sorted((ROOT / "logs").glob("*.mcap"))
    assert stored, "logs/ holds at least one log"
    topics_everywhere = set()
    for log in stored:
        messages = read_all(log)
        assert len(messages) > 100, log
        topics = {c.topic for _, c, _, _ in messages}
        assert topics >= {"/world", "/tick"}, log
        topics_everywhere |= topics
    assert "/camera/0/image" in topics_everywhere


def test_sigkilled_log_opens_normally_after_recover(tmp_path):
    log, fixed = tmp_path / "killed.mcap", tmp_path / "fixed.mcap"
    child = subprocess.Popen([WINGERS, "log", "sample", "--realtime", "--duration", "1h",
                              "--width", "96", "--height", "72", "--out", str(log)])
    deadline = time.monotonic() + 20
    while not log.exists():
        assert time.monotonic() < deadline
        time.sleep(0.002)
    started = time.monotonic()
    time.sleep(2.5)
    child.send_signal(signal.SIGKILL)
    killed_at_s = time.monotonic() - started
    child.wait()
    report = json.loads(wingers("log", "recover", str(log), str(fixed), "--json").stdout)
    messages = read_all(fixed)
    assert len(messages) == report["messages_kept"] > 0
    last_s = max(m.log_time for _, _, m, _ in messages) / 1e9
    assert last_s >= killed_at_s - 1.0, (last_s, killed_at_s)
    with open(fixed, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == len(messages)
