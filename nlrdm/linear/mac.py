"""The modal assurance criterion (MAC) of mode shapes, the one correlation measure of the package."""

from __future__ import annotations

import numpy as np


def mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MAC matrix between the columns of two shape matrices.

    ``MAC_ij = |a_i^H b_j|^2 / ((a_i^H a_i) (b_j^H b_j))``: 1 for shapes that are scaled copies of
    each other, 0 for orthogonal ones.

    Parameters
    ----------
    a : ndarray, shape (n_dof,) or (n_dof, n_a)
        Real or complex shapes, one a column.
    b : ndarray, shape (n_dof,) or (n_dof, n_b)

    Returns
    -------
    ndarray, shape (n_a, n_b)
    """
    a, b = (np.asarray(x).reshape(len(x), -1) for x in (a, b))
    num = np.abs(a.conj().T @ b) ** 2
    return num / np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))
