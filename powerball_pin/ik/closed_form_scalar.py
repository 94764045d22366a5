"""The closed forms of :mod:`powerball_pin.ik.closed_form` for ONE pose, in scalar ``math`` code.

Same equations, same roots, same branch order and flags as the vectorised
version (which the batch uses and the tests compare against), written on
plain floats and 3-tuples so that a single pose costs tens of microseconds
instead of the ~200 NumPy calls of the vectorised form. Per-chain constants
(axes, offsets, a basis normal to each axis) are computed once
(:func:`scalar_chain`). A branch whose subproblem ratio is within
:data:`POLISH_RATIO` of a double root (where ``arccos`` loses digits) is
marked for the Newton polish.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from .analytic import SEED_ELBOW_MARGIN
from .chain import Chain
from .subproblems import DOUBLE_ROOT_TOLERANCE, FREE_TOLERANCE, REACH_TOLERANCE, perpendicular
from .topology import TOPOLOGIES

POLISH_RATIO = 1e-6
"""``1 - |C| / hypot(A, B)`` below this: the arccos is ill-conditioned, the branch is polished by Newton steps."""

Vector = tuple[float, float, float]
Matrix = tuple[Vector, Vector, Vector]  # rows


class ScalarChain(NamedTuple):
    h: tuple[Vector, ...]
    p: tuple[Vector, ...]
    rotation_tool_transposed: Matrix
    bases: tuple[tuple[Vector, Vector], ...]  # per axis: (u, w), unit vectors normal to it, w = h x u
    signs: tuple[float, float]  # h2 . h3, h2 . h4 (UR family)
    v6: Vector  # a unit vector normal to h6 (OPW q6)
    v2: Vector  # a unit vector normal to h2 (UR phi)


class ScalarBranch(NamedTuple):
    """One branch: ``q`` (6 angles in [-pi, pi], or None if ``failed``), ``singular``, ``duplicate_of``
    (-1 or a branch index), ``failed`` ("" or the joint without a root), ``rough`` (to polish),
    ``singularity`` (which subproblems are at a double root, e.g. "elbow (q3 double root)")."""

    q: tuple[float, ...] | None
    singular: bool
    duplicate_of: int
    failed: str
    rough: bool
    singularity: str = ""


_STAGE_WORDS = {"s": "shoulder (q1", "e": "elbow (q3", "w": "wrist (q5"}


def _vector(x) -> Vector:
    return (float(x[0]), float(x[1]), float(x[2]))


@lru_cache(maxsize=32)
def _cached(key: bytes, h: bytes, p: bytes, rotation: bytes) -> ScalarChain:
    del key
    h_array = np.frombuffer(h).reshape(6, 3)
    p_array = np.frombuffer(p).reshape(7, 3)
    rotation_array = np.frombuffer(rotation).reshape(3, 3)
    bases = []
    for axis in h_array:
        u = perpendicular(axis)
        bases.append((_vector(u), _vector(np.cross(axis, u))))
    return ScalarChain(tuple(_vector(x) for x in h_array), tuple(_vector(x) for x in p_array),
                       tuple(_vector(x) for x in rotation_array.T),  # type: ignore[arg-type]
                       tuple(bases), (float(np.sign(h_array[1] @ h_array[2])), float(np.sign(h_array[1] @ h_array[3]))),
                       _vector(perpendicular(h_array[5])), _vector(perpendicular(h_array[1])))


def scalar_chain(chain: Chain) -> ScalarChain:
    """The chain's constants as floats (cached per chain values)."""
    h, p, r = (np.ascontiguousarray(x, dtype=float) for x in (chain.h, chain.p, chain.rotation_tool))
    return _cached(h.tobytes() + p.tobytes() + r.tobytes(), h.tobytes(), p.tobytes(), r.tobytes())


def _dot(a: Vector, b: Vector) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vector, b: Vector) -> Vector:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _rotate(k: Vector, t: float, p: Vector) -> Vector:
    c, s = math.cos(t), math.sin(t)
    along = _dot(p, k) * (1.0 - c)
    kp = _cross(k, p)
    return (along * k[0] + c * p[0] + s * kp[0], along * k[1] + c * p[1] + s * kp[1],
            along * k[2] + c * p[2] + s * kp[2])


