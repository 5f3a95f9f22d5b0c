"""Shared fixtures: the repository root, the DBC, and a runner for the Rust helper examples."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


_BUILT = False


def binary(path):
    """A workspace binary (`gains`) or example (`examples/mcap_sample`), built once per session.
    One `cargo test --workspace --no-run` for all of them: it builds (and uplifts) the binaries and
    examples as the Rust tests did, so after them it is a no-op. `cargo build` would unify features
    without the dev-dependencies, and `cargo run -p CRATE` with that crate's alone: each is another
    build of the shared dependencies (minutes and a gigabyte, on a fresh checkout)."""
    global _BUILT
    if not _BUILT:
        subprocess.run(["cargo", "test", "--quiet", "--workspace", "--no-run"], cwd=ROOT, check=True)
        # The FMUs' binaries are cdylibs, which test builds do not make; they go beside the
        # binaries, where `plant-emulator export-fmu` and `rig export-fmu` look for them.
        subprocess.run(["cargo", "build", "--quiet", "-p", "vehicle-fmu", "-p", "controller-fmu"], cwd=ROOT, check=True)
        _BUILT = True
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return str(target / "debug" / path)


def cargo_example(name, *args, json_lines=False):
    """Runs an example of a workspace crate (example names are unique across the workspace)."""
    out = subprocess.run(
        [binary(f"examples/{name}"), *args], cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout
    if json_lines:
        return [json.loads(line) for line in out.splitlines() if line.strip()]
    return out


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def dbc_path():
    return ROOT / "dbc" / "railrig.dbc"


@pytest.fixture(scope="session")
def sim_out(tmp_path_factory):
    """One short `rig sim` (13 s, passive, continuous skyhook, nonfragile H-inf): its folder
    (an MCAP per run, report.md, report.html, the SVGs)."""
    out = tmp_path_factory.mktemp("sim")
    subprocess.run(
        [binary("rig"), "sim", "--controllers", "passive,skyhook_continuous,nonfragile_hinf",
         "--duration", "13", "--out", str(out)],
        cwd=ROOT, check=True, capture_output=True, text=True,
    )
    return out
