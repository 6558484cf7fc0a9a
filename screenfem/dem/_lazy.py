"""Lazy access to the numba kernels, so that importing screenfem never imports numba."""

from types import ModuleType


def kernels() -> ModuleType:
    """Return :mod:`screenfem.dem._kernels`, compiling (or loading cached) kernels."""
    try:
        from screenfem.dem import _kernels
    except ImportError as e:
        raise ImportError(
            "screenfem.dem needs numba for its kernels: pip install 'screenfem[dem]'"
        ) from e
    return _kernels


def kernels_cached() -> bool:
    """True if numba's on-disk cache already holds compiled kernels (no first-run compile)."""
    import os
    from pathlib import Path

    if "screenfem.dem._kernels" in __import__("sys").modules:
        return True
    root = os.environ.get("NUMBA_CACHE_DIR")
    here = Path(__file__).parent / "__pycache__"
    places = [here] if not root else list(Path(root).rglob("*screenfem*dem*"))
    return any(any(p.glob("_kernels*.nbi")) for p in places if p.is_dir())


def warm_kernels() -> None:
    """Compile (or load) every DEM kernel once, in this process.

    numba's on-disk cache is not safe against several processes compiling the
    same kernels at once: concurrent first compilations (pytest-xdist workers,
    Dask workers, subprocesses) left cache entries that segfaulted when loaded
    (seen in a fresh clone). Call this in the parent before starting workers:
    they then only read the cache. A tiny protocol run touches every kernel
    (packing, lists, MD, FIRE, contacts, serial and threaded force passes).
    """
    import numpy as np

    from screenfem.dem.packing import random_packing
    from screenfem.dem.params import ContactLaw, Numerics
    from screenfem.dem.progress import Progress
    from screenfem.dem.protocol import ProtocolParams, compress
    from screenfem.dem.inflation import inflate_center
    from screenfem.dem.system import DiskSystem

    quiet = Progress(force=False)
    c = compress(random_packing(60, seed=1), ProtocolParams(pressure=1e-5), progress=quiet)
    inflate_center(c, progress=quiet)
    pk = c.packing
    for threads in (1, 2):
        s = DiskSystem(pk.positions, pk.radii, pk.container, ContactLaw(), Numerics(dt=1e-4),
                       threads=threads)
        s.set_velocities(np.full((pk.n, 2), 1e-3), np.zeros(pk.n))
        s.run(5)
        s.relax(max_steps=5)
        s.contacts()