def _rotation(k: Vector, t: float) -> Matrix:
    c, s = math.cos(t), math.sin(t)
    v = 1.0 - c
    x, y, z = k
    return ((c + x * x * v, x * y * v - z * s, x * z * v + y * s),
            (y * x * v + z * s, c + y * y * v, y * z * v - x * s),
            (z * x * v - y * s, z * y * v + x * s, c + z * z * v))


def _matmul(a: Matrix, b: Matrix) -> Matrix:
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = b
    return ((a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21, a00 * b02 + a01 * b12 + a02 * b22),
            (a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21, a10 * b02 + a11 * b12 + a12 * b22),
            (a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11 + a22 * b21, a20 * b02 + a21 * b12 + a22 * b22))


def _transpose(a: Matrix) -> Matrix:
    return tuple(zip(*a, strict=True))  # type: ignore[return-value]


def _apply(a: Matrix, v: Vector) -> Vector:
    return (_dot(a[0], v), _dot(a[1], v), _dot(a[2], v))


def _harmonic(a: float, b: float, c: float, margin: float):
    """(plus, minus, solvable, double, free, rough) of ``a cos t + b sin t = c`` (as harmonic_roots)."""
    r = math.hypot(a, b)
    free = r < FREE_TOLERANCE
    ratio = c if free else c / r
    magnitude = abs(ratio)
    solvable = abs(c) < FREE_TOLERANCE if free else magnitude <= 1.0 + REACH_TOLERANCE
    double = not free and magnitude >= 1.0 - DOUBLE_ROOT_TOLERANCE
    centre = math.atan2(b, a)
    spread = 0.0 if free else math.acos(max(-1.0, min(1.0, ratio)))
    if margin:
        spread = max(margin, min(math.pi - margin, spread))
    return centre + spread, centre - spread, solvable, double, free, magnitude >= 1.0 - POLISH_RATIO


def _sp1(p1: Vector, p2: Vector, basis: tuple[Vector, Vector]) -> tuple[float, bool]:
    u, w = basis
    u1, w1, u2, w2 = _dot(p1, u), _dot(p1, w), _dot(p2, u), _dot(p2, w)
    free = min(math.hypot(u1, w1), math.hypot(u2, w2)) < FREE_TOLERANCE
    return math.atan2(w2, u2) - math.atan2(w1, u1), free


def _sp3(p1: Vector, p2: Vector, k: Vector, d: float, margin: float):
    along = _dot(p1, k)
    perp = (p1[0] - along * k[0], p1[1] - along * k[1], p1[2] - along * k[2])
    c = 0.5 * (_dot(p1, p1) + _dot(p2, p2) - d * d) - along * _dot(p2, k)
    return _harmonic(_dot(p2, perp), _dot(p2, _cross(k, p1)), c, margin)


def _sp4(h: Vector, p: Vector, k: Vector, d: float, margin: float):
    along = _dot(p, k)
    perp = (p[0] - along * k[0], p[1] - along * k[1], p[2] - along * k[2])
    return _harmonic(_dot(h, perp), _dot(h, _cross(k, p)), d - _dot(h, k) * along, margin)


TWO_PI = 2.0 * math.pi
_NO_LEVELS: frozenset[int] = frozenset()


def _levels(first: bool, second: bool, third: bool) -> frozenset[int]:
    """The stages (0, 1, 2) at a double root."""
    if not (first or second or third):
        return _NO_LEVELS
    return frozenset(level for level, flag in enumerate((first, second, third)) if flag)


@lru_cache(maxsize=4)
def _layout(order: str) -> tuple[tuple[tuple[int, int, int], ...], dict[tuple[int, int, int], int]]:
    """Per TOPOLOGIES index the stage-root key (root bit 0 = '+') for stages in ``order``, and its inverse."""
    keys: list[tuple[int, int, int]] = []
    for code in TOPOLOGIES:
        bits = dict(zip("wes", code, strict=True))
        first, second, third = (1 - int(bits[stage]) for stage in order)
        keys.append((first, second, third))
    return tuple(keys), {key: k for k, key in enumerate(keys)}


