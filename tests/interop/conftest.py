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
    One `cargo build --workspace` for all of them: `cargo run -p CRATE` would rebuild the shared
    dependencies with that crate's feature set alone (minutes, on a fresh checkout)."""
    global _BUILT
    if not _BUILT:
        subprocess.run(["cargo", "build", "--quiet", "--workspace", "--bins", "--examples"], cwd=ROOT, check=True)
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
