"""screenfem: anomalous screening in granular solids, computable and testable.

Closed-form profiles, curved high-order finite elements (scikit-fem + gmsh)
and a numba DEM of frictional disks, meeting at the radial displacement
profile. The public API is flat; see ``__all__``.
"""

from importlib.metadata import PackageNotFoundError, version

from ._exceptions import (
    FitConvergenceWarning,
    NearResonanceWarning,
    ResonanceError,
    ToleranceError,
)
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
from .ensemble import EnsembleFit, fit_ensemble, heterogeneity, wilson_interval
from .fit import Branch, KappaFit, Model, fit_kappa
from .fit_fem import LamMuFit, fit_lam_mu
from .fit_odd import OddFit, OddFree, fit_odd
from .fit_shells import ShellFit, fit_kappa_shells
from .geometry import Annulus, Domain, EllipticAnnulus, OutlineDomain, PerturbedAnnulus
from .inflation_io import InflationData, inflation_from_dumps, write_inflation_dumps
from .pipeline import Analysis, analyse, gate_from_positions
from .lammps_io import read_dump, read_dumps, write_dump, write_extxyz
from .manufactured import ManufacturedField
from .meshing import grading_for, mesh_geometry
from .odd import (
    OddRadialField,
    odd_coefficient_matrix,
    odd_radial_displacement,
    odd_radial_displacement_derivative,
)
from .profiles import RadialProfile, coarse_grain, profile_from_result, radial_profile
from .radial import RadialConvergenceError, RadialSolution, solve_radial
from .response import Method, Response, response
from .runner import run_scene
from .scenes import Route, Scene, SceneError, load_scene
from .tracks_io import inflation_from_tracks
from .solution import ErrorNorms, Solution, errors, richardson_estimate
from .solve import solve
from .spectrum import Spectrum, spectrum

try:
    __version__ = version("screenfem")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

__all__ = [
    "__version__",
    "analyse",
    "Analysis",
    "Annulus",
    "bessel_resonances",
    "Branch",
    "coarse_grain",
    "Domain",
    "EllipticAnnulus",
    "EnsembleFit",
    "ErrorNorms",
    "errors",
    "fit_ensemble",
    "fit_kappa",
    "fit_kappa_shells",
    "fit_lam_mu",
    "fit_odd",
    "FitConvergenceWarning",
    "gate_from_positions",
    "grading_for",
    "heterogeneity",
    "inflation_from_dumps",
    "inflation_from_tracks",
    "InflationData",
    "kappa_from_mu",
    "kappa_tilde_from_mu",
    "KappaFit",
    "lam_from_poisson",
    "LamMuFit",
    "load_scene",
    "ManufacturedField",
    "mesh_geometry",
    "Method",
    "Model",
    "mu_from_kappa",
    "mu_from_kappa_tilde",
    "NearResonanceWarning",
    "odd_coefficient_matrix",
    "odd_radial_displacement",
    "odd_radial_displacement_derivative",
    "OddFit",
    "OddFree",
    "OddRadialField",
    "OutlineDomain",
    "PerturbedAnnulus",
    "poisson_from_lam",
    "profile_from_result",
    "radial_displacement",
    "radial_displacement_derivative",
    "radial_profile",
    "RadialConvergenceError",
    "RadialField",
    "RadialProfile",
    "RadialSolution",
    "read_dump",
    "read_dumps",
    "resonance_amplification",
    "ResonanceError",
    "Response",
    "response",
    "richardson_estimate",
    "Route",
    "run_scene",
    "Scene",
    "SceneError",
    "ShellFit",
    "Solution",
    "solve",
    "solve_radial",
    "Spectrum",
    "spectrum",
    "ToleranceError",
    "wilson_interval",
    "write_dump",
    "write_extxyz",
    "write_inflation_dumps",
]
