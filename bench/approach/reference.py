#!/usr/bin/env python3
"""Reference solves for `socrates approach bench`, side by side with the Rust numbers.

KDMRL: the same problem (kdmrl_problem.json) solved by a dense Cholesky and a dense LU of
(lambda K_U + beta I) alpha = (1/Z) K_U K_D g (SciPy/LAPACK), and by a NumPy Kronecker
eigendecomposition solve; alpha compared with the Rust one (kdmrl_alpha.f64).
FMT*: OMPL's FMT on the same SE(2) disc world (fmt_problem.json), path-length objective,
radius neighbourhoods (nearestK off) with the same radius multiplier.

Usage: reference.py OUT_DIR   (run.sh builds the venv and calls this)
"""
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla


def axis_sq(values, periodic, scale, other=None):
    a = np.asarray(values)[:, None]
    b = (np.asarray(values) if other is None else np.asarray(other))[None, :]
    d2 = 2.0 - 2.0 * np.cos(a - b) if periodic else (a - b) ** 2
    return d2 * scale * scale


def density_norm(ax, sigma):
    if ax["periodic"]:
        n = 4096
        h = 2 * math.pi / n
        t = np.arange(n) * h
        return 1.0 / (np.exp(-axis_sq([0.0], True, ax["scale"], t)[0] / (2 * sigma * sigma)).sum() * h)
    return ax["scale"] / (math.sqrt(2 * math.pi) * sigma)


