r"""Fit λ and μ with the FEM as forward model, on the container's actual outline.

On a circular container with the grain at its centre the response is radial
and sees only :math:`\kappa^2 = \mu/(1+\lambda)` (:mod:`screenfem.fit`): λ is
not identifiable. A non-circular container or an off-centre grain breaks the
symmetry, the field gets non-radial parts that depend on λ separately, and
both parameters can be fitted to the displacement *vectors*:

.. math::  S(\lambda, \mu) = \sum_i w_i\,
    \bigl|\mathbf d_i - \mathbf d_h(\mathbf x_i;\lambda,\mu)\bigr|^2,

:math:`\mathbf d_h` the solution of :func:`screenfem.solve` on ``geometry``.

Method: trust-region least squares (:func:`scipy.optimize.least_squares`,
bound λ > −1) with a forward-difference Jacobian in (λ, μ); the operators of
(geometry, h, degree) are assembled once and cached by :func:`screenfem.solve`,
so every forward solve is a refactorisation only. Standard errors from the
Gauss–Newton covariance :math:`(J^TJ)^{-1} s^2`, :math:`s^2 = S/(m-2)` (m
residual components), which assumes the weights are right up to a common factor.

Identifiability is reported, not assumed: ``identifiable = False`` with a
``reason`` when the geometry is axisymmetric (a priori), or when the field's
relative sensitivity to ln(1+λ) *along κ² = const*,
:math:`s_\lambda = (1+\lambda)\,\|\partial_\lambda \mathbf d_h|_{\kappa^2}\| / \|\mathbf d_h\|`
(at the data points, weighted), does not exceed
:data:`MIN_SIGNAL_TO_DISCRETISATION` times the Richardson estimate of the
relative discretisation error. The test matters: on a coarse mesh the discrete
solution depends on λ at fixed κ² even on a centred annulus, through the
discretisation error alone, and a fit to synthetic data from the same mesh
would then "identify" a λ that no continuum data carry. The combination
κ² = μ/(1+λ) and its error are reported in every case.

The fit is local: start it within the right interval between resonances,
e.g. with μ0 = κ̃²(1+λ0)/r_out² from :func:`screenfem.fit.fit_kappa` on the
angle-averaged profile.
"""

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ._exceptions import NearResonanceWarning, ResonanceError
from ._validate import check_finite, check_positive
from .solve import solve

__all__ = [
    "MIN_SIGNAL_TO_DISCRETISATION",
    "GrainLamMuFit",
    "LamMuFit",
    "fit_lam_mu",
    "fit_lam_mu_from_result",
    "interior_points",
]

#: λ counts as identifiable when the field's sensitivity to λ along κ² = const
#: exceeds the FEM discretisation error by this factor. Measured (150 points,
#: λ = 1.5, μ = 10, r_out/r_in = 10, relative L2 units): a centred annulus gives a
#: sensitivity of 1.0–1.35 × the Richardson error estimate at h = 0.25 and 0.35–0.55 ×
#: at h = 0.125 (a pure discretisation artefact, falling as h³); a 3 % m = 2 outline
#: perturbation 2.8 × at h = 0.25 and 10 × at h = 0.125; an off-centre grain or a
#: 12 % perturbation 50–250 ×.
MIN_SIGNAL_TO_DISCRETISATION = 3.0
# Relative finite-difference step: the direct solve is accurate to ~1e-12,
# so 1e-6 balances truncation (~1e-6) and round-off (~1e-6).
_DIFF_STEP = 1e-6


