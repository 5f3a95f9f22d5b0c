"""Shared fixtures: the repository root, the DBC, and a runner for the Rust helper examples."""

import json
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def cargo_example(name, *args, json_lines=False, package="dbc"):
    """Runs a Rust example of a workspace crate (dbc by default)."""
    out = subprocess.run(
        ["cargo", "run", "--quiet", "-p", package, "--example", name, "--", *args],
        cwd=ROOT, check=True, capture_output=True, text=True,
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