def _collect(nodes: dict, order: str) -> list[ScalarBranch]:
    """Branches in TOPOLOGIES order from ``nodes[(b0, b1, b2)] = (q, singular, failed, rough, doubles)``
    with the stages in ``order`` (root bit 0 = '+'); ``doubles`` the stages (0, 1, 2) at a double root."""
    keys, index = _layout(order)
    branches = []
    for key in keys:
        q, singular, failed, rough, doubles = nodes[key]
        duplicate = -1
        if singular and not failed:
            canonical = key
            for level in range(3):  # the '-' root of a double stage coincides with the '+' one
                if level in nodes[canonical][4]:
                    canonical = (0, canonical[1], canonical[2]) if level == 0 else \
                        (canonical[0], 0, canonical[2]) if level == 1 else (canonical[0], canonical[1], 0)
            if canonical != key:
                duplicate = index[canonical]
        words = ", ".join(f"{_STAGE_WORDS[order[level]]} double root)" for level in sorted(doubles)) \
            if singular and not failed else ""
        branches.append(ScalarBranch(None if failed else q, singular and not failed, duplicate, failed, rough, words))
    return branches


def solve_opw_scalar(chain: ScalarChain, rows, previous=None, seeding: bool = False) -> list[ScalarBranch]:
    """Eight OPW branches of one flange pose (``rows``: the 3x4 or 4x4 rows, base frame)."""
    h, p = chain.h, chain.p
    margin = SEED_ELBOW_MARGIN if seeding else 0.0
    rotation = (tuple(rows[0][:3]), tuple(rows[1][:3]), tuple(rows[2][:3]))
    r06 = _matmul(rotation, chain.rotation_tool_transposed)  # R R_6T^T
    tool = _apply(r06, p[6])
    x = (rows[0][3] - tool[0] - p[0][0], rows[1][3] - tool[1] - p[0][1], rows[2][3] - tool[2] - p[0][2])
    delta = _dot(h[1], (p[1][0] + p[2][0] + p[3][0], p[1][1] + p[2][1] + p[3][1], p[1][2] + p[2][2] + p[3][2]))
    nodes = {}
    plus1, minus1, ok1, double1, free1, rough1 = _sp4(x, h[1], h[0], delta, margin)
    minus_p23 = (-p[2][0], -p[2][1], -p[2][2])
    for s, q1 in enumerate((plus1, minus1)):
        if free1:
            q1 = previous[0] if previous is not None else 0.0
        rotated = _rotate(h[0], -q1, x)
        y = (rotated[0] - p[1][0], rotated[1] - p[1][1], rotated[2] - p[1][2])
        plus3, minus3, ok3, double3, _, rough3 = _sp3(p[3], minus_p23, h[2], math.sqrt(_dot(y, y)), margin)
        for e, q3 in enumerate((plus3, minus3)):
            v = _rotate(h[2], q3, p[3])
            q2, _ = _sp1((p[2][0] + v[0], p[2][1] + v[1], p[2][2] + v[2]), y, chain.bases[1])
            r03 = _matmul(_matmul(_rotation(h[0], q1), _rotation(h[1], q2)), _rotation(h[2], q3))
            wrist = _matmul(_transpose(r03), r06)
            target6 = _apply(wrist, h[5])
            plus5, minus5, ok5, double5, _, rough5 = _sp4(h[3], h[5], h[4], _dot(target6, h[3]), margin)
            for w, q5 in enumerate((plus5, minus5)):
                q4, free4 = _sp1(_rotate(h[4], q5, h[5]), target6, chain.bases[3])
                if free4:
                    q4 = previous[3] if previous is not None else 0.0
                rest = _matmul(_transpose(_matmul(_rotation(h[3], q4), _rotation(h[4], q5))), wrist)
                q6, _ = _sp1(chain.v6, _apply(rest, chain.v6), chain.bases[5])
                failed = "" if seeding else ("q1" if not ok1 else "q3" if not ok3 else "q5" if not ok5 else "")
                doubles = _levels(double1 or free1, double3, double5 or free4)
                rem = math.remainder
                nodes[(s, e, w)] = ((rem(q1, TWO_PI), rem(q2, TWO_PI), rem(q3, TWO_PI), rem(q4, TWO_PI),
                                     rem(q5, TWO_PI), rem(q6, TWO_PI)), bool(doubles), failed,
                                    rough1 or rough3 or rough5, doubles)
    return _collect(nodes, "sew")


