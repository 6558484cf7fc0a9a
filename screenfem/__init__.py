"""screenfem: anomalous screening in granular solids, computable and testable.

Closed-form profiles, curved high-order finite elements (scikit-fem + gmsh)
and a numba DEM of frictional disks, meeting at the radial displacement
profile. The public API is flat; see ``__all__``.

The names are loaded on first use (PEP 562 ``__getattr__``): ``import screenfem``
imports neither scipy nor skfem, gmsh, matplotlib or numba, so that
``screenfem --help`` answers at once; ``screenfem.X`` and ``from screenfem import X``
work as if everything had been imported eagerly.
"""

import importlib
import importlib.util
import sys
import types
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the eager imports, for type checkers and IDEs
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

#: submodule → the public names it defines (each imported on first access)
_SOURCES = {
    "_exceptions": ("FitConvergenceWarning", "NearResonanceWarning", "ResonanceError", "ToleranceError"),
    "analytic": (
        "RadialField", "bessel_resonances", "kappa_from_mu", "kappa_tilde_from_mu", "lam_from_poisson",
        "mu_from_kappa", "mu_from_kappa_tilde", "poisson_from_lam", "radial_displacement",
        "radial_displacement_derivative", "resonance_amplification"
    ),
    "ensemble": ("EnsembleFit", "fit_ensemble", "heterogeneity", "wilson_interval"),
    "fit": ("Branch", "KappaFit", "Model", "fit_kappa"),
    "fit_fem": ("LamMuFit", "fit_lam_mu"),
    "fit_odd": ("OddFit", "OddFree", "fit_odd"),
    "fit_shells": ("ShellFit", "fit_kappa_shells"),
    "geometry": ("Annulus", "Domain", "EllipticAnnulus", "OutlineDomain", "PerturbedAnnulus"),
    "inflation_io": ("InflationData", "inflation_from_dumps", "write_inflation_dumps"),
    "pipeline": ("Analysis", "analyse", "gate_from_positions"),
    "lammps_io": ("read_dump", "read_dumps", "write_dump", "write_extxyz"),
    "manufactured": ("ManufacturedField",),
    "meshing": ("grading_for", "mesh_geometry"),
    "odd": (
        "OddRadialField", "odd_coefficient_matrix", "odd_radial_displacement",
        "odd_radial_displacement_derivative"
    ),
    "profiles": ("RadialProfile", "coarse_grain", "profile_from_result", "radial_profile"),
    "radial": ("RadialConvergenceError", "RadialSolution", "solve_radial"),
    "response": ("Method", "Response", "response"),
    "runner": ("run_scene",),
    "scenes": ("Route", "Scene", "SceneError", "load_scene"),
    "tracks_io": ("inflation_from_tracks",),
    "solution": ("ErrorNorms", "Solution", "errors", "richardson_estimate"),
    "solve": ("solve",),
    "spectrum": ("Spectrum", "spectrum"),
}
_LAZY = {name: module for module, names in _SOURCES.items() for name in names}


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("screenfem")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0+unknown"


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name == "__version__":
        value = _version()
    elif not name.startswith("__") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        # a submodule (``screenfem.analytic``), as an eager ``import screenfem`` provided
        return importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """Keeps ``screenfem.solve`` the function when the submodule ``screenfem.solve`` is imported.

    Importing a submodule binds it as an attribute of the package; for the three submodules
    named like the function they define (``solve``, ``response``, ``spectrum``) the eager
    ``from .solve import solve`` rebound it to the function: so does this.
    """

    def __setattr__(self, name, value):
        if (isinstance(value, types.ModuleType) and _LAZY.get(name) == name
                and value.__name__ == f"{__name__}.{name}"):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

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
