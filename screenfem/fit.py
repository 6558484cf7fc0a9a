r"""Fit the screening parameter κ̃ to a radial displacement profile, and choose a model.

The one-parameter model is the closed form of :mod:`screenfem.analytic`
(Mondal et al., eq. "amazing"),

.. math::  d_r(r;\tilde\kappa) = d_0\,
    \frac{Y_1(\kappa r)J_1(\kappa r_\mathrm{out}) - J_1(\kappa r)Y_1(\kappa r_\mathrm{out})}
         {Y_1(\kappa r_\mathrm{in})J_1(\kappa r_\mathrm{out}) - J_1(\kappa r_\mathrm{in})Y_1(\kappa r_\mathrm{out})},
    \qquad \kappa = \tilde\kappa / r_\mathrm{out},

(or its I1/K1 analogue on the screened branch), with r_in, r_out and d0
taken from the data, never fitted, as the paper insists. λ does not enter
the radial profile (only κ² = μ/(1+λ) does), so λ = 0 here.

Method
------
1. **Scan.** On the anomalous branch the misfit S(κ̃) has poles at the
   radial resonances κ̃_n = κ_n r_out (:func:`screenfem.analytic.bessel_resonances`)
   and in general one local minimum between consecutive poles. κ̃ is sampled
   on ``n_scan`` interior points of every interval (0, κ̃_1), (κ̃_1, κ̃_2), …
   up to ``kappa_tilde_max``, never on a pole. The screened branch has no
   poles; it is scanned on a log grid.
2. **Refine.** Every local minimum of the scan is refined by bounded Brent
   minimisation (:func:`scipy.optimize.minimize_scalar`) between its grid
   neighbours; the lowest refined minimum is the estimate.
3. **Standard error.** Gauss–Newton: :math:`\sigma_{\tilde\kappa}^2 =
   s^2/\sum_i w_i J_i^2` with :math:`J_i = \partial d_r(r_i)/\partial\tilde\kappa`
   (central difference) and :math:`s^2 = S_\mathrm{min}/(n-1)`, the residual
   variance; the weights only need to be right up to a common factor.
   With Gaussian noise, (κ̂ − κ̃)/σ_κ̃ follows Student's t with n − 1 degrees
   of freedom to linear order: ±1σ covers ≈ 67 % and ±2σ ≈ 94.5 % for
   n = 30 (measured over 1000 replicates: 67.2 % / 94.4 % at κ̃ = 6.2; a bit
   less, 63 % / 94 %, at κ̃ = 12 where the profile is more nonlinear in κ̃).
4. **Model choice: F-test** of elastic (κ̃ = 0, no free parameter; nested:
   the closed form tends to elasticity as κ̃ → 0) against the one-parameter
   model, :math:`F = (S_\mathrm{el} - S_\mathrm{min})/(S_\mathrm{min}/(n-1))`,
   p-value from F(1, n−1). The global minimum is the best of m searches,
   one per resonance interval, so the p-value is Šidák-corrected,
   p = 1 − (1 − p_raw)^m (m = 1 on the screened branch): without it, a scan
   to κ̃ = 40 at noise ~ d0 declared ~9 % of elastic data anomalous at
   α = 0.01. The one-parameter model is chosen when p < ``alpha`` (default
   0.01) **and** it also beats the no-signal model d ≡ 0 at the same level
   (so that pure noise, which no elastic profile through d0 at r_in fits, is
   not declared anomalous with whatever κ̃ fits the noise best). Otherwise
   ``model == "elastic"``, meaning "elasticity is not rejected", and
   ``kappa_tilde`` is 0. AIC values are reported for the audit but do not
   decide. Measured false-positive rates (r_out/r_in = 40, 30 points, 1000
   replicates, noise σ = 0.02, 0.2, 1 × d0): 0 %, 0.1 %, 0.7 % on elastic
   data and 0 %, 0.1 %, 0.5 % on pure noise; the tests check them.

Degenerate input (NaN, fewer than 3 points, all-zero data, r outside
[r_in, r_out]) raises ValueError.
"""

import enum
import math
import warnings
from dataclasses import asdict, dataclass

import numpy as np
from scipy import optimize, stats

from ._exceptions import NearResonanceWarning, ResonanceError
from ._validate import check_positive, check_radii
from .analytic import bessel_resonances, radial_displacement

__all__ = [
    "Branch",
    "KappaFit",
    "Model",
    "fit_kappa",
    "main",
    "misfit",
]

#: Default significance level of the model choice.
ALPHA = 0.01
# Relative misfit change (~(1e-6 relative amplitude)²) below which two models tie.
_ROUNDOFF = 1e-12


