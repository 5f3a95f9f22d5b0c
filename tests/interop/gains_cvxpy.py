"""The gains LMIs rebuilt from a gain file and solved with CVXPY (an independent modelling layer,
with the Clarabel and SCS backends), for the cross-check test and the benchmark.

The problem is the one `gains` solves: the design model stored in the file, scaled to solver units
(forces in `u_scale` newtons, states in their typical amplitudes `state_scale`), the bounded-real
LMI <= -margin*I and X >= margin*I, minimise gamma. Nonfragile files add the corrected Petersen
blocks (eps*B*H, eps*D*H, X*E', -eps*I, -eps*I).

Usage as a script: python gains_cvxpy.py --bench N FILE...  prints one JSON line per file with
the median wall time of building and solving the problem with CVXPY (Clarabel backend).
"""

import json
import statistics
import sys
import time
import tomllib

import cvxpy as cp
import numpy as np


def load(path):
    with open(path, "rb") as f:
        return tomllib.load(f)


def scaled(g):
    m, s = g["model"], g["synthesis"]
    T = np.diag(s["state_scale"])
    Ti = np.linalg.inv(T)
    u = s["u_scale"]
    p = {
        "A": Ti @ np.array(m["A"]) @ T,
        "B": Ti @ np.array(m["B"]) * u,
        "B1": Ti @ np.array(m["B1"]),
        "C": np.array(m["C"]) @ T,
        "D": np.array(m["D"]) * u,
        "D1": np.array(m["D1"]),
    }
    if "H" in g:
        p["H"] = np.array(g["H"]) / u
        p["E"] = np.array(g["E"]) @ T
    return p


def problem(g):
    p = scaled(g)
    # gamma_min was solved at stage one's margin; `margin` is the final (back-off) stage's.
    delta = g["synthesis"].get("gamma_min_margin", g["synthesis"]["margin"])
    A, B, B1, C, D, D1 = (p[k] for k in ("A", "B", "B1", "C", "D", "D1"))
    n, nw, nz = A.shape[0], B1.shape[1], C.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((B.shape[1], n))
    gamma = cp.Variable()
    psi = A @ X + X @ A.T + B @ Y + Y.T @ B.T
    cxdy = C @ X + D @ Y
    z = np.zeros
    if "H" in p:
        H, E = p["H"], p["E"]
        k, q = H.shape[1], E.shape[0]
        eps = cp.Variable()
        M = cp.bmat([
            [psi, B1, cxdy.T, eps * (B @ H), X @ E.T],
            [B1.T, -gamma * np.eye(nw), D1.T, z((nw, k)), z((nw, q))],
            [cxdy, D1, -gamma * np.eye(nz), eps * (D @ H), z((nz, q))],
            [eps * (B @ H).T, z((k, nw)), eps * (D @ H).T, -eps * np.eye(k), z((k, q))],
            [E @ X, z((q, nw)), z((q, nz)), z((q, k)), -eps * np.eye(q)],
        ])
    else:
        M = cp.bmat([
            [psi, B1, cxdy.T],
            [B1.T, -gamma * np.eye(nw), D1.T],
            [cxdy, D1, -gamma * np.eye(nz)],
        ])
    size = M.shape[0]
    Ms = (M + M.T) / 2
    cons = [Ms << -delta * np.eye(size), X >> delta * np.eye(n)]
    return cp.Problem(cp.Minimize(gamma), cons), gamma, Ms


def solve(g, solver, with_lmi=False):
    """Returns (status, gamma) or, with_lmi, (status, gamma, largest LMI eigenvalue at the point)."""
    prob, gamma, Ms = problem(g)
    if solver == "SCS":
        prob.solve(solver="SCS", eps_abs=1e-10, eps_rel=1e-10, max_iters=500000)
    elif solver == "CLARABEL":
        # The tolerances `gains` gives Clarabel (gains/src/lmi.rs): CVXPY's defaults (1e-8) stop
        # short of the optimum on the ill-conditioned comfort-weighted problems.
        prob.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, max_iter=400)
    else:
        prob.solve(solver=solver)
    if with_lmi:
        return prob.status, float(gamma.value), float(np.linalg.eigvalsh(Ms.value).max())
    return prob.status, float(gamma.value)


def bench(paths, n):
    for path in paths:
        g = load(path)
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            solve(g, "CLARABEL")
            times.append(time.perf_counter() - t0)
        print(json.dumps({"file": path, "median_s": statistics.median(times), "runs": n}))


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "--bench":
        bench(sys.argv[3:], int(sys.argv[2]))
    else:
        print(__doc__)
        sys.exit(2)
