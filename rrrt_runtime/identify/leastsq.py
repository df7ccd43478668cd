"""The linear algebra both identifications share (kinematic calibration, dynamic identification):
the column-scaled SVD of a weighted Jacobian or regressor, its rank, and the covariance of the
least-squares estimate from it."""
import numpy as np

from ..core.tolerances import IDENTIFIABLE_RCOND
from ..core.types import FloatArray


def scaled_svd(J: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int]:
    """(D, U, s, Vt, rank) of J D = U diag(s) Vt, D scaling J's columns to unit norm (1 for a zero
    one), so that the singular values compare parameters of different units; rank counts those
    above IDENTIFIABLE_RCOND of the largest."""
    norms = np.linalg.norm(J, axis=0)
    D = np.where(norms > 0, 1 / np.where(norms > 0, norms, 1.0), 1.0)
    U, s, Vt = np.linalg.svd(J * D, full_matrices=False)
    rank = int(np.count_nonzero(s > IDENTIFIABLE_RCOND * s[0])) if s[0] > 0 else 0
    return D, U, s, Vt, rank


def covariance(D: FloatArray, s: FloatArray, Vt: FloatArray, rank: int, variance: float) -> FloatArray:
    """variance · (JᵀJ)⁺ on the identifiable subspace, from scaled_svd's factors: the covariance of
    the least-squares estimate when the residuals have this variance (χ² / dof)."""
    V = Vt[:rank].T * D[:, None]
    return variance * (V / s[:rank] ** 2) @ V.T
