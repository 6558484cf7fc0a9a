"""screenfem: anomalous screening in granular solids, computable and testable.

Closed-form profiles, curved high-order finite elements (scikit-fem + gmsh)
and a numba DEM of frictional disks, meeting at the radial displacement
profile. The public API is flat; see ``__all__``.
"""

from importlib.metadata import PackageNotFoundError, version

from ._exceptions import NearResonanceWarning, ResonanceError, ToleranceError
from .analytic import (
    RadialField,
    bessel_resonances,
    kappa_from_mu,
    kappa_tilde_from_mu,
    lam_from_poisson,
    mu_from_kappa,
    mu_from_kappa_tilde,
    poisson_from_lam,
    radial_displacement,
    radial_displacement_derivative,
    resonance_amplification,
)
from .geometry import Annulus, Domain, EllipticAnnulus, OutlineDomain, PerturbedAnnulus
from .meshing import mesh_geometry
from .odd import (
    OddRadialField,
    odd_coefficient_matrix,
    odd_radial_displacement,
    odd_radial_displacement_derivative,
)
from .radial import RadialConvergenceError, RadialSolution, solve_radial
from .response import Method, Response, response
from .solution import ErrorNorms, Solution, errors, richardson_estimate
from .solve import solve
from .spectrum import Spectrum, spectrum

try:
    __version__ = version("screenfem")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

__all__ = [
    "__version__",
    "Annulus",
    "bessel_resonances",
    "Domain",
    "EllipticAnnulus",
    "ErrorNorms",
    "errors",
    "kappa_from_mu",
    "kappa_tilde_from_mu",
    "lam_from_poisson",
    "mesh_geometry",
    "Method",
    "mu_from_kappa",
    "mu_from_kappa_tilde",
    "NearResonanceWarning",
    "odd_coefficient_matrix",
    "odd_radial_displacement",
    "odd_radial_displacement_derivative",
    "OddRadialField",
    "OutlineDomain",
    "PerturbedAnnulus",
    "poisson_from_lam",
    "radial_displacement",
    "radial_displacement_derivative",
    "RadialConvergenceError",
    "RadialField",
    "RadialSolution",
    "resonance_amplification",
    "ResonanceError",
    "Response",
    "response",
    "richardson_estimate",
    "Solution",
    "solve",
    "solve_radial",
    "Spectrum",
    "spectrum",
    "ToleranceError",
]