class Branch(enum.Enum):
    """Sign of μ in the one-parameter model; the value is that sign."""

    #: μ > 0: J1/Y1 profile, oscillating and sign changing (anomalous screening).
    ANOMALOUS = 1
    #: μ < 0: I1/K1 profile, a decaying boundary layer (ordinary screening).
    SCREENED = -1


class Model(enum.StrEnum):
    """Outcomes of the model choice; ``KappaFit.model`` holds their plain str values."""

    ELASTIC = "elastic"
    ANOMALOUS = "anomalous"
    SCREENED = "screened"


_MODEL_OF_BRANCH = {Branch.ANOMALOUS: Model.ANOMALOUS, Branch.SCREENED: Model.SCREENED}


@dataclass(frozen=True)
class KappaFit:
    """Result of :func:`fit_kappa`; every number needed to audit the model choice.

    Attributes
    ----------
    kappa_tilde, kappa_tilde_err : float
        κ̃ of the chosen model and its standard error; 0 and NaN when
        ``model == "elastic"`` (see ``best_kappa_tilde`` for the rejected fit).
    model : str
        ``"elastic"`` or the branch's model (``"anomalous"`` / ``"screened"``),
        a plain str (the values of :class:`Model`).
    residual : float
        Weighted residual sum of squares S of the best one-parameter fit.
    elastic_residual, zero_residual : float
        S of the elastic profile and of d ≡ 0 on the same data.
    f_statistic, p_value : float
        F-test of elastic against the one-parameter model; ``p_value`` is
        Šidák-corrected for the ``n_trials`` resonance intervals searched.
    p_value_zero : float
        The same (corrected) test against d ≡ 0 (the no-signal check).
    p_value_raw : float
        Uncorrected p-value of the F-test, from F(1, n−1).
    n_trials : int
        Resonance intervals scanned (1 on the screened branch).
    aic_elastic, aic_fit : float
        n log(S/n) + 2k with k = 0 and 1 fitted profile parameters.
    best_kappa_tilde, best_kappa_tilde_err : float
        Best one-parameter fit whatever the model choice.
    minima : tuple of (float, float)
        All refined local minima (κ̃, S), lowest first.
    branch : Branch
    alpha : float
        Significance level used.
    kappa_tilde_max : float
        Upper end of the scan.
    n_points : int
        Points with positive weight.
    r_in, r_out, d0 : float
        The fixed inputs (length).
    """

    kappa_tilde: float
    kappa_tilde_err: float
    model: str
    residual: float
    elastic_residual: float
    zero_residual: float
    f_statistic: float
    p_value: float
    p_value_zero: float
    p_value_raw: float
    n_trials: int
    aic_elastic: float
    aic_fit: float
    best_kappa_tilde: float
    best_kappa_tilde_err: float
    minima: tuple
    branch: Branch
    alpha: float
    kappa_tilde_max: float
    n_points: int
    r_in: float
    r_out: float
    d0: float

    def to_dict(self) -> dict:
        """JSON-ready dict: enums as their names/values, NaN and inf as None."""
        out = asdict(self)
        out["branch"] = self.branch.name.lower()
        out["minima"] = [list(m) for m in self.minima]

        def clean(v):
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, list):
                return [clean(t) for t in v]
            return v

        return {k: clean(v) for k, v in out.items()}


def _model(r, kappa_tilde, branch, r_in, r_out, d0):
    mu = branch.value * (kappa_tilde / r_out) ** 2
    with warnings.catch_warnings():
        # Near a pole the misfit is simply large; the scan stays away from the poles.
        warnings.simplefilter("ignore", NearResonanceWarning)
        return radial_displacement(r, r_in=r_in, r_out=r_out, lam=0.0, mu=mu, d0=d0)


def _make_misfit(r, d, w, branch, r_in, r_out, d0):
    def s(kappa_tilde):
        try:
            res = d - _model(r, kappa_tilde, branch, r_in, r_out, d0)
        except ResonanceError:
            return math.inf
        val = float(np.dot(w, res * res))
        return val if math.isfinite(val) else math.inf

    return s


def misfit(kappa_tilde, r, d, *, r_in, r_out, d0=1.0, weights=None, branch=Branch.ANOMALOUS):
    """Weighted misfit S(κ̃) = Σ w_i (d_i − d_r(r_i; κ̃))², vectorised over κ̃ (inf at poles)."""
    r, d, w, r_in, r_out, d0 = _check_data(r, d, weights, r_in, r_out, d0)
    s = _make_misfit(r, d, w, branch, r_in, r_out, d0)
    kt = np.asarray(kappa_tilde, dtype=float)
    return np.vectorize(s, otypes=[float])(kt)


