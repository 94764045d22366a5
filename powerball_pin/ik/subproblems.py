"""Paden-Kahan subproblems, vectorised over N instances (NumPy), as the closed forms use them.

Notation: ``rot(k, theta)`` is the rotation by ``theta`` about the unit axis
``k``; for a vector ``p``, ``p_perp = p - (k . p) k``. Then
``rot(k, theta) p = (k . p) k + cos(theta) p_perp + sin(theta) k x p``, so every
subproblem below is linear in ``(cos theta, sin theta)``:

* subproblem 1, ``rot(k, theta) p1 = p2``:
  ``theta = atan2(k . (p1 x p2), p1_perp . p2_perp)`` (least squares when inexact);
* subproblem 3, ``|rot(k, theta) p1 - p2| = d``:
  ``A cos + B sin = C`` with ``A = p2 . p1_perp``, ``B = p2 . (k x p1)``,
  ``C = (|p1|^2 + |p2|^2 - d^2) / 2 - (k . p1)(k . p2)``;
* subproblem 4, ``h . rot(k, theta) p = d``:
  ``A = h . p_perp``, ``B = h . (k x p)``, ``C = d - (h . k)(k . p)``.

``A cos + B sin = C`` has the two roots ``atan2(B, A) +- arccos(C / hypot(A, B))``
(:func:`harmonic_roots`): none when ``|C| > hypot(A, B)``, one double root when
equal (a singular configuration: two branches meet).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

REACH_TOLERANCE = 1e-9
"""``|C| / hypot(A, B)`` up to 1 + this is clamped to 1 (round-off at a stretched elbow); beyond it
no root."""

DOUBLE_ROOT_TOLERANCE = 1e-12
"""The two roots count as one (double root, singular) when ``1 - |C| / hypot(A, B)`` is below this.
"""

FREE_TOLERANCE = 1e-12
"""``hypot(A, B)`` (m or 1), or a subproblem-1 vector's part normal to the axis, below this: the
angle does not change the equation (it is free, singular); the pose error of fixing it is below this
too."""


def dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise dot product of (..., 3) arrays (either may be a (3,) vector)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise cross product of (..., 3) arrays, broadcast (``np.cross`` costs ~150 us on small
    arrays)."""
    out = np.empty(np.broadcast_shapes(np.shape(a), np.shape(b)))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def harmonic_roots(
    a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], margin: float = 0.0
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
    NDArray[np.bool_],
    NDArray[np.bool_],
]:
    """Roots of ``a cos(t) + b sin(t) = c``: (plus, minus, solvable, double, free), all (N,).

    ``plus``/``minus`` are ``atan2(b, a) +- arccos(c / hypot(a, b))``; ``solvable`` False when no
    root exists; ``double`` where the roots coincide; ``free`` where ``hypot(a, b)`` vanishes (any
    t, if c ~ 0).
    """
    r = np.hypot(a, b)
    free = r < FREE_TOLERANCE
    ratio = c / np.where(free, 1.0, r)
    magnitude = np.abs(ratio)
    solvable = np.where(free, np.abs(c) < FREE_TOLERANCE, magnitude <= 1.0 + REACH_TOLERANCE)
    double = ~free & (magnitude >= 1.0 - DOUBLE_ROOT_TOLERANCE)
    centre = np.arctan2(b, a)
    spread = np.arccos(np.clip(ratio, -1.0, 1.0))
    spread[free] = 0.0
    if margin:  # away from both double roots (ratio +1: spread 0; ratio -1: spread pi)
        np.clip(spread, margin, np.pi - margin, out=spread)
    return centre + spread, centre - spread, solvable, double, free


def rotate(
    k: NDArray[np.float64], theta: NDArray[np.float64], p: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``rot(k, theta) p`` for an axis (3,), angles (N,) and vectors (N, 3) or (3,)."""
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    along = dot(p, k)[..., None] * k
    return along + c * (p - along) + s * cross(k, p)


def subproblem1(p1: NDArray[np.float64], p2: NDArray[np.float64], k: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """``theta`` with ``rot(k, theta) p1 = p2`` (N,), and where it is free (p1 or p2 on the axis).

    Taken as the difference of the two vectors' angles about ``k`` (each an ``atan2`` in the plane
    normal to ``k``), so the angle error is eps / |p_perp| rather than eps / (|p1_perp| |p2_perp|).
    """
    u = perpendicular(k)
    w = cross(k, u)
    u1, w1, u2, w2 = dot(p1, u), dot(p1, w), dot(p2, u), dot(p2, w)
    free = np.minimum(np.hypot(u1, w1), np.hypot(u2, w2)) < FREE_TOLERANCE
    return np.arctan2(w2, u2) - np.arctan2(w1, u1), free


def perpendicular(axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """A unit vector perpendicular to ``axis``."""
    other = np.eye(3)[int(np.argmin(np.abs(axis)))]
    v = cross(axis, other)
    return v / np.linalg.norm(v)


def subproblem3(
    p1: NDArray[np.float64],
    p2: NDArray[np.float64],
    k: NDArray[np.float64],
    d: NDArray[np.float64],
    margin: float = 0.0,
):
    """Roots of ``|rot(k, theta) p1 - p2| = d``: see :func:`harmonic_roots` (p1, p2 (N, 3) or (3,),
    d (N,))."""
    p1_along = dot(p1, k)
    p1_perp = p1 - p1_along[..., None] * k
    a = dot(p2, p1_perp)
    b = dot(p2, cross(k, p1))
    c = 0.5 * (dot(p1, p1) + dot(p2, p2) - d * d) - p1_along * dot(p2, k)
    a, b, c = np.broadcast_arrays(a, b, c)
    return harmonic_roots(a, b, c, margin)


def subproblem4(
    h: NDArray[np.float64],
    p: NDArray[np.float64],
    k: NDArray[np.float64],
    d: NDArray[np.float64],
    margin: float = 0.0,
):
    """Roots of ``h . rot(k, theta) p = d``: see :func:`harmonic_roots` (h, p (N, 3) or (3,), d
    (N,))."""
    p_along = dot(p, k)
    p_perp = p - p_along[..., None] * k
    a = dot(h, p_perp)
    b = dot(h, cross(k, p))
    c = d - dot(h, k) * p_along
    a, b, c = np.broadcast_arrays(a, b, c)
    return harmonic_roots(a, b, c, margin)
