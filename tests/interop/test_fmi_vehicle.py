"""railrig's vehicle as an FMU, checked by FMPy and played back through our own importer.

- `plant-emulator export-fmu` writes an FMU that FMPy validates without a problem.
- FMPy's fixed-step run of it, with constant inputs, equals the native plant stepped with the
  same commands (every output at every millisecond, to 1e-9 relative): the FMU is the native
  model, not an approximation of it.
- `rig sim --plant fmu:… --fmu-map …`, run from another working directory, gives the report of
  `rig sim` on the native plant: the importer, the map and the emulator's plant boundary add
  nothing to the figures.
- A map naming a variable the FMU lacks is refused with exit 2, the key and the nearest names.
"""

import csv
import io
import json
import subprocess

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from conftest import ROOT, binary

RUN = {"speed_m_per_s": 70.0, "track": "high", "track_seed": 3, "noise_seed": 4, "duration_s": 2.0}


@pytest.fixture(scope="module", params=["semi-active", "active"])
def exported(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu") / f"railrig-vehicle-{request.param}.fmu"
    subprocess.run([binary("plant-emulator"), "export-fmu", "--out", str(out), "--actuator", request.param,
                    "--vehicle", str(ROOT / "plant-emulator/vehicles/default.toml")], cwd="/", check=True,
                   capture_output=True, text=True)
    assert out.with_suffix(".map.toml").is_file(), "no map beside the FMU"
    return request.param, out


def test_fmpy_validates_the_exported_fmu(exported):
    _, fmu = exported
    assert validate_fmu(str(fmu)) == []


def native(actuator, commands, ticks):
    out = subprocess.run([binary("examples/native_trace"), actuator, repr(commands[0]), repr(commands[1]),
                          repr(RUN["speed_m_per_s"]), RUN["track"], str(RUN["track_seed"]), str(RUN["noise_seed"]),
                          repr(RUN["duration_s"]), str(ticks)], check=True, capture_output=True, text=True).stdout
    rows = list(csv.reader(io.StringIO(out)))
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def test_fmpy_run_equals_the_native_plant(exported):
    actuator, fmu = exported
    if actuator == "semi-active":
        inputs, commands = {"damper_current_front_a": 1.25, "damper_current_rear_a": 0.5}, (1.25, 0.5)
    else:
        inputs, commands = {"actuator_force_front_n": 800.0, "actuator_force_rear_n": -400.0}, (800.0, -400.0)
    res = simulate_fmu(str(fmu), stop_time=RUN["duration_s"], output_interval=1e-3, fmi_type="CoSimulation",
                       start_values={**RUN, **inputs})
    ref = native(actuator, commands, 2000)
    assert len(res["time"]) == len(ref["time"]) == 2001
    names = [n for n in res.dtype.names if n != "time"]
    assert len(names) == 29, names
    for name in names:
        x, y = np.asarray(res[name], dtype=float), ref[name]
        scale = np.maximum(np.abs(x), np.abs(y))
        err = np.where(scale > 0, np.abs(x - y) / np.where(scale > 0, scale, 1), 0)
        k = int(np.argmax(err))
        assert err[k] <= 1e-9, f"{name} at t = {ref['time'][k]}: FMPy {x[k]!r}, native {y[k]!r}"
    # The run did something: the car body moved and the commands reached the actuators.
    assert np.max(np.abs(ref["body_lateral_accel_mps2"])) > 0.05
    if actuator == "semi-active":
        assert abs(ref["damper_current_measured_front_a"][-1] - 1.25) < 0.05


def rig_sim(tmp, out, *extra):
    r = subprocess.run([binary("rig"), "sim", "--controllers", "passive,skyhook_continuous,nonfragile_hinf",
                        "--duration", "13", "--config", str(ROOT / "rig/config/default.toml"),
                        "--vehicle", str(ROOT / "plant-emulator/vehicles/default.toml"), "--out", str(out), *extra],
                       cwd=tmp, capture_output=True, text=True)
    return r


def without_files(report):
    """The report without its file names and its provenance (which names the plant and the
    command line, and so differs between a native and an FMU run by design)."""
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k not in ("file", "provenance")}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x
    return strip(report)


