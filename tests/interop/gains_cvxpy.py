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


def problem(g, h2=False):
    """Stage one (minimise gamma) or, h2, the mixed H2/H-inf stage: gamma fixed at the file's,
    minimise tr Z with Z >= gamma (CX + DY) X^-1 (CX + DY)' and gamma (AX + XA' + BY + Y'B') +
    B1 B1' < 0 on the same X (gains/src/lmi.rs, h2_matrices). A file whose gain the H2 descent
    moved (`synthesis.h2_descent`) or the body-velocity derating scaled
    (`synthesis.body_velocity_scale`) is certified with its gain fixed: Y = K_s X, K_s the file's
    gain in solver units, and only X, eps and Z sought (gains/src/lmi.rs, solve_at_gain)."""
    p = scaled(g)
    # gamma_min was solved at stage one's margin; `margin` is the final (back-off) stage's.
    delta = g["synthesis"]["margin"] if h2 else g["synthesis"].get("gamma_min_margin", g["synthesis"]["margin"])
    A, B, B1, C, D, D1 = (p[k] for k in ("A", "B", "B1", "C", "D", "D1"))
    n, nw, nz = A.shape[0], B1.shape[1], C.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    if h2 and (g["synthesis"].get("h2_descent", False) or "body_velocity_scale" in g["synthesis"]):
        s = g["synthesis"]
        Ks = np.array(g["K"]) @ np.diag(s["state_scale"]) / s["u_scale"]
        Y = Ks @ X
    else:
        Y = cp.Variable((B.shape[1], n))
    gamma = g["gamma"] if h2 else cp.Variable()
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
    if not h2:
        return cp.Problem(cp.Minimize(gamma), cons), gamma, Ms
    Z = cp.Variable((nz, nz), symmetric=True)
    L = gamma * psi + B1 @ B1.T
    G = cp.bmat([[Z, gamma * cxdy], [gamma * cxdy.T, gamma * X]])
    cons += [(L + L.T) / 2 << -delta * np.eye(n), (G + G.T) / 2 >> 0]
    return cp.Problem(cp.Minimize(cp.trace(Z)), cons), Z, Ms


def solve_h2(g, solver="CLARABEL"):
    """The mixed stage's bound sqrt(tr Z) at the file's gamma (at the file's gain, after an H2
    descent): (status, bound)."""
    prob, Z, _ = problem(g, h2=True)
    if solver == "CLARABEL":
        prob.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, max_iter=400, equilibrate_enable=False)
    else:
        prob.solve(solver=solver, eps_abs=1e-9, eps_rel=1e-9, max_iters=500000)
    return prob.status, float(np.sqrt(max(np.trace(Z.value), 0.0)))


def solve(g, solver, with_lmi=False):
    """Returns (status, gamma) or, with_lmi, (status, gamma, largest LMI eigenvalue at the point)."""
    prob, gamma, Ms = problem(g)
    if solver == "SCS":
        prob.solve(solver="SCS", eps_abs=1e-10, eps_rel=1e-10, max_iters=500000)
    elif solver == "CLARABEL":
        # The tolerances `gains` gives Clarabel (gains/src/lmi.rs): CVXPY's defaults (1e-8) stop
        # short of the optimum on the ill-conditioned comfort-weighted problems.
        prob.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, max_iter=400, equilibrate_enable=False)
    else:
        prob.solve(solver=solver)
    if with_lmi:
        return prob.status, float(gamma.value), float(np.linalg.eigvalsh(Ms.value).max())
    return prob.status, float(gamma.value)


def h2_figures(g):
    """The stored gain's closed-loop H2 norm by SciPy's Lyapunov solver, and the LQ optimum of
    the stored model by SciPy's Riccati solver (physical units; D1 = 0)."""
    import scipy.linalg as sl
    m = g["model"]
    A, B, B1, C, D = (np.array(m[k]) for k in ("A", "B", "B1", "C", "D"))
    K = np.array(g["K"])
    Acl, Ccl = A + B @ K, C + D @ K
    W = sl.solve_continuous_lyapunov(Acl, -B1 @ B1.T)
    norm = float(np.sqrt(np.trace(Ccl @ W @ Ccl.T)))
    R, N = D.T @ D, C.T @ D
    P = sl.solve_continuous_are(A, B, C.T @ C, R, s=N)
    Klq = -np.linalg.solve(R, B.T @ P + N.T)
    Alq, Clq = A + B @ Klq, C + D @ Klq
    Wlq = sl.solve_continuous_lyapunov(Alq, -B1 @ B1.T)
    return norm, float(np.sqrt(np.trace(Clq @ Wlq @ Clq.T)))


def conic_data(g):
    """Stage one as CVXPY hands it to Clarabel: (A, b, c, PSD cone sizes), A dense."""
    prob, _, _ = problem(g)
    data, _, _ = prob.get_problem_data(cp.CLARABEL)
    return data["A"].toarray(), np.asarray(data["b"]), np.asarray(data["c"]), list(data["dims"].psd)


def column_permutation(a_ours, q_ours, a_cvx, q_cvx):
    """perm with a_cvx[:, k] == a_ours[:, perm[k]] (and the same objective entry) for every k, or
    None if some column of CVXPY's problem is none of ours."""
    perm = []
    for k in range(a_cvx.shape[1]):
        col = a_cvx[:, k]
        tol = 1e-12 * max(1.0, float(np.abs(col).max()))
        hit = [j for j in range(a_ours.shape[1]) if j not in perm and q_ours[j] == q_cvx[k]
               and np.allclose(a_ours[:, j], col, rtol=0, atol=tol)]
        if not hit:
            return None
        perm.append(hit[0])
    return perm


def bench(paths, n):
    """Per file: the median wall time of CVXPY's whole solve (problem built, compiled, solved),
    and of Clarabel's own solve time inside it, with its iterations."""
    for path in paths:
        g = load(path)
        times, solver, iters = [], [], 0
        for _ in range(n):
            t0 = time.perf_counter()
            prob, _, _ = problem(g)
            prob.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, max_iter=400,
                       equilibrate_enable=False)
            times.append(time.perf_counter() - t0)
            solver.append(prob.solver_stats.solve_time)
            iters = prob.solver_stats.num_iters
        print(json.dumps({"file": path, "median_s": statistics.median(times), "solver_s": statistics.median(solver),
                          "iterations": iters, "runs": n}))


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "--bench":
        bench(sys.argv[3:], int(sys.argv[2]))
    else:
        print(__doc__)
        sys.exit(2)
