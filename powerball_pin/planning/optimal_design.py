"""Choosing N of C candidate poses: D-optimal exact design by greedy selection and exchange passes.

Criterion. D-optimality maximises ``log det M(S)`` of the scaled information matrix ``M(S) = sum_c
A_c^T A_c`` (A_c the (r, p) scaled Jacobian rows of pose c, r = 3K): the volume of the
parameters' confidence ellipsoid shrinks as ``det(M)^(-1/2)``. It is chosen because

* it is invariant to the units and the scaling of the parameters (``det(D M D) = det(D)^2
  det(M)``): metres, radians and rad/Nm compare without a weighting choice;
* it is the criterion of FIGAROH's posture selection and of the classic calibration literature;
* adding a pose changes it by a small determinant, ``log det(M + A^T A) = log det M + log det(I_r
  + A M^-1 A^T)`` (the matrix determinant lemma), so every candidate is scored at once.

O1 (Borm and Menq), the figure the calibration reports, is ``det(Js^T Js)^(1/2p) / sqrt(m)``: for a
fixed pose and marker count it is a monotone function of the D criterion, so ``criterion="O1"``
selects the same poses; it is accepted so a user who thinks in O1 gets it, and the report gives
both.

Method.

1. Greedy: start from ``M = eps I`` (eps = 1e-6 of a pose's scaled information, so the first
   poses can be scored before M has full rank) and add, N times, the candidate with the largest
   gain ``log det(I_r + W_c)``, ``W_c = A_c M^-1 A_c^T``. After each choice ``M^-1`` and every
   ``W_c`` are updated in closed form (Woodbury: ``M^-1 <- M^-1 - U S^-1 U^T``, ``U = M^-1 A_s^T``,
   ``S = I + A_s U``; ``W_c <- W_c - V_c S^-1 V_c^T``, ``V_c = A_c U``): the r rank-one updates of
   the chosen pose at once, O(C r p) per step instead of O(C r p^2).
2. Exchange passes (Fedorov's exchange, one pose at a time): take a chosen pose out (the same
   update with the opposite sign), score every candidate, put back the best one; a pass changes
   nothing when every pose is already the best replacement of itself. Passes repeat until one
   improves ``log det`` by less than 1e-9 relative, or the time budget (default 5 s, counted from
   the start of the design) runs out, checked before each exchange; the greedy step always
   completes. ``M^-1`` and ``W`` are recomputed from scratch after each pass,
   so the rounding of the updates does not accumulate.

Distinct poses only: a chosen candidate is not offered again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import PlanningError

CRITERIA = ("D", "O1")
DEFAULT_TIME_BUDGET_S = 5.0
REGULARISATION = 1e-6
RELATIVE_IMPROVEMENT = 1e-9


@dataclass(frozen=True)
class DesignResult:
    """The chosen candidate indices (in the order chosen), ``log det M`` of the scaled information
    after the greedy step and at the end, the exchange passes done and swaps made, whether the time
    budget stopped the passes, and the time taken (s)."""

    indices: NDArray[np.intp]
    criterion: str
    log_det_greedy: float
    log_det: float
    passes: int
    swaps: int
    stopped_by_budget: bool
    time_s: float


def log_det_identity_plus(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """``log det(I + W_c)`` of a stack of small symmetric matrices, by a Cholesky factorisation
    vectorised over the stack.

    Args:
        w: (r, r, C) symmetric (only the lower triangle is read), the stack index last so every
            operation runs over C contiguous values.

    Returns:
        (C,) the log determinants; -inf where ``I + W_c`` is not positive definite.
    """
    r, _, count = w.shape
    factor = np.zeros_like(w)
    out = np.zeros(count)
    bad = np.zeros(count, dtype=bool)
    for j in range(r):
        pivot = 1.0 + w[j, j] - np.einsum("kc,kc->c", factor[j, :j], factor[j, :j])
        bad |= pivot <= 0.0
        root = np.sqrt(np.maximum(pivot, 1e-300))
        factor[j, j] = root
        out += np.log(root)
        if j + 1 < r:
            below = w[j + 1:, j] - np.einsum("ikc,kc->ic", factor[j + 1:, :j], factor[j, :j])
            factor[j + 1:, j] = below / root
    out *= 2.0
    out[bad] = -np.inf
    return out


def _gram_lower(y: NDArray[np.float64]) -> NDArray[np.float64]:
    """``Y_c Y_c^T`` (lower triangle) of a stack (r, k, C), as (r, r, C)."""
    r, k, count = y.shape
    out = np.zeros((r, r, count))
    for i in range(r):
        row = out[i, : i + 1]
        for m in range(k):
            row += y[i, m] * y[: i + 1, m]
    return out


class _Scores:
    """``M^-1`` and ``W_c = A_c M^-1 A_c^T`` (lower triangles, stack index last) of all
    candidates, kept current under pose updates. The rows are held transposed, (p, r, C), so the
    products with the (p, k) update matrices are one BLAS call with C contiguous."""

    def __init__(self, rows: NDArray[np.float64], information: NDArray[np.float64]) -> None:
        self.rows = rows
        self.candidates, self.r, self.p = rows.shape
        self.transposed = np.ascontiguousarray(rows.transpose(2, 1, 0)).reshape(self.p, -1)
        self.reset(information)

    def _stack(self, matrix: NDArray[np.float64]) -> NDArray[np.float64]:
        """``A_c matrix`` of every candidate, (p, k) -> a (r, k, C) stack."""
        product = matrix.T @ self.transposed  # (k, r C)
        return product.reshape(matrix.shape[1], self.r, self.candidates).transpose(1, 0, 2)

    def reset(self, information: NDArray[np.float64]) -> None:
        """Recompute M^-1 and every W_c from the information matrix."""
        self.inverse = np.linalg.inv(information)
        projected = (self.rows.reshape(-1, self.p) @ np.linalg.cholesky(self.inverse)).reshape(
            self.rows.shape)
        self.w = np.ascontiguousarray((projected @ projected.transpose(0, 2, 1)).transpose(1, 2, 0))

    def gains(self) -> NDArray[np.float64]:
        """log det(I + W_c) of every candidate (-inf where not positive definite)."""
        return log_det_identity_plus(self.w)

    def update(self, index: int, sign: float) -> None:
        """Add (sign +1) or remove (-1) candidate ``index`` from the information (Woodbury)."""
        a = self.rows[index]
        u = self.inverse @ a.T
        s = np.eye(a.shape[0]) + sign * (a @ u)
        s_inverse = np.linalg.inv(s)
        self.inverse -= sign * (u @ s_inverse @ u.T)
        root = np.linalg.cholesky(0.5 * (s_inverse + s_inverse.T))
        self.w -= sign * _gram_lower(self._stack(u @ root))


def _log_det(rows: NDArray[np.float64], indices: list[int], base: NDArray[np.float64]) -> float:
    chosen = rows[indices].reshape(-1, rows.shape[2])
    sign, value = np.linalg.slogdet(base + chosen.T @ chosen)
    return float(value) if sign > 0 else -np.inf


def d_optimal_design(rows: NDArray[np.float64], count: int, criterion: str = "D",
                     time_budget_s: float = DEFAULT_TIME_BUDGET_S) -> DesignResult:
    """Choose ``count`` distinct candidates maximising log det of the scaled information (see the
    module docstring for the criterion and the method).

    Args:
        rows: (C, r, p) scaled Jacobian rows per candidate.
        count: N, the number of poses.
        criterion: ``D`` or ``O1`` (the same choice for a fixed N; see the module docstring).
        time_budget_s: wall time after which no further exchange pass starts, s (0: greedy only).

    Returns:
        The :class:`DesignResult`.

    Raises:
        PlanningError: an unknown criterion, ``count`` < 1 or more than the candidates, or a design
            whose information stays singular (too few rows for the parameters).
    """
    began = time.perf_counter()
    if criterion not in CRITERIA:
        raise PlanningError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    candidates, r, p = rows.shape
    if not 1 <= count <= candidates:
        raise PlanningError(f"cannot choose {count} poses from {candidates} candidates")
    if count * r < p:
        raise PlanningError(f"{count} poses of {r} rows cannot determine {p} parameters: "
                            f"plan at least {-(-p // r)} poses")
    base = REGULARISATION * np.eye(p)
    scores = _Scores(rows, base)
    chosen: list[int] = []
    taken = np.zeros(candidates, dtype=bool)
    for _ in range(count):
        gains = scores.gains()
        gains[taken] = -np.inf
        best = int(np.argmax(gains))
        chosen.append(best)
        taken[best] = True
        scores.update(best, +1.0)
    greedy = _log_det(rows, chosen, base)
    current, passes, swaps, stopped = greedy, 0, 0, False
    while time_budget_s > 0 and not stopped:
        passes += 1
        for position in range(count):
            if time.perf_counter() - began > time_budget_s:
                stopped = True
                break
            out = chosen[position]
            scores.update(out, -1.0)
            taken[out] = False
            gains = scores.gains()
            gains[taken] = -np.inf
            best = int(np.argmax(gains))
            if best != out and gains[best] > gains[out] + 1e-12:
                swaps += 1
            else:
                best = out
            chosen[position] = best
            taken[best] = True
            scores.update(best, +1.0)
        scores.reset(base + rows[chosen].reshape(-1, p).T @ rows[chosen].reshape(-1, p))
        improved = _log_det(rows, chosen, base)
        gained = improved - current
        current = max(current, improved)
        if gained <= RELATIVE_IMPROVEMENT * max(abs(current), 1.0):
            break
    chosen_rows = rows[chosen].reshape(-1, p)
    eigenvalues = np.linalg.eigvalsh(chosen_rows.T @ chosen_rows)
    if not eigenvalues[0] > 1e-12 * eigenvalues[-1]:
        raise PlanningError("the chosen poses leave the information singular: more poses or "
                            "markers are needed for these parameters")
    return DesignResult(np.asarray(chosen, dtype=np.intp), criterion, greedy, current, passes,
                        swaps, stopped, time.perf_counter() - began)
