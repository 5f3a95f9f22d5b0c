#!/usr/bin/env python3
"""One run's /rig/state messages as compact JSON and as the 264-byte CDR body of RigState
(4-byte header), compressed in 256 KiB chunks by zstd level 1 and by LZ4 (lz4.frame's default
level, as the mcap crate's): bytes and time (best of 5).

    .venv-test/bin/python scripts/state-encoding-probe.py sim-out/hinf.mcap

The measurement behind the binary /rig/state (docs/study.md) and the chunk compression
chosen for recordings. Reads either kind of
file: JSON channels (older files; the CDR is packed here) or CDR channels (decoded by
mcap-ros2-support, the JSON formed here as serde_json forms it: NaN as null). Needs the test
venv (tests/interop/requirements.txt)."""
import json, math, pathlib, struct, time, sys
import lz4.frame
import zstandard
from mcap.reader import make_reader
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests" / "interop"))
import rigmcap  # noqa: E402

F64 = ["body_accel_front_mps2","body_accel_rear_mps2","bogie_accel_front_mps2","bogie_accel_rear_mps2",
       "lat_stroke_front_m","lat_stroke_rear_m","roll_stroke_front_m","body_roll_rate_radps"]
ARR = ["x_yaw","x_lateral","stroke_velocity_mps","force_demand_n","current_cmd_a","force_cmd_n"]
U64 = ["latency_ns","compute_ns","overruns","skipped_cycles","e2e_errors","bus_lost_frames"]
fmt = "<3Q8d14d6QIBBHII"
assert struct.calcsize(fmt) == 264
js, cdr = [], []
def null_nan(v):
    if isinstance(v, list):
        return [null_nan(x) for x in v]
    return None if isinstance(v, float) and math.isnan(v) else v
with open(sys.argv[1], "rb") as f:
    for schema, channel, message, d in rigmcap.messages(f, topics=["/rig/state"]):
        if channel.message_encoding == "cdr":
            js.append(json.dumps({k: null_nan(v) for k, v in d.items()}, separators=(",", ":")).encode())
            cdr.append(message.data)
            continue
        js.append(message.data)
        vals = [d["cycle"], d["t_sensor_ns"], d["t_command_ns"]] + [d[k] if d[k] is not None else float("nan") for k in F64]
        for k in ARR:
            vals += [v if v is not None else float("nan") for v in d[k]]
        vals += [d[k] for k in U64] + [d["failsafe_entries"], d["mode"], d["controller_kind"], d["faults"], d["version"], d["reserved"]]
        cdr.append(b"\x00\x01\x00\x00" + struct.pack(fmt, *vals))
def comp(msgs, codec):
    c = zstandard.ZstdCompressor(level=1) if codec == "zstd-1" else None
    compress = c.compress if c else lz4.frame.compress
    blob = b"".join(msgs)
    best = 1e9
    for _ in range(5):
        t0 = time.perf_counter(); out = 0
        for i in range(0, len(blob), 256 * 1024):
            out += len(compress(blob[i:i + 256 * 1024]))
        best = min(best, time.perf_counter() - t0)
    return len(blob), out, best
for name, m in (("JSON", js), ("CDR", cdr)):
    for codec in ("zstd-1", "lz4"):
        raw, out, t = comp(m, codec)
        print(f"{name}: {len(m)} messages, {raw/len(m):.0f} B each, {raw/1e6:.1f} MB raw -> {out/1e6:.2f} MB ({raw/out:.2f}x, {out/len(m):.0f} B each), {codec} {t*1e3:.0f} ms ({raw/t/1e6:.0f} MB/s)")
