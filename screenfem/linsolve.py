"""Sparse direct factorisations behind one small interface.

MKL PARDISO (through pypardiso) was ~10× faster than SciPy's SuperLU on these
systems when measured here, so it is the default where installed; SuperLU is
the fallback. A factorisation is kept and reused for every right-hand side
(inverse iteration for the resonance estimate, sweeps at fixed (λ, μ)).
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["Factorization", "factorize", "available_backends"]


def _has_pardiso() -> bool:
    try:
        import pypardiso  # noqa: F401
    except ImportError:
        return False
    return True


def available_backends() -> list[str]:
    """Names of the usable backends, fastest first."""
    return (["pardiso"] if _has_pardiso() else []) + ["superlu"]


@dataclass(eq=False)
class Factorization:
    """A factorised square sparse matrix K; ``solve(b)`` returns K⁻¹b.

    Attributes
    ----------
    backend : str
        ``"pardiso"`` or ``"superlu"``.
    shape : tuple of int
    memory_bytes : int
        Peak memory of the factorisation as reported by the solver (0 if unknown).
    """

    backend: str
    shape: tuple
    _solve: object = field(repr=False)
    memory_bytes: int = 0

    def solve(self, b: np.ndarray) -> np.ndarray:
        """K⁻¹ b for b of shape (n,) or (n, k)."""
        return self._solve(np.asarray(b, dtype=float))


def _pardiso(K):
    import os

    import pypardiso

    solver = pypardiso.PyPardisoSolver()  # MKL defaults: METIS ordering, pivot perturbation
    # Each new PyPardisoSolver globs the whole environment for mkl_rt (~0.2 s
    # measured, more than a small solve): remember the library it found.
    os.environ.setdefault("PYPARDISO_MKL_RT", solver.libmkl._name)
    K = sp.csr_matrix(K)
    K.sort_indices()
    solver.factorize(K)
    # iparm(15): peak of the analysis; iparm(16) + iparm(17): factor + solve (KiB)
    kib = max(solver.get_iparm(15), solver.get_iparm(16) + solver.get_iparm(17))
    return (lambda b: solver.solve(K, b)), 1024 * int(kib)


def _superlu(K):
    lu = spla.splu(sp.csc_matrix(K), permc_spec="COLAMD")
    nbytes = (lu.L.nnz + lu.U.nnz) * 12  # float64 value + int32 index per entry
    return lu.solve, nbytes


def factorize(K, *, backend: str | None = None) -> Factorization:
    """Factorise ``K`` with the given backend (default: the fastest available)."""
    name = backend or available_backends()[0]
    makers = {"pardiso": _pardiso, "superlu": _superlu}
    if name not in makers or name not in available_backends():
        raise ValueError(f"backend must be one of {available_backends()}, got {name!r}")
    solve, nbytes = makers[name](K)
    return Factorization(name, K.shape, solve, nbytes)
