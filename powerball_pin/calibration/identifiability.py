"""Which parameters can the data determine? (column-scaled regressor, rank-revealing order)

The regressor ``J`` (residual Jacobian at the start) enters through its normal
matrix ``J^T J`` (accumulated chunk by chunk, never the tall ``J`` itself) and
is column-scaled to unit norm, so lengths, angles and compliances compare. Columns are then taken in
a priority order (camera pose, marker offsets, DH values joint by joint with each joint's beta after
its alpha, the compliances, then the residual delay when the space has them) and a column is kept
only if its distance from the span of the kept ones exceeds ``tolerance`` (a Gram-Schmidt /
rank-revealing QR with a prescribed order, so the choice of which member of a redundant group stays
at nominal is
deterministic: theta_offset_1 and d_1 are absorbed by the camera pose, joint
6's offsets by the marker offsets, and along parallel axes 2 and 3 the later
``d`` is fixed). A fixed parameter keeps its nominal value; the reason names
the kept parameters its column is a combination of. ``scipy.linalg.qr`` with
column pivoting on the same matrix gives an independent numerical rank.

Condition number: ``s_max / s_min`` of the scaled regressor of the free
parameters; observability index O1 (Borm and Menq): ``(s_1 ... s_p)^(1/p) / sqrt(m)``
for m measured points.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..errors import CalibrationError
from .parameters import DH_PARAMETER_COUNT, ParameterSpace

DEFAULT_TOLERANCE = 1e-4


@dataclass(frozen=True)
class IdentifiabilityReport:
    """Which parameters the data determine: the free mask, a reason per fixed parameter, the
    condition number and observability index O1 of the column-scaled regressor, its singular
    values, the pivoted-QR rank, the tolerance and the order the columns were taken in.
    """

    free: NDArray[np.bool_]
    fixed_reasons: dict[str, str]
    condition_number: float
    observability_index: float
    singular_values: NDArray[np.float64]
    rank_qr: int
    tolerance: float
    priority: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        """The report as JSON types (``report.json`` ``identifiability``).

        Returns:
            ``method``, ``tolerance``, ``free_parameter_count``, ``rank_pivoted_qr``,
            ``condition_number``, ``observability_index_O1`` and ``fixed`` (name -> reason).
        """
        return {
            "method": "column-scaled regressor, ordered rank-revealing Gram-Schmidt; scipy pivoted "
                      "QR rank check",
            "tolerance": self.tolerance,
            "free_parameter_count": int(self.free.sum()),
            "rank_pivoted_qr": self.rank_qr,
            "condition_number": self.condition_number,
            "observability_index_O1": self.observability_index,
            "fixed": self.fixed_reasons,
        }


def default_priority(space: ParameterSpace) -> list[int]:
    """The order in which columns are taken: camera pose, marker offsets, DH entries joint by joint
    (theta_offset, d, a, alpha, beta), compliances, joint-angle harmonics, then the delay.

    Args:
        space: the parameter space.

    Returns:
        Parameter indices in that order.
    """
    camera = list(range(DH_PARAMETER_COUNT, DH_PARAMETER_COUNT + 6))
    markers = list(range(DH_PARAMETER_COUNT + 6, DH_PARAMETER_COUNT + 6 + 3 * space.marker_count))
    dh: list[int] = []
    for i in range(6):
        dh += list(range(4 * i, 4 * i + 4))
        if space.beta_slice is not None:
            dh.append(space.beta_slice.start + i)
    compliance = (
        []
        if space.compliance_slice is None
        else list(range(space.compliance_slice.start, space.compliance_slice.stop))
    )
    part = space.harmonic_slice
    harmonics = [] if part is None else list(range(part.start, part.stop))
    delay = [] if space.delay_index is None else [space.delay_index]
    return camera + markers + dh + compliance + harmonics + delay


def scaled_normal(normal: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``Js^T Js`` of the column-scaled regressor from ``J^T J``, and the column norms.

    Args:
        normal: J^T J (P, P).

    Returns:
        (the scaled matrix (P, P), the column norms (P,); zero columns are scaled by 1).
    """
    norms = np.sqrt(np.clip(np.diag(normal), 0.0, None))
    safe = np.where(norms > 0, norms, 1.0)
    return normal / np.outer(safe, safe), norms


NO_VELOCITY_REASON = ("no joint velocity in the samples (static poses, or no usable velocities): "
                      "a delay does not move the measured points")


def _reason(space: ParameterSpace, contributors: list[int], name: str) -> str:
    if space.delay_index is not None and name == space.names[space.delay_index]:
        if not contributors:
            return NO_VELOCITY_REASON
        return (
            "the joint velocities make it a combination of "
            f"{', '.join(space.names[i] for i in contributors)} "
            "(e.g. one joint at constant speed): move joints with changing speeds"
        )
    if not contributors:
        return "the data do not move the measured points with it (zero column)"
    kinds = {space.kind(i) for i in contributors}
    names = ", ".join(space.names[i] for i in contributors)
    if kinds <= {"camera_rotation", "camera_translation"}:
        return f"absorbed by the camera-to-world transform (combination of {names})"
    if kinds <= {"marker", "camera_rotation", "camera_translation"}:
        return f"absorbed by the marker offsets on the flange (combination of {names})"
    dh = [space.names[i] for i in contributors if space.kind(i) == "dh"]
    note = ""
    if name.startswith("d_") and any(other.startswith("d_") for other in dh):
        note = "; consecutive joint axes are parallel, so the common normal slides along them"
    return f"redundant with {', '.join(dh)} (combination of {names}){note}"


