#!/usr/bin/env python3
"""One run's /rig/state messages as JSON (as written) and as the 264-byte CDR body of RigState
(4-byte header), compressed by zstd level 1 in 256 KiB chunks: bytes and time (best of 5).

    .venv-test/bin/python scripts/state-encoding-probe.py sim-out/hinf.mcap

The measurement behind a binary /rig/state (docs/study.md, stop 41); needs the test venv's
`mcap` and `zstandard` (tests/interop/requirements.txt)."""
import json, struct, time, sys
import zstandard
from mcap.reader import make_reader

F64 = ["body_accel_front_mps2","body_accel_rear_mps2","bogie_accel_front_mps2","bogie_accel_rear_mps2",
       "lat_stroke_front_m","lat_stroke_rear_m","roll_stroke_front_m","body_roll_rate_radps"]
ARR = ["x_yaw","x_lateral","stroke_velocity_mps","force_demand_n","current_cmd_a","force_cmd_n"]
U64 = ["latency_ns","compute_ns","overruns","skipped_cycles","e2e_errors","bus_lost_frames"]
fmt = "<3Q8d14d6QIBBHII"
assert struct.calcsize(fmt) == 264
js, cdr = [], []
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages(topics=["/rig/state"]):
        d = json.loads(message.data)
        js.append(message.data)
        vals = [d["cycle"], d["t_sensor_ns"], d["t_command_ns"]] + [d[k] if d[k] is not None else float("nan") for k in F64]
        for k in ARR:
            vals += [v if v is not None else float("nan") for v in d[k]]
        vals += [d[k] for k in U64] + [d["failsafe_entries"], d["mode"], d["controller_kind"], d["faults"], d["version"], d["reserved"]]
        cdr.append(b"\x00\x01\x00\x00" + struct.pack(fmt, *vals))
def comp(msgs):
    c = zstandard.ZstdCompressor(level=1)
    blob = b"".join(msgs)
    best = 1e9
    for _ in range(5):
        t0 = time.perf_counter(); out = 0
        for i in range(0, len(blob), 256 * 1024):
            out += len(c.compress(blob[i:i + 256 * 1024]))
        best = min(best, time.perf_counter() - t0)
    return len(blob), out, best
for name, m in (("JSON", js), ("CDR", cdr)):
    raw, out, t = comp(m)
    print(f"{name}: {len(m)} messages, {raw/len(m):.0f} B each, {raw/1e6:.1f} MB raw -> {out/1e6:.2f} MB ({raw/out:.2f}x), zstd-1 {t*1e3:.0f} ms ({raw/t/1e6:.0f} MB/s)")
