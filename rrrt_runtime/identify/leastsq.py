"""The linear algebra both identifications share (kinematic calibration, dynamic identification):
the column-scaled SVD of a weighted Jacobian or regressor, its rank, and the covariance of the
least-squares estimate from it."""
import numpy as np

from ..core.tolerances import IDENTIFIABLE_RCOND
from ..core.types import FloatArray

#: CholeskyQR2 makes Q orthonormal to rounding for κ up to about 1e8 (Yamamoto et al. 2015): a
#: matrix beyond this κ goes to LAPACK's SVD (a calibration's unidentifiable combinations, say).
CHOLESKY_QR_COND = 1e7


def scaled_svd(J: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int]:
    """(D, U, s, Vt, rank) of J D = U diag(s) Vt, D scaling J's columns to unit norm (1 for a zero
    one), so that the singular values compare parameters of different units; rank counts those
    above IDENTIFIABLE_RCOND of the largest."""
    norms = np.linalg.norm(J, axis=0)
    D = np.where(norms > 0, 1 / np.where(norms > 0, norms, 1.0), 1.0)
    U, s, Vt = _svd(J * D)
    rank = int(np.count_nonzero(s > IDENTIFIABLE_RCOND * s[0])) if s[0] > 0 else 0
    return D, U, s, Vt, rank


def covariance(D: FloatArray, s: FloatArray, Vt: FloatArray, rank: int, variance: float) -> FloatArray:
    """variance · (JᵀJ)⁺ on the identifiable subspace, from scaled_svd's factors: the covariance of
    the least-squares estimate when the residuals have this variance (χ² / dof)."""
    V = Vt[:rank].T * D[:, None]
    return variance * (V / s[:rank] ** 2) @ V.T


def _svd(B: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The thin SVD of B. A tall B (many more rows than columns, such as a regressor stacked over
    thousands of samples) is first reduced by CholeskyQR2 (B = Q R from the Cholesky factor of BᵀB,
    twice, which makes Q orthonormal to rounding for κ(B) up to about 1e8; Yamamoto et al. 2015),
    then R's SVD gives B's. Its products are einsum's loops: LAPACK's tall QR or SVD, and BLAS's
    threaded products of this shape, are ten to a hundred times slower on a loaded two-core machine.
    A B too ill-conditioned for it (κ above CHOLESKY_QR_COND) falls back to LAPACK's SVD."""
    rows, columns = B.shape
    if rows > 4 * columns:
        try:
            Q, R = B, np.eye(columns)
            for _ in range(2):
                C = np.linalg.cholesky(np.einsum("ij,ik->jk", Q, Q)).T
                if np.linalg.cond(C) > CHOLESKY_QR_COND:  # (nearly) rank-deficient: Q would not be orthonormal
                    raise np.linalg.LinAlgError
                Q, R = np.einsum("ij,jk->ik", Q, np.linalg.inv(C)), C @ R
            u, s, vt = np.linalg.svd(R)
            return np.einsum("ij,jk->ik", Q, u), s, vt
        except np.linalg.LinAlgError:
            pass
    U, s, Vt = np.linalg.svd(B, full_matrices=False)
    return U, s, Vt
