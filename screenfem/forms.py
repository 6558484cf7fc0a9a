r"""The three operators of the screened equation, assembled once per mesh and degree.

Weak form of :math:`\Delta\mathbf d + \lambda\nabla(\nabla\cdot\mathbf d) + \mu\mathbf d + \mathbf f = 0`:

.. math::
    \underbrace{\int\nabla\mathbf d:\nabla\mathbf v}_{A}
    + \lambda\underbrace{\int(\nabla\cdot\mathbf d)(\nabla\cdot\mathbf v)}_{B}
    - \mu\underbrace{\int\mathbf d\cdot\mathbf v}_{M} = \int\mathbf f\cdot\mathbf v,
    \qquad K(\lambda,\mu) = A + \lambda B - \mu M.

Vector fields are stored component-major, ``[d_x dofs…, d_y dofs…]``, on one
scalar Lagrange basis. All three vector operators then follow from four
scalar matrices on one sparsity pattern, ``D_ab = ∫∂_a φ_j ∂_b φ_i`` and
``M_s = ∫φ_j φ_i``:

.. math::
    A = \mathrm{diag}(D_{xx}+D_{yy},\,D_{xx}+D_{yy}),\quad
    B = \begin{pmatrix}D_{xx} & D_{xy}\\ D_{yx} & D_{yy}\end{pmatrix},\quad
    M = \mathrm{diag}(M_s, M_s),

assembled with one vectorised contraction over all local basis pairs instead
of one pass per bilinear form, so that sweeps over λ and μ cost a sparse sum
and a factorisation, never an assembly.
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

__all__ = ["Operators", "assemble_load", "assemble_operators", "lagrange_element"]

# Elements per chunk in the local contraction: bounds the temporary memory
# (Nb² × chunk × quadrature points doubles) independently of the mesh size.
_CHUNK = 8192


def lagrange_element(degree: int):
    """Scalar Lagrange triangle element of ``degree`` 1–6 (scikit-fem's P1–P4;
    P5/P6 from :mod:`screenfem._lagrange`, same node conventions)."""
    from ._validate import check_degree

    degree = check_degree(degree)
    import skfem

    if degree >= 5:
        from ._lagrange import lagrange_triangle

        return lagrange_triangle(degree)()
    elements = {
        1: skfem.ElementTriP1,
        2: skfem.ElementTriP2,
        3: skfem.ElementTriP3,
        4: skfem.ElementTriP4,
    }
    return elements[degree]()


def scalar_basis(mesh, degree: int, intorder: int | None = None):
    """CellBasis of the degree-``degree`` Lagrange element on ``mesh``.

    The default quadrature is exact for the stiffness on straight elements
    (2·degree) plus one order for the curved geometry (scikit-fem's triangle
    rules go up to order 19: enough for P6's 13 and for ``errors``' 2·6 + 4).
    """
    import skfem

    q = 2 * degree + 1 if intorder is None else intorder
    return skfem.CellBasis(mesh, lagrange_element(degree), intorder=q)


@dataclass(frozen=True, eq=False)
class Operators:
    """A, B, M of the module docstring for one mesh and degree (CSR, 2N × 2N).

    Attributes
    ----------
    basis : skfem.CellBasis
        The scalar basis; ``basis.N`` scalar DOFs per component.
    A, B, M : scipy.sparse.csr_matrix
        ∇:∇, div·div and mass operators, component-major ordering.
    seconds : float
        Wall time of the assembly.
    """

    basis: object
    A: sp.csr_matrix
    B: sp.csr_matrix
    M: sp.csr_matrix
    seconds: float = 0.0
    _pattern: tuple = field(default=(), repr=False)

    @property
    def n(self) -> int:
        """Scalar DOFs per component."""
        return self.basis.N

    def stiffness(self, lam: float, mu: float) -> sp.csr_matrix:
        """K = A + λB − μM."""
        return (self.A + lam * self.B - mu * self.M).tocsr()

    @property
    def E(self) -> sp.csr_matrix:
        """Odd operator ∫(ε d)·v with ε the rotation by +90°: [[0, −M_s], [M_s, 0]]."""
        n = self.n
        Ms = self.M[:n, :n]
        return sp.bmat([[None, -Ms], [Ms, None]], format="csr")

    def weighted_mass(self, weight) -> sp.csr_matrix:
        """∫ w(x) d·v for a callable w: points (2, ...) → values (...) (e.g. μ(x))."""
        basis = self.basis
        x = np.asarray(basis.global_coordinates())
        w = np.asarray(weight(x), dtype=float)
        if w.shape != x.shape[1:]:
            raise ValueError(f"mu(x) must return shape {x.shape[1:]} for points {x.shape}, got {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ValueError("mu(x) returned non-finite values")
        nb = basis.Nbfun
        phi = np.stack([np.asarray(basis.basis[i][0]) for i in range(nb)])
        local = np.einsum("ieq,jeq,eq->ije", phi, phi, w * basis.dx, optimize=True)
        indptr, indices, inverse = self._pattern
        data = np.bincount(inverse, weights=local.ravel(), minlength=len(indices))
        Ms = sp.csr_matrix((data, indices, indptr), shape=(self.n, self.n))
        return sp.block_diag([Ms, Ms], format="csr")


def _pattern(element_dofs: np.ndarray, n: int):
    """CSR pattern of the scalar matrices and the map from local entries into it."""
    nb = element_dofs.shape[0]
    rows = np.broadcast_to(element_dofs[:, None, :], (nb, nb, element_dofs.shape[1])).ravel()
    cols = np.broadcast_to(element_dofs[None, :, :], (nb, nb, element_dofs.shape[1])).ravel()
    keys = rows.astype(np.int64) * n + cols
    uniq, inverse = np.unique(keys, return_inverse=True)
    indptr = np.searchsorted(uniq // n, np.arange(n + 1))
    return indptr, (uniq % n).astype(np.int32), inverse


def _local_matrices(basis):
    """Local ∂_a φ_i ∂_b φ_j and φ_i φ_j integrals, shape (4, Nb, Nb, nelems)."""
    nb = basis.Nbfun
    dx = basis.dx
    ne = dx.shape[0]
    out = np.empty((4, nb, nb, ne))
    phi = np.stack([np.asarray(basis.basis[i][0]) for i in range(nb)])  # (Nb, ne, nq)
    grad = np.stack([basis.basis[i][0].grad for i in range(nb)])  # (Nb, 2, ne, nq)
    for s in range(0, ne, _CHUNK):
        e = slice(s, min(s + _CHUNK, ne))
        w = dx[e]
        gx, gy = grad[:, 0, e], grad[:, 1, e]
        out[0, :, :, e] = np.einsum("ieq,jeq,eq->ije", gx, gx, w, optimize=True)
        out[1, :, :, e] = np.einsum("ieq,jeq,eq->ije", gx, gy, w, optimize=True)
        out[2, :, :, e] = np.einsum("ieq,jeq,eq->ije", gy, gy, w, optimize=True)
        out[3, :, :, e] = np.einsum("ieq,jeq,eq->ije", phi[:, e], phi[:, e], w, optimize=True)
    return out


def assemble_operators(mesh, degree: int) -> Operators:
    """Assemble A, B and M (see module docstring) for ``mesh`` and ``degree``."""
    import time

    t0 = time.perf_counter()
    basis = scalar_basis(mesh, degree)
    n = basis.N
    indptr, indices, inverse = _pattern(basis.element_dofs, n)
    # local[k, i, j, e] belongs to (row element_dofs[i, e], col element_dofs[j, e]):
    # the same (i, j, e) order in which _pattern flattened its keys.
    local = _local_matrices(basis)
    nnz = len(indices)

    def csr(k):
        data = np.bincount(inverse, weights=local[k].ravel(), minlength=nnz)
        return sp.csr_matrix((data, indices, indptr), shape=(n, n))

    Dxx, Dxy, Dyy, Ms = (csr(k) for k in range(4))
    L = Dxx + Dyy
    A = sp.block_diag([L, L], format="csr")
    B = sp.bmat([[Dxx, Dxy], [Dxy.T, Dyy]], format="csr")
    M = sp.block_diag([Ms, Ms], format="csr")
    return Operators(basis, A, B, M, seconds=time.perf_counter() - t0,
                     _pattern=(indptr, indices, inverse))


def assemble_load(basis, body_force) -> np.ndarray:
    """∫ f·v for a callable f: (2, ...) points → (2, ...) force density; shape (2N,)."""
    x = np.asarray(basis.global_coordinates())  # (2, ne, nq)
    f = np.asarray(body_force(x), dtype=float)
    if f.shape != x.shape:
        raise ValueError(f"body_force must return shape {x.shape} for points of that shape, got {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError("body_force returned non-finite values")
    nb = basis.Nbfun
    phi = np.stack([np.asarray(basis.basis[i][0]) for i in range(nb)])  # (Nb, ne, nq)
    out = np.empty(2 * basis.N)
    for c in range(2):
        loc = np.einsum("ieq,eq,eq->ie", phi, f[c], basis.dx)
        out[c * basis.N:(c + 1) * basis.N] = np.bincount(
            basis.element_dofs.ravel(), weights=loc.ravel(), minlength=basis.N
        )
    return out