def solve_three_parallel_scalar(chain: ScalarChain, rows, previous=None, seeding: bool = False
                                ) -> list[ScalarBranch]:
    """Eight UR-family branches of one flange pose (``rows``: the 3x4 or 4x4 rows, base frame)."""
    h, p = chain.h, chain.p
    s3, s4 = chain.signs
    margin = SEED_ELBOW_MARGIN if seeding else 0.0
    rotation = (tuple(rows[0][:3]), tuple(rows[1][:3]), tuple(rows[2][:3]))
    r06 = _matmul(rotation, chain.rotation_tool_transposed)
    tool = _apply(r06, p[6])
    e_vec = (rows[0][3] - tool[0] - p[0][0], rows[1][3] - tool[1] - p[0][1], rows[2][3] - tool[2] - p[0][2])
    total = (p[1][0] + p[2][0] + p[3][0] + p[4][0], p[1][1] + p[2][1] + p[3][1] + p[4][1],
             p[1][2] + p[2][2] + p[3][2] + p[4][2])
    nodes = {}
    plus1, minus1, ok1, double1, free1, rough1 = _sp4(e_vec, h[1], h[0], _dot(h[1], total), margin)
    minus_p23 = (-p[2][0], -p[2][1], -p[2][2])
    r06t = _transpose(r06)
    for s, q1 in enumerate((plus1, minus1)):
        if free1:
            q1 = previous[0] if previous is not None else 0.0
        r1 = _rotation(h[0], q1)
        r1t_r06 = _matmul(_transpose(r1), r06)
        plus5, minus5, ok5, double5, _, rough5 = _sp4(h[1], h[5], h[4], _dot(_apply(r1t_r06, h[5]), h[1]), margin)
        r1_h2 = _apply(r1, h[1])
        for w, q5 in enumerate((plus5, minus5)):
            theta, free6 = _sp1(_rotate(h[4], -q5, h[1]), _apply(r06t, r1_h2), chain.bases[5])
            q6 = -theta
            if free6:
                q6 = previous[5] if previous is not None else 0.0
            r24 = _matmul(r1t_r06, _transpose(_matmul(_rotation(h[4], q5), _rotation(h[5], q6))))
            phi, _ = _sp1(chain.v2, _apply(r24, chain.v2), chain.bases[1])
            local = _apply(_transpose(r1), e_vec)
            offset = _apply(r24, p[4])
            y = (local[0] - p[1][0] - offset[0], local[1] - p[1][1] - offset[1], local[2] - p[1][2] - offset[2])
            plus3, minus3, ok3, double3, _, rough3 = _sp3(p[3], minus_p23, h[2], math.sqrt(_dot(y, y)), margin)
            for e, q3 in enumerate((plus3, minus3)):
                v = _rotate(h[2], q3, p[3])
                q2, _ = _sp1((p[2][0] + v[0], p[2][1] + v[1], p[2][2] + v[2]), y, chain.bases[1])
                q4 = s4 * (phi - q2 - s3 * q3)
                failed = "" if seeding else ("q1" if not ok1 else "q5" if not ok5 else "q3" if not ok3 else "")
                doubles = _levels(double1 or free1, double5 or free6, double3)
                rem = math.remainder
                nodes[(s, w, e)] = ((rem(q1, TWO_PI), rem(q2, TWO_PI), rem(q3, TWO_PI), rem(q4, TWO_PI),
                                     rem(q5, TWO_PI), rem(q6, TWO_PI)), bool(doubles), failed,
                                    rough1 or rough3 or rough5, doubles)
    return _collect(nodes, "swe")


SCALAR_SOLVERS = {"opw": solve_opw_scalar, "three_parallel": solve_three_parallel_scalar}
