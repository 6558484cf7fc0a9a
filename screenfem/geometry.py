"""Domains of the central-inflation problem, as plain frozen dataclasses.

A geometry only *describes* a domain (and validates the description); meshing
it is :mod:`screenfem.meshing`'s job, so constructing one never imports gmsh.
"""

from dataclasses import dataclass

from ._validate import check_radii

__all__ = ["Annulus"]


@dataclass(frozen=True)
class Annulus:
    """Annulus r_in < |x − center| < r_out.

    Parameters
    ----------
    r_in : float
        Inner radius: the inflated grain (length), > 0.
    r_out : float
        Outer radius: the container (length), > r_in.
    center : tuple of float
        Common centre of both circles (length).

    Examples
    --------
    >>> Annulus(0.1, 1.0).r_in
    0.1
    """

    r_in: float
    r_out: float
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        r_in, r_out = check_radii(self.r_in, self.r_out)
        object.__setattr__(self, "r_in", r_in)
        object.__setattr__(self, "r_out", r_out)
        object.__setattr__(self, "center", (float(self.center[0]), float(self.center[1])))

    @property
    def inner_center(self) -> tuple[float, float]:
        """Centre of the inner circle (where the grain is inflated)."""
        return self.center

    @property
    def is_axisymmetric(self) -> bool:
        """True: both circles share one centre."""
        return True

    def key(self) -> str:
        """A stable textual description used to key the mesh cache."""
        return f"annulus:r_in={self.r_in!r}:r_out={self.r_out!r}:c={self.center!r}"
