"""Rigid fit of two point sets (Kabsch / Horn): the one implementation used by measurement and
calibration.

Given points ``a_i`` and ``b_i`` (N, 3) and weights ``w_i``, the rotation R and translation t
minimising ``sum_i w_i |R a_i + t - b_i|^2`` are: centroids ``c_a = sum w_i a_i``, ``c_b``
likewise (weights normalised to sum 1); ``H = sum_i w_i (a_i - c_a)(b_i - c_b)^T = U S V^T``;
``R = V diag(1, 1, det(V U^T)) U^T`` (the sign term keeps R proper, never a reflection);
``t = c_b - R c_a``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError


def kabsch(points_from: ArrayLike, points_to: ArrayLike, weights: ArrayLike | None = None,
           check_degenerate: bool = True) -> NDArray[np.float64]:
    """Rigid transform T (4x4) minimising ``sum w |T p_from - p_to|^2`` (metres in, metres out).

    Args:
        points_from: (N, 3) points mapped by T.
        points_to: (N, 3) target points.
        weights: (N,) non-negative weights, default all 1.
        check_degenerate: raise when the points are (nearly) collinear, where the rotation about
            their line is undetermined; False returns the SVD's arbitrary choice (used where a
            caller only needs the residual, e.g. a delay scan that may meet a still arm).

    Returns:
        The 4x4 homogeneous transform ``[[R, t], [0, 1]]``.

    Raises:
        ModelError: (a ValueError) shapes differ or are not (N, 3), fewer than 3 points, or (with
            ``check_degenerate``) collinear points.
    """
    a = np.asarray(points_from, dtype=float)
    b = np.asarray(points_to, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != 3:
        raise ModelError(f"point sets must both be (N, 3), got {a.shape} and {b.shape}")
    if a.shape[0] < 3:
        raise ModelError(f"a rigid fit needs at least 3 points, got {a.shape[0]}")
    w = np.ones(a.shape[0]) if weights is None else np.asarray(weights, dtype=float)
    w = w / w.sum()
    ca, cb = w @ a, w @ b
    H = (a - ca).T @ ((b - cb) * w[:, None])
    U, s, Vt = np.linalg.svd(H)
    if check_degenerate and s[1] < 1e-9 * max(s[0], 1e-300):
        raise ModelError(
            "the points are (nearly) collinear: a rigid fit is not defined; move more joints"
        )
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = cb - R @ ca
    return T
