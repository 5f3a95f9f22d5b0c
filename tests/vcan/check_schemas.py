"""Every message of every channel of the MCAP files `rig log` wrote in the vcan cases validates
against its channel's own schema: a JSON Schema (jsonschema, Draft 2020-12) on JSON channels; on
CDR channels the ros2msg schema, through which the official decoder reads the message and its
encoder writes it again byte for byte (rigmcap). Run on the host after the VM, where validation
takes seconds (inside the emulated guest it took minutes).

Usage: check_schemas.py RESULTS FILE...   (the files that exist are checked)"""
import json
import sys
from pathlib import Path

import jsonschema

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "interop"))
import rigmcap  # noqa: E402  (JSON or CDR channels, by the official decoders)

res = Path(sys.argv[1])
files = [res / n for n in sys.argv[2:] if (res / n).is_file()]
assert files, f"none of {sys.argv[2:]} in {res}"
for path in files:
    with open(path, "rb") as f:
        validators, counts = {}, {}
        for schema, channel, message, doc in rigmcap.messages(f, reencode=True):
            if channel.message_encoding == "json":
                v = validators.get(channel.id)
                if v is None:
                    v = validators[channel.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
                errors = [e.message for e in v.iter_errors(doc)][:3]
                assert not errors, f"{path.name} {channel.topic} at {message.log_time}: {errors}"
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    print(f"{path.name}: " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())) + ", every message valid")
