"""Small dense linear algebra for numba kernels (matrices of size 1 to 9)."""

import numba
import numpy as np

CONDITION_LIMIT = 1e10
"""A small matrix whose 1-norm condition estimate exceeds this is treated as singular."""

REFINE_LIMIT = 1e6
"""Above this condition estimate a small inverse is refined by Newton-Schulz steps."""


@numba.njit(cache=True)
def invert_in_place(matrix, inverse):
    """Gauss-Jordan inverse with partial pivoting; returns the 1-norm condition number.

    matrix (k, k) is overwritten; inverse (k, k) receives the inverse. Returns
    ``inf`` when a pivot vanishes (inverse then undefined).
    """
    k = matrix.shape[0]
    norm = 0.0
    for j in range(k):
        column = 0.0
        for i in range(k):
            column += abs(matrix[i, j])
        norm = max(norm, column)
    for i in range(k):
        for j in range(k):
            inverse[i, j] = 1.0 if i == j else 0.0
    for col in range(k):
        pivot = col
        for row in range(col + 1, k):
            if abs(matrix[row, col]) > abs(matrix[pivot, col]):
                pivot = row
        if abs(matrix[pivot, col]) <= 1e-300 or not np.isfinite(matrix[pivot, col]):
            return np.inf
        if pivot != col:
            for j in range(k):
                matrix[col, j], matrix[pivot, j] = matrix[pivot, j], matrix[col, j]
                inverse[col, j], inverse[pivot, j] = inverse[pivot, j], inverse[col, j]
        scale = 1.0 / matrix[col, col]
        for j in range(k):
            matrix[col, j] *= scale
            inverse[col, j] *= scale
        for row in range(k):
            if row != col:
                factor = matrix[row, col]
                if factor != 0.0:
                    for j in range(k):
                        matrix[row, j] -= factor * matrix[col, j]
                        inverse[row, j] -= factor * inverse[col, j]
    inverse_norm = 0.0
    for j in range(k):
        column = 0.0
        for i in range(k):
            column += abs(inverse[i, j])
        inverse_norm = max(inverse_norm, column)
    return norm * inverse_norm


@numba.njit(cache=True)
def robust_inverse(matrix, inverse):
    """Inverse of a small matrix, or its pseudo-inverse when it is (nearly) singular.

    Two Newton-Schulz steps refine the inverse of a badly conditioned (but
    regular) matrix. Returns True when the pseudo-inverse fallback was
    used. ``matrix`` is kept.
    """
    work = matrix.copy()
    condition = invert_in_place(work, inverse)
    if condition < REFINE_LIMIT:
        return False
    if condition < CONDITION_LIMIT:
        for _ in range(2):  # Newton-Schulz refinement X <- X (2 I - Q X)
            inverse[:, :] = 2.0 * inverse - inverse @ matrix @ inverse
        return False
    inverse[:, :] = np.linalg.pinv(matrix, rcond=1e-10)
    return True


@numba.njit(cache=True)
def symmetric_inverse_small(matrix, inverse):
    """Closed-form inverse of a 1x1, 2x2 or 3x3 symmetric matrix; returns the determinant."""
    d = matrix.shape[0]
    if d == 1:
        det = matrix[0, 0]
        inverse[0, 0] = 1.0 / det
        return det
    if d == 2:
        det = matrix[0, 0] * matrix[1, 1] - matrix[0, 1] * matrix[1, 0]
        inverse[0, 0] = matrix[1, 1] / det
        inverse[1, 1] = matrix[0, 0] / det
        inverse[0, 1] = -matrix[0, 1] / det
        inverse[1, 0] = -matrix[1, 0] / det
        return det
    a, b, c = matrix[0, 0], matrix[0, 1], matrix[0, 2]
    e, f, i = matrix[1, 1], matrix[1, 2], matrix[2, 2]
    c00 = e * i - f * f
    c01 = c * f - b * i
    c02 = b * f - c * e
    det = a * c00 + b * c01 + c * c02
    inverse[0, 0] = c00 / det
    inverse[0, 1] = c01 / det
    inverse[0, 2] = c02 / det
    inverse[1, 0] = c01 / det
    inverse[1, 1] = (a * i - c * c) / det
    inverse[1, 2] = (b * c - a * f) / det
    inverse[2, 0] = c02 / det
    inverse[2, 1] = (b * c - a * f) / det
    inverse[2, 2] = (a * e - b * b) / det
    return det
