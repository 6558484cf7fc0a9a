"""Discrete-element simulation of frictional disks (the paper's granular protocol).

Importing this package does not import numba; the kernels are compiled (or
loaded from numba's cache) the first time a simulation needs them.  Install
with ``pip install 'screenfem[dem]'``.
"""

from screenfem.dem.checkpoint import load_checkpoint, save_checkpoint
from screenfem.dem.containers import CircularContainer, PolygonContainer
from screenfem.dem.errors import BlowUpError, BufferOverflowError, ConvergenceError, DemError
from screenfem.dem.packing import Packing, random_packing
from screenfem.dem.params import ContactLaw, FireParams, Numerics
from screenfem.dem.progress import Progress
from screenfem.dem.inflation import inflate_center
from screenfem.dem.protocol import CompressionMethod, ProtocolParams, compress
from screenfem.dem.results import CompressionResult, InflationResult, find_rattlers
from screenfem.dem.system import ContactNetwork, DiskSystem, FireResult

__all__ = [
    "BlowUpError",
    "BufferOverflowError",
    "CircularContainer",
    "CompressionMethod",
    "CompressionResult",
    "ContactLaw",
    "ContactNetwork",
    "ConvergenceError",
    "DemError",
    "DiskSystem",
    "FireParams",
    "FireResult",
    "InflationResult",
    "Numerics",
    "Packing",
    "PolygonContainer",
    "Progress",
    "ProtocolParams",
    "compress",
    "find_rattlers",
    "inflate_center",
    "load_checkpoint",
    "random_packing",
    "save_checkpoint",
]
