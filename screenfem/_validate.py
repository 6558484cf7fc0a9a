"""Small input checks shared by the public functions.

Every check names the offending parameter and the valid range, so that a
physicist reading the traceback knows what to change.
"""

import math
from numbers import Real

import numpy as np

__all__ = ["check_degree", "check_finite", "check_in_range", "check_positive", "check_radii"]

#: Lagrange degrees the solver supports.
MAX_DEGREE = 6


def check_finite(name: str, value) -> float:
    """Return ``float(value)``; raise ValueError unless it is a finite real number."""
    if isinstance(value, bool) or not isinstance(value, Real | np.floating | np.integer):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def check_positive(name: str, value) -> float:
    """Return ``float(value)``; raise ValueError unless it is finite and > 0."""
    value = check_finite(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return value


def check_in_range(name: str, value, lo: float, hi: float, *, closed: bool = False) -> float:
    """Return ``float(value)``; raise ValueError unless lo < value < hi (or <= when closed)."""
    value = check_finite(name, value)
    ok = (lo <= value <= hi) if closed else (lo < value < hi)
    if not ok:
        br = ("[", "]") if closed else ("(", ")")
        raise ValueError(f"{name} must lie in {br[0]}{lo}, {hi}{br[1]}, got {value!r}")
    return value


def check_radii(r_in, r_out) -> tuple[float, float]:
    """Validate an inner/outer radius pair: 0 < r_in < r_out, both finite."""
    r_in = check_positive("r_in", r_in)
    r_out = check_finite("r_out", r_out)
    if not r_out > r_in:
        raise ValueError(f"r_out must be > r_in = {r_in!r}, got {r_out!r}")
    return r_in, r_out


def check_degree(degree) -> int:
    """Return ``int(degree)``; raise ValueError unless it is an integer Lagrange degree 1..6."""
    if (isinstance(degree, bool) or not isinstance(degree, int | np.integer)
            or not 1 <= degree <= MAX_DEGREE):
        raise ValueError(f"degree must be an integer 1..{MAX_DEGREE}, got {degree!r}")
    return int(degree)
