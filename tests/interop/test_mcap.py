"""Our MCAP files through the official Python `mcap` reader (mcap 1.6.0, pinned): the indexed
reader sees exactly what our Rust reader sees, channel schemas included; and a file cut short,
as a killed writer leaves it, gives back through the Python stream reader the same complete
messages our reader recovers, in the same order, up to the chunk the cut went through (the Rust
mcap crate's stream decoder also yields that chunk's complete messages; the Python one drops the
whole chunk)."""

import json
import struct

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Schema

from conftest import cargo_example


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    out = tmp_path_factory.mktemp("mcap")
    summary = json.loads(cargo_example("mcap_sample", str(out)))
    return out, summary


def ours(path):
    with open(path) as f:
        return [json.loads(line) for line in f]


def key(rows):
    # Our dump lists states then frames; compare per topic, in file order.
    by = {}
    for r in rows:
        by.setdefault(r["topic"], []).append((r["log_time"], r["message"]))
    return by


def test_indexed_reader_matches_ours(sample):
    out, summary = sample
    with open(out / "sample.mcap", "rb") as f:
        reader = make_reader(f)
        s = reader.get_summary()
        topics = {c.topic: c for c in s.channels.values()}
        assert {"/rig/state", "/can/raw", "/can/decoded/SensorFront", "/can/decoded/DamperCommand"} <= set(topics)
        for t in ("/rig/state", "/can/raw"):
            ch = topics[t]
            assert ch.message_encoding == "json"
            schema = s.schemas[ch.schema_id]
            assert schema.encoding == "jsonschema"
            json.loads(schema.data)
        theirs = {}
        for schema, channel, message in reader.iter_messages(topics=["/rig/state", "/can/raw"]):
            theirs.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
        names = [m.name for m in reader.iter_metadata()]
    mine = key(ours(out / "sample.jsonl"))
    assert len(theirs["/rig/state"]) == summary["states"] == 3000
    assert len(theirs["/can/raw"]) == summary["frames"]
    assert theirs["/rig/state"] == mine["/rig/state"]
    assert theirs["/can/raw"] == mine["/can/raw"]
    assert "railrig.sample" in names
    # Decoded values agree with the raw bytes through cantools, spot-checked on one message.
    with open(out / "sample.mcap", "rb") as f:
        decoded = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/can/decoded/DamperCommand"])]
    assert decoded[0]["current_front_a"] == pytest.approx(0.6) and decoded[0]["current_rear_a"] == pytest.approx(0.7)
    print(f"python mcap: {len(theirs['/rig/state'])} states and {len(theirs['/can/raw'])} frames identical to ours")


def test_cut_file_recovers_the_same_messages(sample):
    out, summary = sample
    channels, got = {}, {}
    with open(out / "cut.mcap", "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    t = channels[record.channel_id]
                    if t in ("/rig/state", "/can/raw"):
                        got.setdefault(t, []).append((record.log_time, json.loads(record.data)))
        except Exception as e:  # the cut: the stream reader stops at the broken record
            print(f"python stream reader stopped: {type(e).__name__}: {e}")
    mine = key(ours(out / "cut.jsonl"))
    assert summary["cut_error"], "our reader reports the cut"
    assert len(mine["/rig/state"]) == summary["cut_states"] and len(got["/rig/state"]) > 1000
    start, end = cut_chunk_times(out / "cut.mcap")
    for topic in ("/rig/state", "/can/raw"):
        theirs, ours_ = got[topic], mine[topic]
        # The same messages in the same order as far as the official reader goes ...
        assert ours_[: len(theirs)] == theirs, topic
        # ... and ours goes further only inside the chunk the cut went through.
        extra = ours_[len(theirs):]
        assert all(start <= t <= end for t, _ in extra), (topic, start, end, extra[:1])
    print(
        f"cut file: {len(got['/rig/state'])} states and {len(got['/can/raw'])} frames recovered by both readers; "
        f"ours {summary['cut_states']} and {summary['cut_frames']} (the rest of the cut chunk)"
    )


def cut_chunk_times(path):
    """The message time range of the record the file ends in, if it is a chunk (else empty)."""
    b = path.read_bytes()
    pos = 8
    while pos + 9 <= len(b):
        op, length = b[pos], struct.unpack("<Q", b[pos + 1 : pos + 9])[0]
        if pos + 9 + length > len(b):
            if op == 0x06:  # Chunk: message_start_time, message_end_time first
                return struct.unpack("<QQ", b[pos + 9 : pos + 25])
            break
        pos += 9 + length
    return (1, 0)
