"""railrig's MCAP channels decoded by the official decoders only: JSON channels with `json`, CDR
channels (`/rig/state` and `/plant/body`) with mcap-ros2-support's decoder, which
parses the channel's own ros2msg schema (nothing here knows railrig's field layout). Shared by
the interop tests and the vcan and deploy checks (all run in .venv-test)."""

import array
import json

from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory


def fields(msg):
    """A decoded ROS 2 message as a dict, fields in the schema's order, arrays as lists."""
    return {k: list(v) if isinstance(v, (list, tuple, array.array)) else v for k in type(msg).__slots__ for v in [getattr(msg, k)]}


def messages(f, topics=None, reencode=False):
    """(schema, channel, message, fields) of every message of the open file `f`, in file order.
    With `reencode`, every CDR message is encoded again by mcap-ros2-support's own encoder from
    the decoded values and must give back its bytes exactly: the schema describes every byte."""
    factory = DecoderFactory()
    encoders = {}
    for schema, channel, message in make_reader(f).iter_messages(topics=topics):
        if channel.message_encoding == "json":
            yield schema, channel, message, json.loads(message.data)
        elif channel.message_encoding == "cdr":
            assert schema is not None and schema.encoding == "ros2msg", (channel.topic, schema)
            msg = factory.decoder_for("cdr", schema)(message.data)
            if reencode:
                enc = encoders.get(schema.id)
                if enc is None:
                    enc = encoders[schema.id] = serialize_dynamic(schema.name, schema.data.decode())[schema.name]
                again = enc(msg)
                assert again == message.data, (channel.topic, message.log_time, again.hex(), message.data.hex())
            yield schema, channel, message, fields(msg)
        else:
            raise AssertionError(f"{channel.topic}: message encoding {channel.message_encoding!r}")


def topic(path, name, reencode=False):
    """Every message of one topic of a file: [(log_time, fields)]."""
    with open(path, "rb") as f:
        return [(m.log_time, d) for _, _, m, d in messages(f, topics=[name], reencode=reencode)]
