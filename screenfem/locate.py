"""Point location on curved (isoparametric P2) triangle meshes.

scikit-fem's ``MeshTri2`` has no element finder. We locate points in two
steps: candidate elements from a k-d tree of element centroids, then a
Newton inversion of each candidate's quadratic map; the first candidate whose
reference coordinates fall inside the reference triangle wins.
"""

import numpy as np

__all__ = ["locate"]

_INSIDE_TOL = 1e-10  # in reference coordinates: points on shared edges are found in either element
# Points of the true domain may lie just outside the quadratic approximation of
# a curved boundary (by O(h³)); they are evaluated by extrapolation from the
# nearest element if they are at most this far outside it, in reference coordinates.
_OUTSIDE_TOL = 0.05


def _newton(mapping, x, tind, diam, steps=30):
    """Reference coordinates X (2, n) with F(X; tind) = x, or NaN where Newton fails."""
    X = np.full((2, x.shape[1], 1), 1.0 / 3.0)
    xx = x[:, :, None]
    for _ in range(steps):
        r = xx - mapping.F(X, tind)
        dX = np.einsum("ijkl,jkl->ikl", mapping.invDF(X, tind), r)
        X = X + dX
        # Far-away candidates may wander off; keep X bounded so F stays finite.
        np.clip(X, -10.0, 10.0, out=X)
        if np.max(np.abs(dX)) < 1e-14:
            break
    X = X[:, :, 0]
    resid = np.abs(xx - mapping.F(X[:, :, None], tind))[:, :, 0].max(axis=0)
    X[:, ~(resid < 1e-10 * diam)] = np.nan
    return X


def _outside(X):
    """How far X lies outside the reference triangle (≤ 0 inside; NaN → inf)."""
    d = np.max(np.stack([-X[0], -X[1], X[0] + X[1] - 1.0]), axis=0)
    return np.where(np.isnan(d), np.inf, d)


def locate(mesh, x, *, candidates: int = 12):
    """Element index and reference coordinates of physical points.

    Parameters
    ----------
    mesh : skfem.MeshTri1 or skfem.MeshTri2
    x : ndarray, shape (2, n)
        Physical points (length).
    candidates : int
        Nearest element centroids tried per point.

    Returns
    -------
    tind : ndarray of int, shape (n,)
        Containing element.
    X : ndarray, shape (2, n)
        Reference coordinates in that element.

    Raises
    ------
    ValueError
        If some points are outside the mesh.
    """
    from scipy.spatial import cKDTree

    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[0] != 2:
        raise ValueError(f"x must have shape (2, n), got {x.shape}")
    mapping = mesh._mapping()
    corners = mesh.p[:, mesh.t]  # (2, 3, nelems)
    centroids = corners.mean(axis=1)
    diam = np.ptp(corners, axis=1).max(axis=0)
    tree = cKDTree(centroids.T)
    tind = np.full(x.shape[1], -1)
    X = np.full(x.shape, np.nan)
    best = np.full(x.shape[1], np.inf)  # smallest outside-distance seen per point
    todo = np.arange(x.shape[1])
    tried = 0
    # On strongly graded meshes the containing element's centroid need not be among
    # the nearest few: widen the candidate set for the points still unresolved.
    for k in (candidates, 8 * candidates, 64 * candidates):
        k = min(k, mesh.nelements)
        if todo.size == 0 or tried >= k:
            break
        _, near = tree.query(x[:, todo].T, k=k)
        near = near.reshape(todo.size, k)
        for j in range(tried, k):
            if todo.size == 0:
                break
            cand = near[:, j]
            Xc = _newton(mapping, x[:, todo], cand, diam[cand])
            out = _outside(Xc)
            better = out < best[todo]
            upd = todo[better]
            best[upd], tind[upd], X[:, upd] = out[better], cand[better], Xc[:, better]
            keep = ~(out <= _INSIDE_TOL)
            todo, near = todo[keep], near[keep]
        tried = k
    todo = np.nonzero(~(best <= _OUTSIDE_TOL))[0]
    if todo.size:
        bad = x[:, todo[:3]].T.tolist()
        raise ValueError(f"{todo.size} point(s) lie outside the mesh, e.g. {bad}")
    return tind, X
