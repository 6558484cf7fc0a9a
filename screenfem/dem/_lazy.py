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
