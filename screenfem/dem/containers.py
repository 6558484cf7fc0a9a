"""Fixed container walls: a circle (the paper's) or any closed outline."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CircularContainer", "Container", "PolygonContainer"]


@dataclass(frozen=True)
class CircularContainer:
    """Circular wall of radius ``radius`` (length units) centred at ``center`` (2,)."""

    radius: float
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not (self.radius > 0 and math.isfinite(self.radius)):
            raise ValueError(f"container radius={self.radius!r} is invalid; valid range: > 0")
        object.__setattr__(self, "center", (float(self.center[0]), float(self.center[1])))

    @property
    def area(self) -> float:
        """Enclosed area πR²."""
        return math.pi * self.radius**2

    @property
    def perimeter(self) -> float:
        """Wall length 2πR."""
        return 2.0 * math.pi * self.radius

    @property
    def mean_radius(self) -> float:
        """R itself."""
        return self.radius

    def outline(self, n: int = 256) -> np.ndarray:
        """Polygon through ``n`` points of the circle, shape (n, 2)."""
        t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        return np.c_[self.center[0] + self.radius * np.cos(t),
                     self.center[1] + self.radius * np.sin(t)]

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax)."""
        cx, cy = self.center
        return cx - self.radius, cy - self.radius, cx + self.radius, cy + self.radius

    def scaled(self, factor: float) -> CircularContainer:
        """Same centre, radius × ``factor``."""
        return CircularContainer(self.radius * factor, self.center)


@dataclass(frozen=True)
class PolygonContainer:
    """Wall along a closed polygon ``vertices`` (M, 2), counter-clockwise or not.

    For the perturbed containers meshed elsewhere in screenfem: pass the
    outline sampled finely (segments shorter than the disk radius).  A disk
    touches the wall at its single nearest outline point, which is exact for
    smooth outlines whose curvature radius exceeds the disk radius.
    """

    vertices: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(f"vertices must have shape (M >= 3, 2), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("vertices must be finite")
        if np.allclose(v[0], v[-1]):
            v = v[:-1]
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        if self.area <= 0:
            raise ValueError("outline encloses zero area")

    @property
    def _signed_area(self) -> float:
        x, y = self.vertices.T
        return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))

    @property
    def area(self) -> float:
        """Enclosed area (shoelace)."""
        return abs(self._signed_area)

    @property
    def perimeter(self) -> float:
        """Outline length."""
        return float(np.sum(np.linalg.norm(np.roll(self.vertices, -1, 0) - self.vertices, axis=1)))

    @property
    def center(self) -> tuple[float, float]:
        """Area centroid."""
        x, y = self.vertices.T
        c = x * np.roll(y, -1) - np.roll(x, -1) * y
        a6 = 6.0 * self._signed_area
        return (float(np.sum((x + np.roll(x, -1)) * c) / a6),
                float(np.sum((y + np.roll(y, -1)) * c) / a6))

    @property
    def mean_radius(self) -> float:
        """Mean distance of the outline from the centroid, weighted by arc length."""
        seg = np.roll(self.vertices, -1, 0) - self.vertices
        mid = self.vertices + 0.5 * seg
        w = np.linalg.norm(seg, axis=1)
        return float(np.sum(np.linalg.norm(mid - np.array(self.center), axis=1) * w) / np.sum(w))

    def outline(self, n: int | None = None) -> np.ndarray:
        """The vertices, shape (M, 2)."""
        return self.vertices.copy()

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax)."""
        lo = self.vertices.min(axis=0)
        hi = self.vertices.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def scaled(self, factor: float) -> PolygonContainer:
        """Scaled by ``factor`` about the centroid."""
        c = np.array(self.center)
        return PolygonContainer(c + factor * (self.vertices - c))

    def segments(self) -> np.ndarray:
        """(M, 4) rows (x_a, y_a, x_b, y_b)."""
        return np.c_[self.vertices, np.roll(self.vertices, -1, 0)]


Container = CircularContainer | PolygonContainer
