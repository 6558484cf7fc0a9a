"""A one-line progress display on a terminal, silent otherwise."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Rewrites one status line on ``stream`` if it is a TTY (or ``force``).

    Shows the protocol stage, P̃ against its target, the residual force and
    the FIRE steps; throttled to ``interval`` seconds.
    """

    def __init__(self, stream: TextIO | None = None, interval: float = 0.5,
                 force: bool | None = None):
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", lambda: False)()
        self.enabled = isatty if force is None else force
        self.interval = interval
        self._last = 0.0
        self._t0 = time.monotonic()

    def _due(self, force_draw: bool) -> bool:
        """True (and the clock reset) if enabled and a redraw is due."""
        if not self.enabled:
            return False
        now = time.monotonic()
        if not force_draw and now - self._last < self.interval:
            return False
        self._last = now
        return True

    def update(self, stage: str, pressure: float | None, target: float, residual: float,
               steps: int, force_draw: bool = False) -> None:
        """Redraw the line (at most every ``interval`` s unless ``force_draw``)."""
        if not self._due(force_draw):
            return
        now = self._last
        p = "   n/a   " if pressure is None else f"{pressure:9.3e}"
        frac = 0.0 if pressure is None or target <= 0 else min(pressure / target, 9.99)
        bar = "#" * int(min(frac, 1.0) * 20)
        self.stream.write(f"\r[{bar:<20}] {stage:<8} P~={p} target={target:.3e} "
                          f"max|F|={residual:9.3e} steps={steps:>9d} "
                          f"t={now - self._t0:7.1f}s")
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