@dataclass(frozen=True, eq=False)
class LamMuFit:
    """Result of :func:`fit_lam_mu`.

    Attributes
    ----------
    lam, lam_err : float
        λ (dimensionless) and its standard error (inf when not identifiable).
    mu, mu_err : float
        μ (1/length²) and its standard error.
    covariance : ndarray, shape (2, 2)
        Of (λ, μ).
    kappa_sq, kappa_sq_err : float
        κ² = μ/(1+λ) (1/length²), the combination a radial problem sees, and
        its error: well determined even when λ and μ are not.
    identifiable : bool
    reason : str
        Why not, when ``identifiable`` is False ("" otherwise).
    lam_sensitivity : float
        Relative sensitivity of the field at the points to ln(1+λ) at fixed κ².
    discretisation_error : float
        Richardson estimate of the relative L2 discretisation error at the solution.
    residual : float
        Weighted residual sum of squares S at the solution (length²).
    n_points : int
        Points with positive weight (each carries two components).
    n_solves : int
        Forward FEM solves spent.
    converged : bool
        The optimizer met a convergence criterion (not the solve budget).
    message : str
        The optimizer's message.
    amplification : float
        Resonance amplification of the solve at the solution (see :class:`screenfem.Solution`).
    seconds : float
        Wall time of the fit.
    """

    lam: float
    lam_err: float
    mu: float
    mu_err: float
    covariance: np.ndarray
    kappa_sq: float
    kappa_sq_err: float
    identifiable: bool
    reason: str
    lam_sensitivity: float
    discretisation_error: float
    residual: float
    n_points: int
    n_solves: int
    converged: bool
    message: str
    amplification: float
    seconds: float


