"""Our MCAP files through the official Python `mcap` reader (mcap 1.6.0, pinned) and the official
ROS 2 CDR decoder (mcap-ros2-support 0.6.0, pinned; `/rig/state` and `/plant/body` are CDR): the
indexed reader sees exactly what our Rust reader sees, channel schemas included; and a file cut short,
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
from mcap_ros2.decoder import DecoderFactory

import rigmcap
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
        state, raw = topics["/rig/state"], topics["/can/raw"]
        assert state.message_encoding == "cdr" and raw.message_encoding == "json"
        assert s.schemas[state.schema_id].encoding == "ros2msg" and s.schemas[state.schema_id].name == "railrig/msg/RigState"
        assert s.schemas[raw.schema_id].encoding == "jsonschema"
        json.loads(s.schemas[raw.schema_id].data)
        names = [m.name for m in reader.iter_metadata()]
        f.seek(0)
        theirs = {}
        for _, channel, message, fields in rigmcap.messages(f, topics=["/rig/state", "/can/raw"], reencode=True):
            theirs.setdefault(channel.topic, []).append((message.log_time, fields))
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
    schemas, channels, decoders, got = {}, {}, {}, {}
    factory = DecoderFactory()
    with open(out / "cut.mcap", "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    if record.message_encoding == "cdr":
                        decoders[record.id] = factory.decoder_for("cdr", schemas[record.schema_id])
                elif isinstance(record, Message):
                    t = channels[record.channel_id].topic
                    if t in ("/rig/state", "/can/raw"):
                        d = decoders.get(record.channel_id)
                        fields = rigmcap.fields(d(record.data)) if d else json.loads(record.data)
                        got.setdefault(t, []).append((record.log_time, fields))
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


def test_a_file_of_the_official_ros2_writer_reads_in_rust(sample, tmp_path):
    """The other direction: mcap-ros2-support's own Writer encodes states and plant samples with
    the schemas our files declare; our Rust reader (mcap_sample --read) gets every value back."""
    from mcap_ros2.writer import Writer
    out, _ = sample
    with open(out / "sample.mcap", "rb") as f:
        s = make_reader(f).get_summary()
    state_schema = next(x for x in s.schemas.values() if x.name == "railrig/msg/RigState")
    plant_text = (
        "float64 lateral_mps2\nfloat64 front_mps2\nfloat64 rear_mps2\nfloat64 yaw_radps2\n"
        "float64 roll_radps2\nfloat64 current_front_a\nfloat64 current_rear_a\nbool failsafe\n")
    path = tmp_path / "ros2-writer.mcap"
    want = {"/rig/state": [], "/plant/body": []}
    with open(path, "wb") as f:
        w = Writer(f)
        ss = w.register_msgdef("railrig/msg/RigState", state_schema.data.decode())
        ps = w.register_msgdef("railrig/msg/PlantSample", plant_text)
        for k in range(500):
            x = (k * 0.37) % 1.0 - 0.5
            st = {"cycle": k, "t_sensor_ns": 10**15 + k * 10**6, "t_command_ns": 10**15 + k * 10**6 + 1234,
                  "body_accel_front_mps2": x, "body_accel_rear_mps2": -x / 3, "bogie_accel_front_mps2": 5e-324,
                  "bogie_accel_rear_mps2": 1e300, "lat_stroke_front_m": x * 1e-3, "lat_stroke_rear_m": -0.0,
                  "roll_stroke_front_m": 1 / 3, "body_roll_rate_radps": -x * x,
                  "x_yaw": [x, 2 * x], "x_lateral": [1.0, -2.0, x, 0.1], "stroke_velocity_mps": [x, -x],
                  "force_demand_n": [1e4 * x, -7.5], "current_cmd_a": [0.6, 0.6 + k * 1e-4], "force_cmd_n": [0.0, 0.0],
                  "latency_ns": 2000 + k, "compute_ns": 500, "overruns": k // 100, "skipped_cycles": 0,
                  "e2e_errors": 2**63 + k, "bus_lost_frames": 0, "failsafe_entries": k % 3, "mode": 2,
                  "controller_kind": 4, "faults": k % 65536, "version": 2, "reserved": 0}
            pl = {"lateral_mps2": x, "front_mps2": x / 7, "rear_mps2": -x, "yaw_radps2": x * 1e-2,
                  "roll_radps2": 0.5, "current_front_a": 0.2, "current_rear_a": 1.9, "failsafe": k % 50 == 0}
            w.write_message("/rig/state", ss, st, log_time=k * 10**6)
            w.write_message("/plant/body", ps, pl, log_time=k * 10**6)
            want["/rig/state"].append((k * 10**6, st))
            want["/plant/body"].append((k * 10**6, pl))
        w.finish()
    dumped = tmp_path / "ros2-writer.jsonl"
    cargo_example("mcap_sample", "--read", str(path), str(dumped))
    got = key(ours(dumped))
    assert got == want
    print(f"official ROS 2 writer -> our reader: {len(got['/rig/state'])} states and "
          f"{len(got['/plant/body'])} plant samples, every value equal")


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


def _validate_file(path):
    """Every message of every channel against its channel's schema: a JSON Schema (jsonschema,
    Draft 2020-12) for JSON channels; for CDR channels the ros2msg schema, through which the
    official decoder reads the message and its encoder writes it again byte for byte. Then the
    header and statistics Foxglove shows: {topic: messages checked}."""
    import jsonschema
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        f.seek(0)
        validators, counts, times, cdr_fields = {}, {}, [], {}
        for schema, channel, message, doc in rigmcap.messages(f, reencode=True):
            assert schema is not None, channel.topic
            if channel.message_encoding == "cdr":
                # Decoded and re-encoded to the same bytes above; the field list is the schema's.
                assert schema.encoding == "ros2msg", (channel.topic, schema.encoding)
                cdr_fields.setdefault(channel.topic, list(doc))
                validators.setdefault(channel.id, None)
            else:
                assert schema.encoding == "jsonschema" and channel.message_encoding == "json", (channel.topic, schema)
                v = validators.get(channel.id)
                if v is None:
                    s = json.loads(schema.data)
                    jsonschema.Draft202012Validator.check_schema(s)
                    v = validators[channel.id] = jsonschema.Draft202012Validator(s)
                    # The schema has teeth: a field it does not name, or one missing, is refused.
                    assert not v.is_valid({**doc, "not_a_field": 1}), channel.topic
                    assert not v.is_valid({k: x for k, x in doc.items() if k != next(iter(doc))}), channel.topic
                errors = list(v.iter_errors(doc))
                assert not errors, (path.name, channel.topic, message.log_time, [e.message for e in errors[:3]])
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            times.append(message.log_time)
    assert header.library.startswith("railrig rig "), header
    # No single profile applies (the ros2 profile would make every channel CDR): profile "".
    assert header.profile == "", header
    st = summary.statistics
    assert st.message_count == sum(counts.values()), (st.message_count, counts)
    assert (st.message_start_time, st.message_end_time) == (min(times), max(times)), st
    assert st.channel_count == len(counts) and st.schema_count == len(validators), st
    return counts, cdr_fields


def test_every_message_validates_against_its_channel_schema(sample, sim_out):
    out, _ = sample
    checked, layouts = {}, {}
    for path in [out / "sample.mcap", *sorted(sim_out.glob("*.mcap"))]:
        checked[path.name], layouts[path.name] = _validate_file(path)
    # The CDR channels carry every field of the structs, named as in JSON (the live view's JSON
    # Schema has the same fields: test_foxglove_live.py).
    state_fields = layouts["sample.mcap"]["/rig/state"]
    assert len(state_fields) == 29 and state_fields[:2] == ["cycle", "t_sensor_ns"] and state_fields[-1] == "reserved"
    plant_fields = ["lateral_mps2", "front_mps2", "rear_mps2", "yaw_radps2", "roll_radps2",
                    "current_front_a", "current_rear_a", "failsafe"]
    assert all(l == {"/rig/state": state_fields, "/plant/body": plant_fields}
               for n, l in layouts.items() if n != "sample.mcap"), layouts
    assert {"/rig/state", "/can/raw", "/can/decoded/SensorFront", "/can/decoded/DamperCommand"} <= set(checked["sample.mcap"])
    sims = [c for name, c in checked.items() if name != "sample.mcap"]
    assert len(sims) == 3 and all(set(c) == {"/rig/state", "/plant/body"} and c["/plant/body"] >= 13000 for c in sims), checked
    print("jsonschema and ros2msg: every message valid; " + "; ".join(
        f"{name}: " + ", ".join(f"{t} {n}" for t, n in sorted(c.items())) for name, c in checked.items()))
