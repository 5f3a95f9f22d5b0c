"""The FMU importer against FMPy on the Modelica Association's Reference FMUs.

Every co-simulation Reference FMU (FMI 2.0 and 3.0) is stepped by `plant-emulator fmu-trace` and
by FMPy's fixed-step master at the same communication step; every numeric output must agree at
every communication point to 1e-9 relative. The same is done on copies to which the test adds what
real exporters (SIMPACK, Dymola, Simulink) write and this importer must skip: unit definitions,
`unit`, `displayUnit`, `quantity`, `nominal`, `relativeQuantity`, `unbounded`, vendor
annotations, FMI 2.0's `canHandleMultipleSetPerTimeInstant`. FMPy validates each copy first, so a
copy is a standard-valid FMU.

The Reference FMUs are third-party test data beside the repository (`../shared/fmu/reference/`,
or the folder `RAILRIG_FMU_REFERENCE` names); without them the test fails rather than skips.
"""

import csv
import io
import os
import pathlib
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import ROOT, binary


def reference_dir():
    for candidate in (os.environ.get("RAILRIG_FMU_REFERENCE"), ROOT.parent / "shared" / "fmu" / "reference",
                      pathlib.Path("/work/shared/fmu/reference")):
        if candidate and (pathlib.Path(candidate) / "fmi3").is_dir():
            return pathlib.Path(candidate)
    raise AssertionError("the Reference FMUs are not found: set RAILRIG_FMU_REFERENCE to their folder "
                         "(fmi2/ and fmi3/ inside; ../shared/fmu/reference/ by default)")


REFERENCE = reference_dir()
FMUS = sorted(REFERENCE.glob("fmi*/*.fmu"))


def experiment(md):
    """Start, stop and communication step: the FMU's default experiment, shortened for the long
    ones (Roberts' 1e8 s is for model exchange), 200 points when it gives no step."""
    de = md.defaultExperiment
    start = float(de.startTime) if de and de.startTime is not None else 0.0
    stop = float(de.stopTime) if de and de.stopTime is not None else start + 1.0
    if stop - start > 100.0:
        stop = start + 1.0
    step = float(de.stepSize) if de and de.stepSize is not None else (stop - start) / 200.0
    return start, stop, step


def ours(path, start, stop, step):
    out = subprocess.run([binary("plant-emulator"), "fmu-trace", str(path), "--start", repr(start), "--stop",
                          repr(stop), "--step", repr(step)], cwd="/", capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    rows = list(csv.reader(io.StringIO(out.stdout)))
    header, data = rows[0], np.array([[float(x) for x in r] for r in rows[1:]])
    return {name: data[:, i] for i, name in enumerate(header)}


def fmpy_columns(path, start, stop, step, names):
    """FMPy's result, array outputs flattened to `name[i]` like ours."""
    md = read_model_description(str(path))
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type not in ("String", "Binary", "Clock")]
    res = simulate_fmu(str(path), start_time=start, stop_time=stop, output_interval=step, fmi_type="CoSimulation",
                       output=outputs)
    cols = {"time": np.asarray(res["time"], dtype=float)}
    for name in outputs:
        x = np.asarray(res[name]).astype(float)
        if x.ndim == 1:
            cols[name] = x
        else:
            for i in range(x.shape[1]):
                cols[f"{name}[{i}]"] = x[:, i]
    missing = set(names) - set(cols)
    assert not missing, f"FMPy has no {missing}"
    return cols


def assert_same(path, a, b):
    assert set(a) == set(b), (set(a) ^ set(b))
    n = len(a["time"])
    assert n == len(b["time"]) and n >= 2, f"{path.name}: {n} rows here, {len(b['time'])} in FMPy"
    worst = 0.0
    for name in a:
        x, y = a[name], b[name]
        scale = np.maximum(np.abs(x), np.abs(y))
        err = np.where(scale > 0, np.abs(x - y) / np.where(scale > 0, scale, 1.0), 0.0)
        k = int(np.argmax(err))
        assert err[k] <= 1e-9, f"{path.name}: {name} differs at t = {a['time'][k]}: {x[k]!r} here, {y[k]!r} in FMPy"
        worst = max(worst, float(err[k]))
    return worst


