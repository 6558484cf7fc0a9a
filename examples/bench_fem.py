"""Time to a given accuracy: screenfem against NGSolve, end to end, in one run.

``python examples/bench_fem.py [--out bench_fem.json] [--scene ring|paper]``

For each code and degree it sweeps the mesh size, records the relative L2
error against the closed form and the end-to-end wall time (mesh + assemble
+ solve; screenfem also its resonance diagnostics), then interpolates, per
degree, the time at which 1e-6 and 1e-9 are reached and reports the best
degree's time for each code and their ratio. NGSolve runs only when it is
importable (``pip install ngsolve``) and ``--ngsolve`` is given; its error is
integrated against a piecewise-polynomial CoefficientFunction of the
closed-form profile (accurate to ~1e-13).
"""

import argparse
import json
import time

import numpy as np

import screenfem as sf

SCENES = {"ring": (0.1, 1.0), "paper": (0.0083, 1.0)}
LAM, KAPPA_TILDE = 3.0, 6.2
TARGETS = (1e-6, 1e-9)


def run_screenfem(r_in, r_out, degrees=(2, 3, 4), hs=(0.2, 0.1, 0.05, 0.035, 0.025, 0.0175)):
    from screenfem.convergence import _clear_caches

    mu = sf.mu_from_kappa_tilde(KAPPA_TILDE, r_out=r_out, lam=LAM)
    exact = sf.RadialField(r_in, r_out, LAM, mu)
    sf.solve(sf.Annulus(0.5, 1.0), lam=LAM, mu=0.0, degree=2, h=0.5)  # warm-up
    rows = []
    for k in degrees:
        for h in hs:
            _clear_caches()
            t = time.perf_counter()
            sol = sf.solve(sf.Annulus(r_in, r_out), lam=LAM, mu=mu, degree=k, h=h)
            wall = time.perf_counter() - t
            err = sf.errors(sol, exact).l2
            rows.append(dict(code="screenfem", degree=k, h=h, ndofs=sol.ndofs, l2=err, seconds=wall))
            print(f"screenfem P{k} h={h:<7g} DOFs={sol.ndofs:>8d} L2={err:.2e} t={wall:.2f}s", flush=True)
            if err < min(TARGETS) / 3 or sol.ndofs > 6e5:
                break
    return rows


def _profile_cf(ng, r_in, r_out, mu, rr, pieces=96, degree=9):
    """The closed-form profile as an NGSolve CoefficientFunction of rr.

    Piecewise polynomials on geometrically spaced intervals (uniform relative
    accuracy for the r_in/r-like profile, ~1e-13 here), each in Horner form in
    a local variable and selected by a balanced IfPos tree: no deep shared
    subexpressions, which NGSolve would evaluate exponentially often.
    """
    from numpy.polynomial import chebyshev

    edges = np.geomspace(r_in, r_out, pieces + 1)
    leaves = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        x = np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))
        vals = sf.radial_displacement(a + (x + 1) * (b - a) / 2, r_in=r_in, r_out=r_out, lam=LAM, mu=mu)
        mono = chebyshev.cheb2poly(chebyshev.chebfit(x, vals, degree))
        s = 2 * (rr - a) / (b - a) - 1
        p = float(mono[-1])
        for c in mono[-2::-1]:
            p = p * s + float(c)
        leaves.append(p)

    def tree(lo, hi):
        if hi - lo == 1:
            return leaves[lo]
        mid = (lo + hi) // 2
        return ng.IfPos(rr - float(edges[mid]), tree(mid, hi), tree(lo, mid))

    return tree(0, pieces)


