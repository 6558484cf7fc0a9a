"""A run directory of ``screenfem dem run``: what it holds and how to read it back.

    DIR/compressed.npz   the packing at the target P̃ (full state: resumable)
    DIR/inflation.npz    positions before / after / deflated / reference, the gate
    DIR/summary.json     packing quantities, the verdict and its diagnostics
    DIR/profile.json     the angle-averaged profile (bins with standard errors)
    DIR/fit.json         the κ̃ fit and model choice
    DIR/profile.png      bins, fitted Bessel profile, elasticity, verdict
    DIR/before.dump, DIR/after.dump   LAMMPS dumps of both states
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from screenfem.dem.results import CompressionResult, InflationResult

__all__ = ["DemRun", "RUN_FILES", "load_run"]

RUN_FILES = ("compressed.npz", "inflation.npz", "summary.json", "profile.json", "fit.json",
             "profile.png", "before.dump", "after.dump")


@dataclass(frozen=True)
class DemRun:
    """A finished run read back from its directory.

    ``compressed`` is loaded on first use only (it rebuilds the system, which
    compiles the kernels); ``inflation`` carries the gate (``inflation.check``).
    """

    path: Path
    inflation: InflationResult = field(repr=False)
    summary: dict = field(repr=False)

    @property
    def verdict(self) -> str | None:
        """The gate's verdict of the run."""
        return self.inflation.verdict

    @property
    def compressed(self) -> CompressionResult:
        """The compressed packing (rebuilds its system)."""
        from screenfem.dem.io import load_compression

        return load_compression(self.path / "compressed.npz")


def load_run(path: str | os.PathLike) -> DemRun:
    """Read a directory written by ``screenfem dem run`` (see the module docstring).

    Raises
    ------
    ValueError
        If ``path`` is not a finished run directory (names the missing file).
    """
    from screenfem.dem.io import load_inflation

    p = Path(path)
    if not p.is_dir():
        raise ValueError(f"{p}: not a directory (expected the --out DIR of screenfem dem run)")
    for name in ("inflation.npz", "summary.json"):
        if not (p / name).exists():
            raise ValueError(f"{p}: no {name}; not a finished `screenfem dem run` directory "
                             f"(resume it with --resume)")
    with open(p / "summary.json") as f:
        summary = json.load(f)
    return DemRun(path=p, inflation=load_inflation(p / "inflation.npz"), summary=summary)