def cosim(path):
    return read_model_description(str(path)).coSimulation is not None


@pytest.mark.parametrize("path", FMUS, ids=lambda p: f"{p.parent.name}-{p.stem}")
def test_reference_fmu_matches_fmpy(path):
    assert validate_fmu(str(path)) == [], "FMPy itself rejects the reference FMU"
    md = read_model_description(str(path))
    if md.coSimulation is None:
        # Clocks (FMI 3.0 scheduled execution): not a plant, refused with the reason.
        out = subprocess.run([binary("plant-emulator"), "fmu-trace", str(path), "--step", "0.1"], capture_output=True,
                             text=True)
        assert out.returncode == 2, out
        assert "cannot be a co-simulation plant: it has scheduled execution only" in out.stderr, out.stderr
        return
    start, stop, step = experiment(md)
    a = ours(path, start, stop, step)
    b = fmpy_columns(path, start, stop, step, a.keys())
    assert_same(path, a, b)


def with_exporter_extras(src, dst):
    """A copy of `src` whose modelDescription.xml has what real exporters write."""
    with zipfile.ZipFile(src) as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    v3 = root.get("fmiVersion").startswith("3")
    # Unit definitions go after the interface elements and before TypeDefinitions / LogCategories.
    # (Names of their own: BouncingBall defines units already.)
    units = root.find("UnitDefinitions")
    if units is None:
        units = ET.Element("UnitDefinitions")
        kids = list(root)
        after = max(i for i, k in enumerate(kids) if k.tag in ("ModelExchange", "CoSimulation", "ScheduledExecution"))
        root.insert(after + 1, units)
    unit = ET.SubElement(units, "Unit", name="exporterLength")
    ET.SubElement(unit, "BaseUnit", m="1")
    ET.SubElement(unit, "DisplayUnit", name="exporterMillimetre", factor="1000")
    if v3:
        floats = [e for e in root.find("ModelVariables") if e.tag == "Float64"]
        for e in floats:
            e.set("quantity", "Length")
            if e.get("declaredType") is None and e.find("Alias") is None:
                e.set("unit", "exporterLength")
                e.set("displayUnit", "exporterMillimetre")
            e.set("relativeQuantity", "false")
            e.set("unbounded", "false")
            if e.get("nominal") is None and e.get("causality") != "independent":
                e.set("nominal", "1")
        ann = ET.SubElement(root, "Annotations")
        ET.SubElement(ann, "Annotation", type="com.example.exporter").text = "tool-specific data"
    else:
        for sv in root.find("ModelVariables"):
            sv.set("canHandleMultipleSetPerTimeInstant", "true") if sv.get("causality") == "input" else None
            real = sv.find("Real")
            if real is not None:
                real.set("quantity", "Length")
                if real.get("declaredType") is None:
                    real.set("unit", "exporterLength")
                    real.set("displayUnit", "exporterMillimetre")
                real.set("relativeQuantity", "false")
                real.set("unbounded", "false")
                real.set("nominal", "1")
        vendor = ET.Element("VendorAnnotations")
        ET.SubElement(vendor, "Tool", name="com.example.exporter").append(ET.Element("anything"))
        kids = list(root)
        root.insert([k.tag for k in kids].index("ModelVariables"), vendor)
    entries["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data)
    return dst


@pytest.mark.parametrize("path", [p for p in FMUS if cosim(p)], ids=lambda p: f"{p.parent.name}-{p.stem}")
def test_exporter_attributes_are_skipped(path, tmp_path):
    copy = with_exporter_extras(path, tmp_path / path.name)
    assert validate_fmu(str(copy)) == [], "the copy is not a valid FMU"
    start, stop, step = experiment(read_model_description(str(path)))
    a = ours(copy, start, stop, step)
    assert_same(copy, a, fmpy_columns(copy, start, stop, step, a.keys()))
    original = ours(path, start, stop, step)
    for name in original:
        assert np.array_equal(a[name], original[name]), f"{name} changed with attributes the importer must skip"