def analyse_identifiability(
    normal: NDArray[np.float64],
    space: ParameterSpace,
    tolerance: float = DEFAULT_TOLERANCE,
    priority: Sequence[int] | None = None,
    forced_fixed: Iterable[str] = (),
    measured_points: int | None = None,
    fixed_reasons: Mapping[str, str] | None = None,
) -> IdentifiabilityReport:
    """Free mask and reasons for the fixed parameters, from the normal matrix of the regressor.

    Columns are taken in ``priority`` order; a column is kept when its distance from the span of
    the kept ones (column-scaled) exceeds ``tolerance``, else it is fixed with the combination it
    is redundant with as the reason.

    Args:
        normal: J^T J (P, P) over all parameters at the start.
        space: the parameter space.
        tolerance: the distance below which a scaled column is redundant.
        priority: the order of the columns (default :func:`default_priority`).
        forced_fixed: names fixed "by the user" (``--fix``).
        measured_points: m, the number of marker positions (for O1).
        fixed_reasons: names fixed up front, with their reasons.

    Returns:
        :class:`IdentifiabilityReport`.

    Raises:
        CalibrationError: a normal matrix of the wrong shape.
        UnknownNameError: an unknown name in ``forced_fixed`` or ``fixed_reasons``.
    """
    if normal.shape != (space.size, space.size):
        raise CalibrationError(
            f"normal matrix has shape {normal.shape}, parameter space has {space.size} parameters"
        )
    forced = {space.names[space.index(name)] for name in forced_fixed}
    preset = {
        space.names[space.index(name)]: reason for name, reason in (fixed_reasons or {}).items()
    }
    gram, norms = scaled_normal(normal)
    order = list(default_priority(space) if priority is None else priority)
    kept: list[int] = []
    reasons: dict[str, str] = {}
    for j in order:
        name = space.names[j]
        if name in forced:
            reasons[name] = "fixed by the user"
            continue
        if name in preset:
            reasons[name] = preset[name]
            continue
        if norms[j] == 0:
            reasons[name] = _reason(space, [], name)
            continue
        if kept:
            G_SS = gram[np.ix_(kept, kept)]
            g = gram[kept, j]
            coefficients = np.linalg.solve(G_SS, g)
            residual = max(gram[j, j] - g @ coefficients, 0.0)
        else:
            coefficients, residual = np.zeros(0), gram[j, j]
        if np.sqrt(residual) > tolerance:
            kept.append(j)
            continue
        big = np.abs(coefficients) > 0.05 * max(np.abs(coefficients).max(initial=0.0), 1e-300)
        reasons[name] = _reason(space, [kept[i] for i in np.flatnonzero(big)], name)
    free = np.zeros(space.size, dtype=bool)
    free[kept] = True
    condition, o1, singular = regressor_conditioning(normal[np.ix_(free, free)], measured_points)
    # B^T B = Js^T Js, so the pivoted QR of the small square B has the same column structure as Js.
    eigenvalues, eigenvectors = np.linalg.eigh(gram)
    B = np.sqrt(np.clip(eigenvalues, 0, None))[:, None] * eigenvectors.T
    diagonal = np.abs(np.diag(scipy.linalg.qr(B, mode="r", pivoting=True)[0]))
    rank_qr = int(np.sum(diagonal > tolerance * diagonal.max())) if diagonal.size else 0
    return IdentifiabilityReport(free, reasons, condition, o1, singular, rank_qr, tolerance,
                                 [space.names[i] for i in order])


def regressor_conditioning(normal: NDArray[np.float64], measured_points: int | None = None,
                           ) -> tuple[float, float, NDArray[np.float64]]:
    """Condition number, observability index O1 and singular values of the column-scaled regressor.

    Args:
        normal: its normal matrix J^T J (P, P).
        measured_points: m, the number of marker positions (default 1): O1 = (prod s_i)^(1/P) /
            sqrt(m).

    Returns:
        (condition number, O1 (0 when singular), singular values in decreasing order).
    """
    if normal.shape[1] == 0:
        return float("inf"), 0.0, np.zeros(0)
    gram, _ = scaled_normal(normal)
    # singular values from the (small) Gram matrix: s_i = sqrt(eig(Js^T Js))
    singular = np.sqrt(np.clip(np.linalg.eigvalsh(gram), 0, None))[::-1]
    m = measured_points if measured_points is not None else 1
    condition = float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")
    positive = singular[singular > 0]
    o1 = (
        float(np.exp(np.mean(np.log(positive))) / np.sqrt(max(m, 1)))
        if positive.size == singular.size
        else 0.0
    )
    return condition, o1, singular
