"""The LMIs of `gains`, solved by CVXPY with its Clarabel and SCS backends, give the same minimal
gamma as our Clarabel solve, for regular and nonfragile designs of both subsystems; the mixed
H2/H-inf stage of the checked-in semi-active set gives the same H2 bound, and the stored gains'
H2 norms agree with SciPy's Lyapunov solver and lie above SciPy's LQ optimum."""

import json
import subprocess

import numpy as np
import pytest

import gains_cvxpy
from conftest import ROOT, binary, cargo_example

FILES = ["hinf_yaw.toml", "hinf_lateral.toml", "nonfragile_yaw.toml", "nonfragile_lateral.toml"]


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """Gain-bound designs at rho = 3e-4 (Sperling, class 1.5 x radius), where stage one's
    minimum is reliable (gains/tests/comfort.rs checks it against the Riccati iteration). The
    checked-in mixed set sits at rho = 3e-5, in the cheap-control regime where an interior-point
    solve (ours or CVXPY's) stops short of the infimum; its gamma_min is only the reference of
    its certified gamma, and its H2 stage is checked below. The track shaping is fitted at the
    vehicle file's run speed (83.333333 m/s), the command line's default and what `gains
    regenerate` fits: these solves are ill-conditioned enough that at 300 km/h exactly the
    nonfragile yaw stage one lands at 19.865 and CVXPY stops "inaccurate" at 20.830 (measured), against 20.402 / 20.451 here."""
    out = tmp_path_factory.mktemp("gains")
    vehicle = str(ROOT / "plant-emulator/vehicles/default.toml")
    for name in FILES:
        kind, sub = name.removesuffix(".toml").split("_")
        args = ["--kind", "nonfragile", "--h-radius", "1.5"] if kind == "nonfragile" else ["--kind", "hinf"]
        subprocess.run(
            [binary("gains"), "design", "--vehicle", vehicle, "--subsystem", sub, "--comfort", "sperling",
             "--rho", "3e-4", *args, "--out", str(out / name)],
            cwd=ROOT, check=True, capture_output=True, text=True,
        )
    return out


@pytest.fixture(scope="module")
def checked_in(tmp_path_factory):
    """The semi-active set as `gains regenerate` writes it (the mixed H2/H-inf recipe)."""
    out = tmp_path_factory.mktemp("gains-default")
    subprocess.run(
        [binary("gains"), "regenerate", "--out-dir", str(out)],
        cwd=ROOT, check=True, capture_output=True, text=True,
    )
    return out


@pytest.mark.parametrize("name", FILES)
def test_h2_stage_via_cvxpy_matches(checked_in, name):
    """CVXPY's Clarabel, on the H2 stage rebuilt from the file at its gamma, finds the same bound
    (measured: rel 1e-9 .. 7.5e-4; the largest, regular yaw, is CVXPY lower); SciPy's Lyapunov
    solver gives the stored gain's H2 norm (the file's Gramian figure) and SciPy's Riccati
    solver an LQ optimum no larger."""
    g = gains_cvxpy.load(checked_in / name)
    assert g["synthesis"]["objective"] == "h2"
    status, bound = gains_cvxpy.solve_h2(g)
    rel = abs(bound - g["h2_bound"]) / g["h2_bound"]
    norm, lq = gains_cvxpy.h2_figures(g)
    print(f"{name}: bound ours {g['h2_bound']:.6f}, cvxpy/clarabel {bound:.6f} ({status}), rel {rel:.1e}; "
          f"H2 scipy {norm:.6f}, file {g['verification']['h2_norm']:.6f}, scipy LQ {lq:.6f}")
    assert status in ("optimal", "optimal_inaccurate") and rel < 2e-3
    assert abs(norm - g["verification"]["h2_norm"]) <= 1e-6 * norm
    assert norm <= g["h2_bound"] * (1 + 1e-9) and lq <= norm * (1 + 1e-9)


# The nonfragile yaw problem was a strict expected failure here until our solves ran OpenBLAS on
# one thread: under its default two threads our stage one stopped at gamma_min 19.4178, 3.8 %
# above a feasible point CVXPY found (18.6822). On one thread it reaches 18.8416, and CVXPY stops
# "inaccurate" above it (18.9313): no counterexample (docs/gains.md, "Certificates").
@pytest.mark.parametrize("name", FILES)
def test_clarabel_via_cvxpy_matches(fresh, name):
    """Where CVXPY's Clarabel reports an optimum it equals ours to 1e-4. On the comfort-weighted
    problems it can stop "inaccurate" (insufficient progress): then it must not have found a
    better gamma than ours (no counterexample to our minimum), and must be within 5e-3 of it.
    Both solves run Clarabel with equilibration off, as gains/src/lmi.rs does (measured: the
    regular designs match to 1.4e-10 and 2e-12, nonfragile lateral to 2.1e-6)."""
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


@pytest.mark.parametrize("name", FILES)
def test_our_conic_problem_is_cvxpys_up_to_variable_order(name):
    """Stage one of each checked-in file, as our `lmi::assemble` builds it, is the very conic
    problem CVXPY's canonicalisation builds from the paper's LMI: the same cones, the same
    right-hand side in the same order, and every column of CVXPY's constraint matrix one of ours
    (exactly, to 1e-12 of its size) — only the order of the variables differs (CVXPY puts
    gamma first and X by rows). So a difference in Clarabel's iterations between the two is the
    variable order's alone (docs/gains.md, "Design time beside CVXPY")."""
    path = ROOT / "gains/default" / name
    ours = json.loads(cargo_example("lmi_problem", str(path)))
    a = np.zeros((ours["m"], ours["n"]))
    for j in range(ours["n"]):
        for k in range(ours["colptr"][j], ours["colptr"][j + 1]):
            a[ours["rowval"][k], j] = ours["nzval"][k]
    a_cvx, b_cvx, c_cvx, psd = gains_cvxpy.conic_data(gains_cvxpy.load(path))
    assert [n for kind, n in ours["cones"] if kind == "psd"] == psd
    assert all(kind == "psd" for kind, _ in ours["cones"]), "stage one has PSD cones only"
    assert a.shape == a_cvx.shape and np.count_nonzero(a) == np.count_nonzero(a_cvx)
    np.testing.assert_allclose(np.array(ours["b"]), b_cvx, rtol=0, atol=1e-12 * np.abs(b_cvx).max())
    perm = gains_cvxpy.column_permutation(a, np.array(ours["q"]), a_cvx, c_cvx)
    assert perm is not None, f"{name}: a column of CVXPY's problem is none of ours"
    assert sorted(perm) == list(range(ours["n"]))
    assert perm != list(range(ours["n"])), "the orders differ (gamma is CVXPY's first variable)"