def _check_inputs(points, displacements, weights):
    x = np.asarray(points, dtype=float)
    d = np.asarray(displacements, dtype=float)
    if x.ndim != 2 or x.shape[0] != 2:
        raise ValueError(f"points must have shape (2, n), got {x.shape}")
    if d.shape != x.shape:
        raise ValueError(f"displacements must have the shape of points {x.shape}, got {d.shape}")
    w = np.ones(x.shape[1]) if weights is None else np.asarray(weights, dtype=float)
    if w.shape == (x.shape[1],):
        w = np.broadcast_to(w, x.shape)
    if w.shape != x.shape:
        raise ValueError(f"weights must have shape (n,) or (2, n) with n = {x.shape[1]}")
    for name, a in (("points", x), ("displacements", d), ("weights", w)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or inf (drop points outside the data)")
    if np.any(w < 0):
        raise ValueError("weights must be >= 0")
    keep = np.any(w > 0, axis=0)
    x, d, w = x[:, keep], d[:, keep], w[:, keep]
    if x.shape[1] < 2:
        raise ValueError(f"need at least 2 points with positive weight, got {x.shape[1]}")
    if not np.any(d != 0):
        raise ValueError("displacements are zero everywhere: nothing to fit")
    return x, d, w


def _identifiability(geometry, J, model_norm, lam, mu, disc_err):
    kappa_sq = mu / (1.0 + lam)
    # ∂d/∂λ at fixed κ² = ∂d/∂λ + κ² ∂d/∂μ (μ = κ²(1+λ)); J is of the weighted residuals.
    sens = (1.0 + lam) * float(np.linalg.norm(J[:, 0] + kappa_sq * J[:, 1])) / model_norm
    if getattr(geometry, "is_axisymmetric", False):
        reason = (
            "the container is a circle centred on the grain: the response is radial and sees "
            "only kappa**2 = mu/(1+lam), so lam is not identifiable (use fit_kappa, or fix lam)"
        )
        return False, sens, reason
    if not sens > MIN_SIGNAL_TO_DISCRETISATION * disc_err:
        reason = (
            f"the field's sensitivity to lam at fixed kappa**2 = mu/(1+lam) ({sens:.2e}, "
            f"relative) is not above {MIN_SIGNAL_TO_DISCRETISATION:g} x the discretisation "
            f"error ({disc_err:.2e}): the symmetry is too weakly broken for this mesh "
            "(refine h) or not at all; only kappa**2 is determined"
        )
        return False, sens, reason
    return True, sens, ""


def fit_lam_mu(
    points,
    displacements,
    geometry,
    *,
    d0: float,
    lam0: float,
    mu0: float,
    weights=None,
    degree: int = 2,
    h: float = 0.25,
    max_solves: int = 60,
    require_identifiable: bool = False,
) -> LamMuFit:
    r"""Least-squares fit of (λ, μ) to displacement vectors with the FEM as forward model.

    Parameters
    ----------
    points : array_like, shape (2, n)
        Where the displacement is observed (length), inside ``geometry``.
    displacements : array_like, shape (2, n)
        Observed displacement vectors at ``points`` (length, same units as d0).
    geometry : Annulus, PerturbedAnnulus, EllipticAnnulus or OutlineDomain
        The container's actual outline with the inflated grain (``Domain.from_outline``).
    d0 : float
        Imposed radial displacement on the grain (length), from the data.
    lam0, mu0 : float
        Start: λ0 > −1 (dimensionless), μ0 (1/length²), within the right
        interval between resonances (the fit is local).
    weights : array_like, shape (n,) or (2, n), optional
        Relative weights per point (or per component), e.g. 1/err²; zero drops a point.
    degree, h : int, float
        FEM discretisation (see :func:`screenfem.solve`); keep it fixed across
        fits so the cached operators are reused.
    max_solves : int
        Budget of forward solves (about 3 per iteration); ``converged`` is
        False when it is exhausted.
    require_identifiable : bool
        Raise ValueError instead of returning a fit with ``identifiable = False``.

    Returns
    -------
    LamMuFit

    Raises
    ------
    ValueError
        Invalid input; with ``require_identifiable``, a non-identifiable λ.
    ResonanceError
        When the start itself is at a resonance.
    """
    t_start = time.perf_counter()
    if require_identifiable and getattr(geometry, "is_axisymmetric", False):
        raise ValueError(  # known before any solve
            "lam and mu are not separately identifiable: the container is a circle centred on "
            "the grain, the response is radial and sees only kappa**2 = mu/(1+lam)"
        )
    x, d, w = _check_inputs(points, displacements, weights)
    d0 = check_positive("d0", d0)
    lam0, mu0 = check_finite("lam0", lam0), check_finite("mu0", mu0)
    if lam0 <= -1.0:
        raise ValueError(f"lam0 must be > -1, got {lam0!r}")
    sw = np.sqrt(w).ravel()
    obs = d.ravel()
    m = int(np.count_nonzero(sw))
    if m <= 2:
        raise ValueError(f"need more than 2 weighted components to fit 2 parameters, got {m}")
    n_solves = [0]
    big = 1e3 * (1.0 + float(np.abs(obs).max()))

    def forward(p, check):
        n_solves[0] += 1
        sol = solve(
            geometry, lam=float(p[0]), mu=float(p[1]), d0=d0, degree=degree, h=h,
            check_resonance=check,
        )  # fmt: skip
        return sol, sol.displacement(x).ravel()

    start = np.array([lam0, mu0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NearResonanceWarning)
        _, model0 = forward(start, check=False)  # a start at a resonance raises here

    def resid(p):
        if np.array_equal(p, start):  # least_squares evaluates the start again
            return sw * (obs - model0)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", NearResonanceWarning)
                _, model = forward(p, check=False)
        except ResonanceError:
            # A singular system on the way: a large misfit turns the step back.
            return np.full(obs.size, big)
        return sw * (obs - model)

    scale = np.array([1.0 + abs(lam0), max(abs(mu0), 1.0)])
    # trf does not count the Jacobian's 2 solves per iteration in max_nfev.
    res = optimize.least_squares(
        resid, start, jac="2-point", diff_step=_DIFF_STEP,
        bounds=([-1.0 + 1e-9, -np.inf], [np.inf, np.inf]), x_scale=scale,
        xtol=1e-10, ftol=1e-12, gtol=1e-12, method="trf", max_nfev=max(1, max_solves // 3),
    )  # fmt: skip
    p, J, cost = res.x, res.jac, res.cost
    converged, message = bool(res.status > 0), str(res.message)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always", NearResonanceWarning)
        n_solves[0] += 1  # estimate_error solves once more on a mesh of size 2h
        sol = solve(
            geometry, lam=float(p[0]), mu=float(p[1]), d0=d0, degree=degree, h=h,
            estimate_error=True,
        )  # fmt: skip
    n_solves[0] += 1
    model_norm = float(np.linalg.norm(sw * sol.displacement(x).ravel()))
    s = 2.0 * float(cost)
    lam, mu = float(p[0]), float(p[1])
    ident, sens, reason = _identifiability(geometry, J, model_norm, lam, mu, sol.error_estimate)
    try:
        cov = np.linalg.inv(J.T @ J) * (s / (m - 2))
    except np.linalg.LinAlgError:
        cov = np.full((2, 2), math.inf)
    err = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    g = np.array([-mu / (1.0 + lam) ** 2, 1.0 / (1.0 + lam)])  # ∂κ²/∂(λ, μ)
    k_err = float(math.sqrt(max(g @ cov @ g, 0.0))) if np.all(np.isfinite(cov)) else math.inf
    if not ident:
        err = np.full(2, math.inf)
        if require_identifiable:
            raise ValueError(f"lam and mu are not separately identifiable: {reason}")
    return LamMuFit(
        lam=lam,
        lam_err=float(err[0]),
        mu=mu,
        mu_err=float(err[1]),
        covariance=cov,
        kappa_sq=mu / (1.0 + lam),
        kappa_sq_err=k_err,
        identifiable=ident,
        reason=reason,
        lam_sensitivity=sens,
        discretisation_error=float(sol.error_estimate),
        residual=s,
        n_points=int(x.shape[1]),
        n_solves=n_solves[0],
        converged=converged,
        message=message,
        amplification=float(sol.amplification),
        seconds=time.perf_counter() - t_start,
    )


# --------------------------------------------------------------------------
# from a DEM (or LAMMPS) inflation to (λ, μ)
# --------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class GrainLamMuFit:
    """Result of :func:`fit_lam_mu_from_result`.

    Attributes
    ----------
    fit : LamMuFit
        The fit, in units with d0 = 1 (the coarse-grained field is d/d0).
    points : ndarray, shape (2, n)
        Where the field was coarse-grained and compared (length).
    displacement : ndarray, shape (2, n)
        The coarse-grained particle displacement d/d0 at ``points``.
    geometry : OutlineDomain
        The container outline with the inflated grain, as meshed.
    width : float
        Gaussian kernel width of the coarse-graining (length).
    """

    fit: LamMuFit
    points: np.ndarray
    displacement: np.ndarray
    geometry: object
    width: float


def _inside(outline, q):
    """Even–odd rule: which of the points q (2, n) lie inside the closed polygon (m, 2)."""
    x, y = q
    a, b = outline, np.roll(outline, -1, axis=0)
    inside = np.zeros(q.shape[1], dtype=bool)
    for (xa, ya), (xb, yb) in zip(a, b, strict=True):
        cross = (ya > y) != (yb > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = xa + (y - ya) * (xb - xa) / (yb - ya)
        inside ^= cross & (x < xc)
    return inside


def _distance_to_polygon(outline, q):
    a, b = outline, np.roll(outline, -1, axis=0)
    ab = b - a  # (m, 2)
    aq = q.T[:, None, :] - a[None, :, :]  # (n, m, 2)
    t = np.clip(np.einsum("nmk,mk->nm", aq, ab) / np.einsum("mk,mk->m", ab, ab), 0.0, 1.0)
    diff = aq - t[:, :, None] * ab[None, :, :]
    return np.sqrt(np.min(np.einsum("nmk,nmk->nm", diff, diff), axis=1))


def interior_points(outline, *, center, r_in: float, spacing: float, margin: float) -> np.ndarray:
    """Square-grid points in the container at least ``margin`` from the wall and the grain.

    Parameters
    ----------
    outline : array_like, shape (m, 2)
        Closed container outline (length), the first point not repeated.
    center : array_like, shape (2,)
        Centre of the inflated grain.
    r_in : float
        Its radius (length).
    spacing, margin : float
        Grid spacing and distance kept from both boundaries (length), e.g. a
        couple of kernel widths: within ~width of a wall the kernel average is
        one-sided and biased to first order (:func:`screenfem.profiles.coarse_grain`).

    Returns
    -------
    ndarray, shape (2, n)

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    >>> circle = np.stack([np.cos(t), np.sin(t)], axis=1)
    >>> x = interior_points(circle, center=(0, 0), r_in=0.1, spacing=0.25, margin=0.1)
    >>> bool(np.all(np.hypot(*x) < 0.9)), bool(np.all(np.hypot(*x) > 0.2))
    (True, True)
    """
    p = np.asarray(outline, dtype=float)
    c = np.asarray(center, dtype=float)
    spacing, margin = check_positive("spacing", spacing), check_positive("margin", margin)
    lo, hi = p.min(axis=0), p.max(axis=0)
    gx = np.arange(lo[0] + margin, hi[0] - margin + 1e-12, spacing)
    gy = np.arange(lo[1] + margin, hi[1] - margin + 1e-12, spacing)
    q = np.stack([a.ravel() for a in np.meshgrid(gx, gy)])
    q = q[:, _inside(p, q)]
    q = q[:, np.hypot(q[0] - c[0], q[1] - c[1]) >= r_in + margin]
    return q[:, _distance_to_polygon(p, q) >= margin]


def fit_lam_mu_from_result(
    result,
    outline=None,
    *,
    width: float,
    lam0: float,
    mu0: float,
    spacing: float | None = None,
    margin: float | None = None,
    truncate: float = 4.0,
    degree: int = 2,
    h: float = 0.25,
    max_solves: int = 60,
    require_identifiable: bool = False,
) -> GrainLamMuFit:
    """Fit (λ, μ) to the coarse-grained displacement of an inflation result (duck-typed).

    The particle displacement is coarse-grained with a Gaussian of ``width``
    (:func:`screenfem.profiles.coarse_grain_result`, rattlers and the inflated
    particle excluded, divided by d0) on :func:`interior_points` of the
    container and fitted by :func:`fit_lam_mu` with d0 = 1 on
    ``Domain.from_outline(outline, r_in, center)``, the grain at the inflated
    particle's position before inflation.

    Parameters
    ----------
    result
        Has ``positions_before``, ``positions_after`` (N, 2), ``inflated``,
        ``r_in``, ``d0``, ``rattlers`` and, unless ``outline`` is given,
        ``outline`` (the fields of ``screenfem.dem.InflationResult``;
        :class:`screenfem.inflation_io.InflationData` with an ``outline`` argument).
    outline : array_like, shape (m, 2), optional
        The container wall (length); default ``result.outline``.
    width : float
        Kernel width (length), a few grain diameters.
    lam0, mu0 : float
        Start of the fit (μ0 in 1/length²).
    spacing, margin : float, optional
        Of the comparison points; default 2 × width and 2 × width. Points
        closer than ~2 widths carry strongly correlated kernel averages, which
        the residual-based errors (independent errors assumed) would overcount.
    truncate, degree, h, max_solves, require_identifiable
        As in :func:`screenfem.profiles.coarse_grain` and :func:`fit_lam_mu`.

    Returns
    -------
    GrainLamMuFit
    """
    from .geometry import Domain
    from .profiles import coarse_grain_result

    width = check_positive("width", width)
    if outline is None:
        outline = getattr(result, "outline", None)
        if outline is None:
            raise ValueError("give the container outline (the result carries none)")
    outline = np.asarray(outline, dtype=float)
    c = np.asarray(result.positions_before, dtype=float)[int(result.inflated)]
    geometry = Domain.from_outline(outline, float(result.r_in), center=tuple(c))
    # from_outline may drop a repeated end point or reverse the orientation: use its points.
    wall = np.asarray(geometry.outline(), dtype=float)
    spacing = 2.0 * width if spacing is None else spacing
    margin = 2.0 * width if margin is None else margin
    x = interior_points(wall, center=c, r_in=float(result.r_in), spacing=spacing, margin=margin)
    d = coarse_grain_result(result, x, width=width, truncate=truncate)
    ok = np.all(np.isfinite(d), axis=0)  # no particle within reach: drop the point
    x, d = x[:, ok], d[:, ok]
    fit = fit_lam_mu(
        x, d, geometry, d0=1.0, lam0=lam0, mu0=mu0, degree=degree, h=h,
        max_solves=max_solves, require_identifiable=require_identifiable,
    )  # fmt: skip
    return GrainLamMuFit(fit=fit, points=x, displacement=d, geometry=geometry, width=width)
