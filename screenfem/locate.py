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
    # No element contains a point farther from every centroid than the largest
    # element diameter: such points are outside, without any Newton solve.
    dmin, _ = tree.query(x.T, k=1)
    far = dmin > diam.max()
    todo = np.nonzero(~far)[0]

    def record(pts, cand, Xc):
        """Keep, per point, the candidate with the smallest outside-distance."""
        out = _outside(Xc)
        better = out < best[pts]
        upd = pts[better]
        best[upd], tind[upd], X[:, upd] = out[better], cand[better], Xc[:, better]

    # Round 1: nearest candidates one at a time; almost every point is found in
    # its first or second candidate, so the set to test shrinks at once.
    k = min(candidates, mesh.nelements)
    _, near = tree.query(x[:, todo].T, k=k)
    near = near.reshape(todo.size, k)
    for j in range(k):
        if todo.size == 0:
            break
        cand = near[:, j]
        record(todo, cand, _newton(mapping, x[:, todo], cand, diam[cand]))
        keep = ~(best[todo] <= _INSIDE_TOL)
        todo, near = todo[keep], near[keep]
    # Points just outside a curved boundary are settled by their nearest elements;
    # the rest (strongly graded meshes) get wider candidate sets, solved in one go.
    todo = todo[~(best[todo] <= _OUTSIDE_TOL)]
    for kk in (8 * candidates, 64 * candidates):
        kk = min(kk, mesh.nelements)
        if todo.size == 0 or kk <= k:
            break
        _, near = tree.query(x[:, todo].T, k=kk)
        near = near.reshape(todo.size, kk)[:, k:]
        pts, cand = np.repeat(todo, near.shape[1]), near.ravel()
        Xc = _newton(mapping, x[:, pts], cand, diam[cand])
        j = np.argmin(_outside(Xc).reshape(near.shape), axis=1)  # best candidate per point
        pick = np.arange(todo.size) * near.shape[1] + j
        record(todo, cand[pick], Xc[:, pick])
        todo = todo[~(best[todo] <= _OUTSIDE_TOL)]
        k = kk
    todo = np.nonzero(~(best <= _OUTSIDE_TOL))[0]
    if todo.size:
        bad = x[:, todo[:3]].T.tolist()
        raise ValueError(f"{todo.size} point(s) lie outside the mesh, e.g. {bad}")
    return tind, X
