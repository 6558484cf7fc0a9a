"""Exceptions of the DEM: each names the parameter to change."""

__all__ = ["BlowUpError", "BufferOverflowError", "ConvergenceError", "DemError"]


class DemError(RuntimeError):
    """Base class of DEM failures."""


class BlowUpError(DemError):
    """Overlaps or displacements beyond the linear regime: dt is too large."""


class BufferOverflowError(DemError):
    """A fixed-capacity buffer (neighbour list, wall list) is too small."""


class ConvergenceError(DemError):
    """A relaxation or a pressure search did not reach its tolerance."""
