"""railrig's controller as an FMU (`rig export-fmu`), coupled with the vehicle FMU by a master
loop in Python with FMPy (`fmi_master.py`), reproduces `rig sim`.

- FMPy validates the controller FMU without a problem, for both actuator kinds.
- The coupled FMUs give, tick for tick, the car-body motion and the commands `rig sim` records
  for the same law on the same track (`/plant/body` of its MCAP, read by the official reader):
  the FMU is the daemon's control cycle, frames and quantisation included, not a copy of it.
- The nonfragile H-inf row of the report made from the master's record equals `rig sim`'s
  (maximum, r.m.s., Sperling of every motion, to 1e-6 relative), and numpy's maximum and
  r.m.s. of the record equal the report's.
- The FMU refuses what would make a second cycle at one instant (an input set after the
  outputs of that instant were read) and a configuration it cannot run, with a message.
"""

import json
import subprocess

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from mcap.writer import Writer
from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic

import fmi_master
import rigmcap
from conftest import ROOT, binary

CONFIG = str(ROOT / "rig/config/default.toml")
VEHICLE = str(ROOT / "plant-emulator/vehicles/default.toml")
DURATION_S = 13.0


def export(tmp, actuator):
    c = tmp / f"controller-{actuator}.fmu"
    v = tmp / f"vehicle-{actuator}.fmu"
    r = subprocess.run([binary("rig"), "export-fmu", "--config", CONFIG, "--controller", "nonfragile_hinf",
                        "--actuator", actuator, "--out", str(c)], cwd="/", capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"wrote {c}: FMI 3.0 co-simulation, controller nonfragile_hinf, 1000 Hz" in r.stdout, r.stdout
    subprocess.run([binary("plant-emulator"), "export-fmu", "--out", str(v), "--actuator", actuator,
                    "--vehicle", VEHICLE], cwd="/", check=True, capture_output=True, text=True)
    return v, c


@pytest.fixture(scope="module", params=["semi-active", "active"])
def case(request, tmp_path_factory):
    """The two FMUs of one actuator kind and `rig sim`'s nonfragile H-inf run with it."""
    actuator = request.param
    tmp = tmp_path_factory.mktemp(f"fmi-{actuator}")
    v, c = export(tmp, actuator)
    sim = tmp / "sim"
    subprocess.run([binary("rig"), "sim", "--controllers", "nonfragile_hinf", "--actuator", actuator,
                    "--duration", repr(DURATION_S), "--config", CONFIG, "--vehicle", VEHICLE, "--out", str(sim)],
                   cwd=tmp, check=True, capture_output=True, text=True)
    return actuator, v, c, sim


def test_fmpy_validates_the_controller_fmu(case):
    _, _, c, _ = case
    assert validate_fmu(str(c)) == []
    md = read_model_description(str(c))
    names = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [
        "body_accel_front_mps2", "bogie_accel_front_mps2", "lat_stroke_front_m", "roll_stroke_front_m",
        "body_accel_rear_mps2", "bogie_accel_rear_mps2", "lat_stroke_rear_m", "body_roll_rate_radps"]
    assert {"mode", "faults", "force_demand_front_n", "force_demand_rear_n"} <= set(names)


FIELDS = ["lateral_mps2", "front_mps2", "rear_mps2", "yaw_radps2", "roll_radps2"]


def sim_record(sim):
    rows = [d for _, d in rigmcap.topic(str(sim / "nonfragile_hinf.mcap"), "/plant/body")]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def write_run(sim, rec, commands, path, active):
    """The master's record as a `rig sim` run file: the sim run's schema and metadata, every
    tick's sample encoded by mcap-ros2-support from the schema text."""
    with open(sim / "nonfragile_hinf.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schema = next(s for s in summary.schemas.values() if s.name == "railrig/msg/PlantSample")
        meta = next(m.metadata for m in reader.iter_metadata() if m.name == "railrig.sim")
    encode = serialize_dynamic(schema.name, schema.data.decode())[schema.name]
    meta = dict(meta, controller="fmpy_master")
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(name=schema.name, encoding=schema.encoding, data=schema.data)
        cid = w.register_channel(topic="/plant/body", message_encoding="cdr", schema_id=sid)
        w.add_metadata("railrig.sim", meta)
        truth = [rec[n] for n in fmi_master.TRUTH]
        cur = [np.zeros_like(rec[commands[0]]), np.zeros_like(rec[commands[0]])] if active else [rec[n] for n in commands]
        for k in range(len(truth[0])):
            msg = {name: float(col[k]) for name, col in zip(FIELDS, truth)}
            msg.update(current_front_a=float(cur[0][k]), current_rear_a=float(cur[1][k]), failsafe=False)
            w.add_message(cid, log_time=k * 1_000_000, publish_time=k * 1_000_000, data=encode(msg))
        w.finish()


def test_the_coupled_fmus_reproduce_rig_sim(case, tmp_path):
    actuator, v, c, sim = case
    active = actuator == "active"
    rec = fmi_master.run(str(v), str(c), DURATION_S, {"duration_s": DURATION_S})
    ref = sim_record(sim)
    n = int(DURATION_S * 1000)
    assert len(ref["lateral_mps2"]) == len(rec["mode"]) == n
    assert not ref["failsafe"].any()
    # Tick for tick: the truth channels and, for the MR dampers, the currents applied.
    for field, name in zip(FIELDS, fmi_master.TRUTH):
        x, y = rec[name], ref[field]
        scale = np.maximum(np.maximum(np.abs(x), np.abs(y)), 1e-300)
        err = np.abs(x - y) / scale
        k = int(np.argmax(err))
        assert err[k] <= 1e-9, f"{field} at tick {k}: master {x[k]!r}, rig sim {y[k]!r}"
    commands = ["actuator_force_front_n", "actuator_force_rear_n"] if active else ["damper_current_front_a",
                                                                                  "damper_current_rear_a"]
    if not active:
        assert np.array_equal(rec[commands[0]], ref["current_front_a"])
        assert np.array_equal(rec[commands[1]], ref["current_rear_a"])
    # The law acted: warm-up in Passive (mode 1), then Active (2) to the end, never fail-safe;
    # the commands vary.
    assert rec["mode"][0] == 1 and rec["mode"][-1] == 2 and not (rec["mode"] == 3).any()
    assert np.std(rec[commands[0]][2000:]) > (1e-3 if not active else 1.0)

    # The report of the master's record: the same row as rig sim's.
    run = tmp_path / "fmpy_master.mcap"
    write_run(sim, rec, commands, run, active)
    out = tmp_path / "report"
    r = subprocess.run([binary("rig"), "report", str(sim / "nonfragile_hinf.mcap"), str(run), "--out", str(out),
                        "--gains", str(ROOT / ("gains/active" if active else "gains/default"))],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    runs = {x["controller"]: x for x in json.loads((out / "report.json").read_text())["runs"]}
    a, b = runs["nonfragile_hinf"], runs["fmpy_master"]
    sim_rows = json.loads((sim / "report.json").read_text())["runs"]
    assert sim_rows[0]["motions"] == a["motions"]
    for ma, mb in zip(a["motions"], b["motions"]):
        for fig in ("max_abs", "rms", "sperling"):
            assert mb[fig] == pytest.approx(ma[fig], rel=1e-6, abs=0), (ma["motion"], fig, ma[fig], mb[fig])
    # numpy's figures of the master's record (after the report's settling time) against the report's.
    settle = int(json.loads((out / "report.json").read_text())["settle_s"] * 1000)
    for m, name in zip(b["motions"], ["body_lateral_accel_mps2", "body_yaw_accel_radps2", "body_roll_accel_radps2"]):
        x = rec[name][settle:]
        assert m["motion"] in name
        assert np.max(np.abs(x)) == pytest.approx(m["max_abs"], rel=1e-12)
        assert np.sqrt(np.mean(x * x)) == pytest.approx(m["rms"], rel=1e-9)


def slave(path):
    md = read_model_description(str(path))
    s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="c")
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    return md, s


def test_an_input_after_the_cycle_of_its_instant_is_refused(tmp_path):
    _, c = export(tmp_path, "semi-active")
    md, s = slave(c)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.setFloat64([vr["body_accel_front_mps2"]], [0.1])
    first = s.getFloat64([vr["damper_current_front_a"]])
    with pytest.raises(Exception, match="fmi3SetFloat64"):
        s.setFloat64([vr["body_accel_front_mps2"]], [0.2])
    # The next instant takes inputs again; a step that is not a whole number of periods is refused.
    s.doStep(0.0, 1e-3)
    s.setFloat64([vr["body_accel_front_mps2"]], [0.2])
    assert s.getFloat64([vr["damper_current_front_a"]]) == first  # still warm-up: passive current
    with pytest.raises(Exception, match="fmi3DoStep"):
        s.doStep(1e-3, 1.5e-3)
    s.terminate()
    s.freeInstance()


def test_a_configuration_that_does_not_load_is_refused_with_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "rig/config/default.toml").read_text().replace("rate_hz = 1000.0", "rate_hz = -5.0"))
    r = subprocess.run([binary("rig"), "export-fmu", "--config", str(bad), "--out", str(tmp_path / "x.fmu")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r
    assert "rate_hz" in r.stderr and str(bad) in r.stderr, r.stderr
    assert not (tmp_path / "x.fmu").exists()
