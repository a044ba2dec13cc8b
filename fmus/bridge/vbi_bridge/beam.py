"""Euler–Bernoulli beam finite elements: 2-node Hermite cubics, consistent mass, vertical supports.

DOFs per node are (deflection w, rotation dw/dx), global DOF 2·node + k. Pinned supports fix w,
fixed ones w and θ; elastic supports add springs on the diagonal of K.
Matrices are assembled from (n_el, 4, 4) element arrays in one vectorised COO scatter over the
free DOFs, kept both as scipy CSR (eigenvalues) and in LAPACK upper band storage (time stepping).
scipy is imported where it is first used, not with the module: the scenario checks import this
package for its limits and mesh readers only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .mesh import Mesh

if TYPE_CHECKING:
    import scipy.sparse

BANDWIDTH = 3  # upper bandwidth of any Hermite beam matrix in node order (4 DOFs per element)


def element_stiffness(length: np.ndarray, EI: np.ndarray) -> np.ndarray:
    """Bending stiffness matrices, shape (n_el, 4, 4)."""
    l = np.asarray(length, dtype=float)[:, None, None]
    unit = np.array([[12, 6, -12, 6], [6, 4, -6, 2], [-12, -6, 12, -6], [6, 2, -6, 4]], dtype=float)
    return (np.asarray(EI, dtype=float)[:, None, None] / l**3) * unit * _length_powers(l)


def element_mass(length: np.ndarray, mass_per_length: np.ndarray) -> np.ndarray:
    """Consistent mass matrices, shape (n_el, 4, 4)."""
    l = np.asarray(length, dtype=float)[:, None, None]
    unit = np.array([[156, 22, 54, -13], [22, 4, 13, -3], [54, 13, 156, -22], [-13, -3, -22, 4]], dtype=float)
    return (np.asarray(mass_per_length, dtype=float)[:, None, None] * l / 420.0) * unit * _length_powers(l)


def _length_powers(l: np.ndarray) -> np.ndarray:
    """l^(number of rotation indices) for each (i, j) entry."""
    rotation = np.array([0, 1, 0, 1])
    return l ** (rotation[:, None] + rotation[None, :])


class MatrixOverflowError(ValueError):
    """A beam matrix (or K + 4/h² M) overflows float64: the section is beyond any physical one."""

    def __init__(self, message: str, key: str):
        super().__init__(message)
        self.key = key  # the parameter whose term overflows: "EI" or "mass_per_length"


@dataclass(frozen=True)
class BandedMatrix:
    """A symmetric matrix in LAPACK upper band storage: ab[BANDWIDTH + i - j, j] = A[i, j]."""

    ab: np.ndarray  # (BANDWIDTH + 1, n), Fortran order

    @property
    def n(self) -> int:
        return self.ab.shape[1]

    def combine(self, other: BandedMatrix, a: float, b: float) -> BandedMatrix:
        """a·self + b·other."""
        return BandedMatrix(np.asfortranarray(a * self.ab + b * other.ab))

    def matvec(self, x: np.ndarray) -> np.ndarray:
        return (_SBMV or _sbmv())[0](BANDWIDTH, 1.0, self.ab, x)


_SBMV: list = []  # [BLAS dsbmv], fetched by the first product (`_sbmv`)


def _sbmv() -> list:
    import scipy.linalg

    _SBMV.append(scipy.linalg.blas.get_blas_funcs("sbmv", dtype=np.float64))
    return _SBMV


class Beam:
    """Stiffness and mass of a supported multi-span beam over its free DOFs."""

    def __init__(self, mesh: Mesh, EI, mass_per_length):
        """`EI`, `mass_per_length`: one value per span (or per element if of length n_el)."""
        self.mesh = mesh
        self.EI = _per_element(EI, mesh, "EI")
        self.mass_per_length = _per_element(mass_per_length, mesh, "mass_per_length")
        n_dof = 2 * len(mesh.nodes)
        fixed = mesh.constrained_dofs
        self.free = np.setdiff1d(np.arange(n_dof), fixed)
        # full DOF -> free DOF index, -1 where fixed
        self.dof_index = np.full(n_dof, -1)
        self.dof_index[self.free] = np.arange(len(self.free))
        first = 2 * np.arange(mesh.n_elements)
        self.element_dofs = first[:, None] + np.arange(4)[None, :]  # (n_el, 4) full DOFs
        lengths = mesh.element_lengths
        with np.errstate(over="ignore", invalid="ignore"):
            stiffness, mass = element_stiffness(lengths, self.EI), element_mass(lengths, self.mass_per_length)
        if not (np.isfinite(stiffness).all() and np.isfinite(mass).all()):
            raise MatrixOverflowError(
                f"the element matrices overflow float64 (EI up to {self.EI.max():g} N m^2, "
                f"mass_per_length up to {self.mass_per_length.max():g} kg/m, elements down to "
                f"{lengths.min():g} m): beyond any physical section",
                "EI" if not np.isfinite(stiffness).all() else "mass_per_length",
            )
        self._triplets_K = self._triplets(stiffness)
        spring_dofs, spring_values = mesh.springs
        if len(spring_dofs):  # elastic supports: diagonal entries after the element ones
            free_spring = self.dof_index[spring_dofs]
            self._triplets_K = tuple(
                np.concatenate((t, extra))
                for t, extra in zip(self._triplets_K, (free_spring, free_spring, spring_values))
            )
        self._triplets_M = self._triplets(mass)

    @property
    def n_free(self) -> int:
        return len(self.free)

    def _triplets(self, element: np.ndarray):
        rows = np.repeat(self.element_dofs, 4, axis=1).ravel()
        cols = np.tile(self.element_dofs, (1, 4)).ravel()
        values = element.reshape(len(element), 16).ravel()
        i, j = self.dof_index[rows], self.dof_index[cols]
        keep = (i >= 0) & (j >= 0)
        return i[keep], j[keep], values[keep]

    def stiffness(self) -> scipy.sparse.csr_matrix:
        return self._csr(*self._triplets_K)

    def mass(self) -> scipy.sparse.csr_matrix:
        return self._csr(*self._triplets_M)

    def stiffness_banded(self) -> BandedMatrix:
        return self._banded(*self._triplets_K)

    def mass_banded(self) -> BandedMatrix:
        return self._banded(*self._triplets_M)

    def _csr(self, i, j, v) -> scipy.sparse.csr_matrix:
        import scipy.sparse

        n = self.n_free
        return scipy.sparse.coo_matrix((v, (i, j)), shape=(n, n)).tocsr()

    def _banded(self, i, j, v) -> BandedMatrix:
        n = self.n_free
        upper = i <= j
        if np.any(j - i > BANDWIDTH):
            raise AssertionError("beam matrix wider than its band")
        flat = (BANDWIDTH + i[upper] - j[upper]) * n + j[upper]
        ab = np.bincount(flat, weights=v[upper], minlength=(BANDWIDTH + 1) * n)
        return BandedMatrix(np.asfortranarray(ab.reshape(BANDWIDTH + 1, n)))

    def natural_frequencies(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """The lowest `count` circular frequencies ω (rad/s) and mass-normalised mode shapes (n_free, count)."""
        n = self.n_free
        if not 1 <= count <= n:
            raise ValueError(f"asked for {count} modes of a beam with {n} free DOFs")
        import scipy.linalg
        import scipy.sparse.linalg

        K, M = self.stiffness(), self.mass()
        if n <= 400 or count > n // 4:
            eigenvalues, shapes = scipy.linalg.eigh(K.toarray(), M.toarray(), subset_by_index=[0, count - 1])
        else:
            eigenvalues, shapes = scipy.sparse.linalg.eigsh(
                K.tocsc(), k=count, M=M.tocsc(), sigma=0.0, which="LM"
            )
            order = np.argsort(eigenvalues)
            eigenvalues, shapes = eigenvalues[order], shapes[:, order]
            shapes = shapes / np.sqrt(np.einsum("ik,ik->k", shapes, M @ shapes))
        return np.sqrt(np.maximum(eigenvalues, 0.0)), shapes

    def element_forces(self, u_full: np.ndarray) -> np.ndarray:
        """K_e u_e per element (n_el, 4) for a full-DOF vector (used for support reactions)."""
        return np.einsum(
            "eij,ej->ei", element_stiffness(self.mesh.element_lengths, self.EI), u_full[self.element_dofs]
        )


def _per_element(values, mesh: Mesh, name: str) -> np.ndarray:
    values = np.asarray(values, dtype=float).ravel()
    if len(values) == len(mesh.span_lengths):
        values = values[mesh.element_span]
    elif len(values) != mesh.n_elements:
        raise ValueError(f"{name}: give one value per span ({len(mesh.span_lengths)}) or per element")
    if np.any(~np.isfinite(values)) or np.any(values <= 0):
        raise ValueError(f"{name} must be positive, got {values.tolist()}")
    return values