def run_ngsolve(r_in, r_out, degrees=(2, 3, 4), hs=(0.2, 0.1, 0.05, 0.035, 0.025, 0.0175)):
    try:
        import ngsolve as ng
        from netgen.occ import Circle, OCCGeometry
    except ImportError:
        print("NGSolve not installed: skipping (pip install ngsolve)")
        return []
    mu = sf.mu_from_kappa_tilde(KAPPA_TILDE, r_out=r_out, lam=LAM)
    rr = ng.sqrt(ng.x**2 + ng.y**2)
    prof = _profile_cf(ng, r_in, r_out, mu, rr)
    ex = ng.CF((prof * ng.x / rr, prof * ng.y / rr))
    rows = []
    for k in degrees:
        for h in hs:
            t = time.perf_counter()
            shape = Circle((0, 0), r_out).Face() - Circle((0, 0), r_in).Face()
            for e in shape.edges:  # the inner circle is the short one
                e.name = "inner" if e.mass < 2 * np.pi * (r_in + r_out) / 2 else "outer"
                if e.name == "inner":  # same grading at the grain as screenfem's meshes
                    e.maxh = h * 3 * r_in / r_out
            mesh = ng.Mesh(OCCGeometry(shape, dim=2).GenerateMesh(maxh=h, grading=0.3))
            mesh.Curve(k)
            fes = ng.VectorH1(mesh, order=k, dirichlet="inner|outer")
            u, v = fes.TnT()
            a = ng.BilinearForm(ng.InnerProduct(ng.grad(u), ng.grad(v)) * ng.dx
                                + LAM * ng.div(u) * ng.div(v) * ng.dx - mu * u * v * ng.dx)
            a.Assemble()
            gfu = ng.GridFunction(fes)
            gfu.Set(ng.CF((ng.x / rr, ng.y / rr)), definedon=mesh.Boundaries("inner"))
            res = -(a.mat * gfu.vec)
            gfu.vec.data += a.mat.Inverse(fes.FreeDofs(), inverse="sparsecholesky") * res
            wall = time.perf_counter() - t
            err = np.sqrt(ng.Integrate(ng.InnerProduct(gfu - ex, gfu - ex), mesh, order=2 * k + 4)
                          / ng.Integrate(ng.InnerProduct(ex, ex), mesh, order=2 * k + 4))
            rows.append(dict(code="ngsolve", degree=k, h=h, ndofs=fes.ndof, l2=float(err), seconds=wall))
            print(f"ngsolve   P{k} h={h:<7g} DOFs={fes.ndof:>8d} L2={err:.2e} t={wall:.2f}s", flush=True)
            if err < min(TARGETS) / 3 or fes.ndof > 6e5:
                break
    return rows


def time_to(rows, target):
    """Best (over degrees) log-log interpolated time to reach ``target``; NaN if never."""
    best = np.nan
    for k in sorted({r["degree"] for r in rows}):
        sel = sorted((r for r in rows if r["degree"] == k), key=lambda r: r["seconds"])
        for a, b in zip(sel, sel[1:], strict=False):
            if a["l2"] >= target >= b["l2"]:
                f = np.log(target / a["l2"]) / np.log(b["l2"] / a["l2"])
                t = float(np.exp(np.log(a["seconds"]) + f * np.log(b["seconds"] / a["seconds"])))
                best = t if np.isnan(best) else min(best, t)
    return best


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", choices=sorted(SCENES), default="ring")
    p.add_argument("--out", default="bench_fem.json")
    p.add_argument("--no-ngsolve", action="store_true", help="run screenfem only")
    args = p.parse_args()
    r_in, r_out = SCENES[args.scene]
    rows = run_screenfem(r_in, r_out) + ([] if args.no_ngsolve else run_ngsolve(r_in, r_out))
    table = {}
    print(f"\nscene {args.scene}: r_in/r_out = {r_in / r_out}, kappa_tilde = {KAPPA_TILDE}, lam = {LAM}")
    print(f"{'target':>8} {'screenfem s':>12} {'ngsolve s':>10} {'ratio':>6}")
    for tgt in TARGETS:
        a = time_to([r for r in rows if r["code"] == "screenfem"], tgt)
        b = time_to([r for r in rows if r["code"] == "ngsolve"], tgt)
        table[str(tgt)] = dict(screenfem=a, ngsolve=b, ratio=a / b if b == b and b else np.nan)
        print(f"{tgt:>8.0e} {a:>12.2f} {b:>10.2f} {table[str(tgt)]['ratio']:>6.2f}")
    with open(args.out, "w") as f:
        json.dump({"scene": args.scene, "runs": rows, "time_to": table}, f, indent=2)
    print(f"wrote {args.out}")