def test_rig_sim_on_the_vehicle_fmu_equals_the_native_plant(exported, tmp_path):
    actuator, fmu = exported
    if actuator != "semi-active":
        pytest.skip("one actuator is enough for the round trip; the FMPy comparison covers the other")
    a = rig_sim(tmp_path, tmp_path / "native")
    assert a.returncode == 0, a.stderr
    b = rig_sim(tmp_path, tmp_path / "fmu", "--plant", f"fmu:{fmu}", "--fmu-map", str(fmu.with_suffix(".map.toml")))
    assert b.returncode == 0, b.stderr
    ra = json.loads((tmp_path / "native" / "report.json").read_text())
    rb = json.loads((tmp_path / "fmu" / "report.json").read_text())
    assert without_files(ra) == without_files(rb)
    # The provenance says which plant played the vehicle, and only that differs in the runs' setup.
    pa, pb = ra["provenance"], rb["provenance"]
    assert pa["plant"] == "17-DOF" and pb["plant"] == f"fmu:{fmu}", (pa["plant"], pb["plant"])
    same = lambda p: {k: v for k, v in p.items() if k not in ("plant", "command")}
    assert same(pa) == same(pb)
    # The same table, line for line, but for the wall-time line.
    table = lambda out: [l for l in out.splitlines() if l.startswith("|")]
    assert table(a.stdout) == table(b.stdout) and len(table(a.stdout)) >= 8


def test_a_map_with_an_unknown_variable_is_refused(exported, tmp_path):
    actuator, fmu = exported
    if actuator != "semi-active":
        pytest.skip("the map check does not depend on the actuator")
    text = fmu.with_suffix(".map.toml").read_text().replace('lat_stroke_rear_m = "lat_stroke_rear_m"',
                                                            'lat_stroke_rear_m = "lat_stroke_rear"')
    bad = tmp_path / "bad.map.toml"
    bad.write_text(text)
    r = rig_sim(tmp_path, tmp_path / "out", "--plant", f"fmu:{fmu}", "--fmu-map", str(bad))
    assert r.returncode == 2, r
    assert f'{bad}: [sensors].lat_stroke_rear_m: the FMU has no variable "lat_stroke_rear" (nearest it has: lat_stroke_rear_m' in r.stderr, r.stderr
    # The same map against a force-commanded run: the commands are the other kind's.
    r = rig_sim(tmp_path, tmp_path / "out2", "--plant", f"fmu:{fmu}", "--fmu-map", str(fmu.with_suffix(".map.toml")),
                "--actuator", "active")
    assert r.returncode == 2, r
    assert "[commands]" in r.stderr and "the map is for the other actuator kind" in r.stderr, r.stderr
    r = subprocess.run([binary("plant-emulator"), "run", "--fmu", str(fmu), "--map", str(bad), "--bus", "mem:check",
                        "--check", "--vehicle", str(ROOT / "plant-emulator/vehicles/default.toml")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "lat_stroke_rear" in r.stderr, r


def test_rig_study_on_the_vehicle_fmu_equals_the_native_plant(exported, tmp_path):
    actuator, fmu = exported
    if actuator != "semi-active":
        pytest.skip("one actuator is enough for the study; the FMPy comparison covers the other")
    base = (f'config = "{ROOT}/rig/config/default.toml"\nvehicle = "{ROOT}/plant-emulator/vehicles/default.toml"\n'
            'duration_s = 13\ncontrollers = ["passive", "nonfragile_hinf"]\ntracks = ["low"]\nseeds = [1, 2]\n')
    figures = {}
    for name, extra in [("native", ""), ("fmu", f'fmu = "{fmu}"\nfmu_map = "{fmu.with_suffix(".map.toml")}"\n')]:
        spec = tmp_path / f"{name}.toml"
        spec.write_text(base + extra)
        r = subprocess.run([binary("rig"), "study", str(spec), "--out", str(tmp_path / name)], cwd=tmp_path,
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        runs = sorted((tmp_path / name / "runs").glob("*.json"))
        assert len(runs) == 4, runs
        figures[name] = {p.name: {k: v for k, v in json.loads(p.read_text()).items()
                                  if k in ("lateral_rms_mps2", "max_lateral_mps2", "sperling", "failsafe_entries",
                                           "faults", "hunting")} for p in runs}
    assert figures["native"] == figures["fmu"]
    assert all(f["lateral_rms_mps2"] > 0.05 for f in figures["fmu"].values()), figures["fmu"]