def _check_data(r, d, weights, r_in, r_out, d0):
    r_in, r_out = check_radii(r_in, r_out)
    d0 = check_positive("d0", d0)
    r = np.asarray(r, dtype=float).ravel()
    d = np.asarray(d, dtype=float).ravel()
    if r.shape != d.shape:
        raise ValueError(f"r and d must have the same length, got {r.size} and {d.size}")
    w = np.ones_like(r) if weights is None else np.asarray(weights, dtype=float).ravel()
    if w.shape != r.shape:
        raise ValueError(f"weights must have the length of r ({r.size}), got {w.size}")
    for name, a in (("r", r), ("d", d), ("weights", w)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or inf (drop empty bins before fitting)")
    if np.any(w < 0):
        raise ValueError("weights must be >= 0")
    keep = w > 0
    r, d, w = r[keep], d[keep], w[keep]
    if r.size < 3:
        raise ValueError(
            f"need at least 3 points with positive weight to fit and test, got {r.size}"
        )
    tol = 1e-12 * r_out
    if r.min() < r_in - tol or r.max() > r_out + tol:
        raise ValueError(
            f"r must lie in [r_in, r_out] = [{r_in!r}, {r_out!r}], got [{r.min()!r}, {r.max()!r}]"
        )
    if not np.any(d != 0):
        raise ValueError("d is zero everywhere: the data carry no displacement signal to fit")
    return np.clip(r, r_in, r_out), d, w, r_in, r_out, d0


def _scan_grid(branch, r_in, r_out, kappa_tilde_max, n_scan):
    """Sample points and the (lo, hi) interval of each; never a pole."""
    if branch is Branch.SCREENED:
        k = np.geomspace(1e-2, kappa_tilde_max, 8 * n_scan)
        lo = np.concatenate([[0.0], k[:-1]])
        hi = np.concatenate([k[1:], [kappa_tilde_max]])
        return [(k, lo, hi)]
    spacing = math.pi / (1.0 - r_in / r_out)  # pole spacing in κ̃ (asymptotic)
    n = int(kappa_tilde_max / spacing) + 3
    poles = bessel_resonances(r_in, r_out, n) * r_out
    bounds = np.concatenate([[0.0], poles[poles < kappa_tilde_max], [kappa_tilde_max]])
    grids = []
    frac = (np.arange(n_scan) + 0.5) / n_scan
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        k = a + (b - a) * frac
        lo = np.concatenate([[a + 1e-6 * (b - a)], k[:-1]])
        hi = np.concatenate([k[1:], [b - 1e-6 * (b - a)]])
        grids.append((k, lo, hi))
    return grids


def _local_minima(s, grids, max_refine):
    cands = []
    for k, lo, hi in grids:
        v = np.array([s(t) for t in k])
        padded = np.concatenate([[np.inf], v, [np.inf]])
        idx = np.nonzero((v <= padded[:-2]) & (v <= padded[2:]) & np.isfinite(v))[0]
        cands += [(v[i], k[i], lo[i], hi[i]) for i in idx]
    cands.sort()
    out = []
    for _, _, a, b in cands[:max_refine]:
        res = optimize.minimize_scalar(
            s, bounds=(a, b), method="bounded", options={"xatol": 1e-10 * max(b, 1.0)}
        )
        out.append((float(res.x), float(res.fun)))
    return sorted(out, key=lambda t: t[1])


def _stderr(r, w, kt, s_min, n, branch, r_in, r_out, d0):
    h = 1e-6 * max(kt, 1e-3)
    try:
        J = (
            _model(r, kt + h, branch, r_in, r_out, d0) - _model(r, kt - h, branch, r_in, r_out, d0)
        ) / (2 * h)
    except ResonanceError:
        return math.nan
    info = float(np.dot(w, J * J))
    if info <= 0.0:
        return math.inf
    return math.sqrt(s_min / (n - 1) / info)


def _f_test(s0, s1, n):
    if s1 >= s0:
        return 0.0, 1.0
    if s1 <= 0.0:
        return math.inf, 0.0
    f = (s0 - s1) / (s1 / (n - 1))
    return f, float(stats.f.sf(f, 1, n - 1))


def _sidak(p, m):
    """P(min of m independent p-values <= p) = 1 − (1 − p)^m, without cancellation."""
    return float(-math.expm1(m * math.log1p(-p))) if p < 1.0 else 1.0


def _aic(s, n, k):
    return n * math.log(s / n) + 2 * k if s > 0 else -math.inf


def fit_kappa(
    r,
    d,
    *,
    r_in: float,
    r_out: float,
    d0: float = 1.0,
    weights=None,
    branch: Branch = Branch.ANOMALOUS,
    alpha: float = ALPHA,
    kappa_tilde_max: float = 40.0,
    n_scan: int = 24,
    max_refine: int = 8,
) -> KappaFit:
    """Weighted least-squares fit of κ̃ to the closed-form profile, with a model choice.

    Parameters
    ----------
    r : array_like, shape (n,)
        Radii in [r_in, r_out] (length), e.g. ``RadialProfile.r``.
    d : array_like, shape (n,)
        Radial displacement at r, in the units of ``d0`` (for a profile
        already divided by d0, leave d0 = 1).
    r_in, r_out : float
        Radius of the inflated particle and of the wall (length), from the data.
    d0 : float
        Imposed displacement at r_in, in the units of d.
    weights : array_like, shape (n,), optional
        Relative weights, e.g. 1/d_err²; zero drops a point. Default equal.
    branch : Branch
        ``Branch.ANOMALOUS`` (μ > 0, default) or ``Branch.SCREENED`` (μ < 0).
    alpha : float
        Significance level of the F-tests deciding the model.
    kappa_tilde_max : float
        Upper end of the κ̃ scan (dimensionless). The data must resolve the
        profile's oscillation, wavelength ≈ 2π r_out/κ̃.
    n_scan : int
        Scan points per resonance interval (×8 in total on the screened branch).
    max_refine : int
        How many of the lowest scan minima are refined.

    Returns
    -------
    KappaFit

    Raises
    ------
    ValueError
        NaN/inf input, fewer than 3 points, all-zero d, r outside [r_in, r_out].

    Examples
    --------
    >>> from screenfem.analytic import radial_displacement
    >>> r = np.linspace(0.05, 1.0, 30)
    >>> d = radial_displacement(r, r_in=0.05, r_out=1.0, lam=0.0, mu=6.2**2)
    >>> d = d + 0.01 * np.random.default_rng(1).standard_normal(30)  # seed: any
    >>> fit = fit_kappa(r, d, r_in=0.05, r_out=1.0)
    >>> fit.model, abs(fit.kappa_tilde - 6.2) < 3 * fit.kappa_tilde_err
    ('anomalous', True)
    """
    if not isinstance(branch, Branch):
        raise ValueError(f"branch must be a screenfem.fit.Branch, got {branch!r}")
    alpha = float(alpha)
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha!r}")
    kappa_tilde_max = check_positive("kappa_tilde_max", kappa_tilde_max)
    if n_scan < 4 or max_refine < 1:
        raise ValueError("n_scan must be >= 4 and max_refine >= 1")
    r, d, w, r_in, r_out, d0 = _check_data(r, d, weights, r_in, r_out, d0)
    n = r.size
    s = _make_misfit(r, d, w, branch, r_in, r_out, d0)
    s_el = s(0.0)
    s_zero = float(np.dot(w, d * d))
    grids = _scan_grid(branch, r_in, r_out, kappa_tilde_max, n_scan)
    minima = _local_minima(s, grids, max_refine)
    if not minima:
        raise ValueError("the misfit is not finite anywhere on the scan (check r, d and d0)")
    kt, s_min = minima[0]
    err = _stderr(r, w, kt, s_min, n, branch, r_in, r_out, d0)
    n_trials = len(grids)
    # An improvement at round-off level (noise-free elastic data) is no evidence.
    floor = _ROUNDOFF * s_zero
    f_el, p_el_raw = _f_test(s_el, s_min, n) if s_el - s_min > floor else (0.0, 1.0)
    _, p_zero_raw = _f_test(s_zero, s_min, n)
    p_el, p_zero = _sidak(p_el_raw, n_trials), _sidak(p_zero_raw, n_trials)
    chosen = p_el < alpha and p_zero < alpha
    return KappaFit(
        kappa_tilde=kt if chosen else 0.0,
        kappa_tilde_err=err if chosen else math.nan,
        model=(_MODEL_OF_BRANCH[branch] if chosen else Model.ELASTIC).value,
        residual=s_min,
        elastic_residual=s_el,
        zero_residual=s_zero,
        f_statistic=f_el,
        p_value=p_el,
        p_value_zero=p_zero,
        p_value_raw=p_el_raw,
        n_trials=n_trials,
        aic_elastic=_aic(s_el, n, 0),
        aic_fit=_aic(s_min, n, 1),
        best_kappa_tilde=kt,
        best_kappa_tilde_err=err,
        minima=tuple(minima),
        branch=branch,
        alpha=alpha,
        kappa_tilde_max=kappa_tilde_max,
        n_points=n,
        r_in=r_in,
        r_out=r_out,
        d0=d0,
    )


def main(argv: list[str] | None = None) -> int:
    """``screenfem fit`` (see :mod:`screenfem.fit_cli`; imported lazily, the CLI sits on top)."""
    from .fit_cli import main as cli_main

    return cli_main(argv)