def best_of(f, repeats):
    times = []
    out = None
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return out, sorted(times)[len(times) // 2] * 1e3


def kdmrl(out):
    prob = json.loads((out / "kdmrl_problem.json").read_text())
    axes, p = prob["grid"], prob["params"]
    states = np.asarray(prob["states"])
    g = np.asarray(prob["weights"])
    lam, beta, z = p["lambda"], p["beta"], p["z"]
    sr, sd = p["sigma_reward"], p["sigma_density"]
    k1 = [np.exp(-axis_sq(a["values"], a["periodic"], a["scale"]) / (2 * sr * sr)) for a in axes]
    # Per-axis density kernels between grid values and sample coordinates.
    e = [
        density_norm(a, sd) * np.exp(-axis_sq(a["values"], a["periodic"], a["scale"], states[:, d]) / (2 * sd * sd))
        for d, a in enumerate(axes)
    ]
    n = int(np.prod([len(a["values"]) for a in axes]))

    ku = k1[0]
    for k in k1[1:]:
        ku = np.kron(ku, k)
    kd = np.einsum("ak,bk,ck,dk->abcdk", *e).reshape(n, -1)
    rhs = ku @ (kd @ g / z)
    system = lam * ku + beta * np.eye(n)

    def cholesky():
        return sla.cho_solve(sla.cho_factor(system, lower=True, check_finite=False), rhs, check_finite=False)

    def lu():
        return sla.lu_solve(sla.lu_factor(system, check_finite=False), rhs, check_finite=False)

    shape = [len(a["values"]) for a in axes]

    def kron():
        eig = [np.linalg.eigh(k) for k in k1]
        b = np.einsum("ak,bk,ck,dk,k->abcd", *e, g / z)
        c = b
        for d, (_, q) in enumerate(eig):
            c = np.moveaxis(np.tensordot(q.T, c, axes=([1], [d])), 0, d)
        mu = eig[0][0]
        for w, _ in eig[1:]:
            mu = np.multiply.outer(mu, w)
        c = c * (mu / (lam * mu + beta))
        for d, (_, q) in enumerate(eig):
            c = np.moveaxis(np.tensordot(q, c, axes=([1], [d])), 0, d)
        return c.reshape(n)

    a_chol, t_chol = best_of(cholesky, 3)
    a_lu, t_lu = best_of(lu, 3)
    a_kron, t_kron = best_of(kron, 20)
    rust = np.frombuffer((out / "kdmrl_alpha.f64").read_bytes(), dtype="<f8")
    scale = np.abs(a_chol).max()
    rel = lambda a: float(np.abs(a - a_chol).max() / scale)
    return {
        "n": n,
        "samples": len(g),
        "cholesky_ms": t_chol,
        "lu_ms": t_lu,
        "numpy_kronecker_ms": t_kron,
        "rel_diff_rust_vs_cholesky": rel(rust),
        "rel_diff_numpy_kronecker_vs_cholesky": rel(a_kron),
        "rel_diff_lu_vs_cholesky": rel(a_lu),
    }


def fmt(out):
    from ompl import base as ob, geometric as og, util as ou

    prob = json.loads((out / "fmt_problem.json").read_text())
    discs = prob["discs"]
    space = ob.SE2StateSpace()
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, prob["bounds"]["x"][0])
    bounds.setHigh(0, prob["bounds"]["x"][1])
    bounds.setLow(1, prob["bounds"]["y"][0])
    bounds.setHigh(1, prob["bounds"]["y"][1])
    space.setBounds(bounds)
    rows = []
    for n in prob["samples"]:
        times, lengths = [], []
        for seed in range(prob["seeds"]):
            ou.RNG.setSeed(seed + 1)
            si = ob.SpaceInformation(space)

            def valid(s):
                x, y = s.getX(), s.getY()
                return all(math.hypot(x - cx, y - cy) > r for cx, cy, r in discs)

            si.setStateValidityChecker(valid)
            si.setStateValidityCheckingResolution(prob["resolution_m"] / space.getMaximumExtent())
            si.setup()
            start, goal = space.allocState(), space.allocState()
            start.setX(prob["start"][0]); start.setY(prob["start"][1]); start.setYaw(prob["start"][2])
            goal.setX(prob["goal"][0]); goal.setY(prob["goal"][1]); goal.setYaw(prob["goal"][2])
            pdef = ob.ProblemDefinition(si)
            pdef.setStartAndGoalStates(start, goal, prob["goal_tolerance"])
            pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
            planner = og.FMT(si)
            planner.setNumSamples(n)
            planner.setNearestK(False)
            planner.setRadiusMultiplier(prob["radius_multiplier"])
            planner.setProblemDefinition(pdef)
            planner.setup()
            t = time.perf_counter()
            solved = planner.solve(60.0)
            times.append((time.perf_counter() - t) * 1e3)
            if solved and pdef.hasExactSolution():
                lengths.append(pdef.getSolutionPath().length())
        rows.append({
            "samples": n,
            "time_ms": sorted(times)[len(times) // 2],
            "mean_length": sum(lengths) / max(len(lengths), 1),
            "solved": len(lengths),
            "seeds": prob["seeds"],
        })
    return rows


def main():
    out = Path(sys.argv[1])
    rust = json.loads((out / "rust.json").read_text())
    k = kdmrl(out)
    try:
        f = fmt(out)
    except Exception as e:  # noqa: BLE001 - report and go on: the KDMRL half still stands
        print(f"OMPL reference failed: {e}", file=sys.stderr)
        f = []
    rk = rust["kdmrl"]
    lines = [
        "# Approach benchmarks",
        "",
        f"## KDMRL on the paper grid ({k['n']} inducing points, {k['samples']} demonstration states)",
        "",
        "| solver | time (ms) | vs dense Cholesky | max rel. diff of alpha vs Cholesky |",
        "|---|---|---|---|",
        f"| SciPy dense Cholesky | {k['cholesky_ms']:.1f} | 1x | - |",
        f"| SciPy dense LU | {k['lu_ms']:.1f} | {k['cholesky_ms'] / k['lu_ms']:.2f}x | {k['rel_diff_lu_vs_cholesky']:.1e} |",
        f"| NumPy Kronecker | {k['numpy_kronecker_ms']:.2f} | {k['cholesky_ms'] / k['numpy_kronecker_ms']:.0f}x | {k['rel_diff_numpy_kronecker_vs_cholesky']:.1e} |",
        f"| Rust Kronecker (socrates) | {rk['solve_ms']:.3f} | {k['cholesky_ms'] / rk['solve_ms']:.0f}x | {k['rel_diff_rust_vs_cholesky']:.1e} |",
        f"| Rust, cached eigendecompositions | {rk['solve_cached_ms']:.3f} | {k['cholesky_ms'] / rk['solve_cached_ms']:.0f}x | - |",
        "",
        "## FMT* vs OMPL 2.0.1 FMT, path-length objective (median time over seeds, mean length)",
        "",
        "| samples | socrates (ms) | OMPL (ms) | speed-up | socrates length | OMPL length | length diff |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rust["fmt_path_length"]:
        o = next((x for x in f if x["samples"] == r["samples"]), None)
        if o is None:
            lines.append(f"| {r['samples']} | {r['time_ms']:.1f} | - | - | {r['mean_length']:.3f} | - | - |")
            continue
        diff = (r["mean_length"] - o["mean_length"]) / o["mean_length"] * 100 if o["solved"] else float("nan")
        lines.append(
            f"| {r['samples']} | {r['time_ms']:.1f} | {o['time_ms']:.1f} | {o['time_ms'] / r['time_ms']:.1f}x | "
            f"{r['mean_length']:.3f} ({r['solved']}/{r['seeds']}) | {o['mean_length']:.3f} ({o['solved']}/{o['seeds']}) | {diff:+.1f} % |"
        )
    lines += [
        "",
        "## FMT* on the paper's cost (socrates only: OMPL's FMT uses the cost as its metric, see docs/approach.md)",
        "",
        "| samples | time (ms) | mean path cost c_m | mean length (m) | solved |",
        "|---|---|---|---|---|",
    ]
    for r in rust["fmt_paper_cost"]:
        lines.append(f"| {r['samples']} | {r['time_ms']:.1f} | {r['mean_cost']:.3f} | {r['mean_length']:.2f} | {r['solved']} |")
    report = "\n".join(lines) + "\n"
    (out / "report.md").write_text(report)
    print(report)


if __name__ == "__main__":
    main()
