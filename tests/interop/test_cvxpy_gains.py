"""The LMIs of `gains`, solved by CVXPY with its Clarabel and SCS backends, give the same minimal
gamma as our Clarabel solve, for regular and nonfragile designs of both subsystems."""

import subprocess

import pytest

import gains_cvxpy
from conftest import ROOT, binary

FILES = ["hinf_yaw.toml", "hinf_lateral.toml", "nonfragile_yaw.toml", "nonfragile_lateral.toml"]


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    out = tmp_path_factory.mktemp("gains")
    subprocess.run(
        [binary("gains"), "regenerate", "--out-dir", str(out)],
        cwd=ROOT, check=True, capture_output=True, text=True,
    )
    return out


@pytest.mark.parametrize("name", FILES)
def test_clarabel_via_cvxpy_matches(fresh, name):
    """Where CVXPY's Clarabel reports an optimum it equals ours to 1e-4. On the comfort-weighted
    problems it can stop "inaccurate" (insufficient progress) above our value: then it must not
    have found a better gamma than ours (no counterexample to our minimum), and must be within
    5e-3 of it (measured: 8e-5, 1.3e-4, 2.4e-3; the regular yaw optimum is also checked against
    the Riccati iteration in gains/tests/comfort.rs, where ours agrees to 1.3e-5)."""
    g = gains_cvxpy.load(fresh / name)
    status, gamma = gains_cvxpy.solve(g, "CLARABEL")
    rel = abs(gamma - g["gamma_min"]) / g["gamma_min"]
    print(f"{name}: ours {g['gamma_min']:.9f}, cvxpy/clarabel {gamma:.9f} ({status}), rel {rel:.2e}")
    if status == "optimal":
        assert rel < 1e-4
    else:
        assert status == "optimal_inaccurate"
        assert gamma >= g["gamma_min"] * (1 - 1e-4) and rel < 5e-3


@pytest.mark.parametrize("name", FILES)
def test_scs_via_cvxpy_agrees_or_is_infeasible(fresh, name):
    """SCS, a first-order solver with no code in common with Clarabel. Where it reports an
    accurate optimum, it must match ours; where the optimum is approached only with unbounded
    gains (the yaw designs) it stops "inaccurate" at a point that violates the LMI -- so it is no
    counterexample to our minimum (a feasible point with a smaller gamma), and the test checks
    exactly that."""
    g = gains_cvxpy.load(fresh / name)
    status, gamma, lmi_max = gains_cvxpy.solve(g, "SCS", with_lmi=True)
    rel = abs(gamma - g["gamma_min"]) / g["gamma_min"]
    print(f"{name}: ours {g['gamma_min']:.9f}, cvxpy/scs {gamma:.9f} ({status}), rel {rel:.2e}, LMI max eig {lmi_max:.2e}")
    if status == "optimal":
        assert rel < 1e-4
    else:
        assert status == "optimal_inaccurate"
        margin = g["synthesis"].get("gamma_min_margin", g["synthesis"]["margin"])
        counterexample = gamma < g["gamma_min"] * (1 - 1e-4) and lmi_max <= -margin
        assert not counterexample and lmi_max > -margin
