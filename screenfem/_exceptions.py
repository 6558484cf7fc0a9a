"""Exceptions and warnings raised by screenfem."""

__all__ = ["NearResonanceWarning", "ResonanceError", "ToleranceError"]


class ResonanceError(ValueError):
    """The problem is singular (or numerically singular) at the requested parameters.

    Raised when μ coincides with an eigenvalue of the operator, so that the
    boundary-value problem has no unique solution and any returned field would
    be dominated by round-off amplified by the inverse distance to resonance.
    """


class NearResonanceWarning(UserWarning):
    """μ lies close to an eigenvalue; the response is amplified by the stated factor."""


class ToleranceError(RuntimeError):
    """A requested accuracy (``solve(..., tol=)``) could not be reached or verified."""
