"""Which physical terms does the calibration estimate? Hayati beta, joint compliance (the families
of :mod:`.term_families`), chosen by held-out evidence.

Candidates:

* ``beta_i`` (Hayati) only where the axes of joints i and i+1 are within
  :data:`PARALLEL_AXES_TOLERANCE` (1 deg) of parallel (``|sin alpha_i|`` small):
  there standard DH is singular (the common normal slides along the axes, so
  one ``d`` is redundant and fixed) and a misalignment of axis i+1 about the y
  axis of frame i cannot be represented; beta takes the place of that d.
  Elsewhere standard DH is complete and beta stays 0. beta_6 has no next axis.
* ``compliance_j`` for the joints whose gravity torque g_j(q) varies in the
  data (range at least :data:`TORQUE_RANGE_FRACTION` of the largest range):
  a constant torque only shifts theta_offset_j.

Selection (``auto``): the training samples are cut into **groups** that share no error
(:mod:`.pose_groups`: whole poses of a static campaign, repeated readings included, or contiguous
time blocks of a continuous run); every candidate is scored by leave-one-group-out
cross-validation (k folds of whole groups above :data:`LOGO_LIMIT` groups), so each group gets one
held-out mean squared error per candidate (:mod:`.cross_validation`). A family is kept only if
adding it lowers the per-group held-out error by more than noise explains: a one-sided Wilcoxon
signed-rank test on the per-group differences ``d_g = mse_current,g - mse_with_term,g`` (H0: the
differences are symmetric about zero or below it) at significance ``alpha`` (default 0.01),
exact over all 2^n sign patterns up to :data:`EXACT_LIMIT` groups. The smallest p such a test can
reach on n groups is 2^-n (every group gains): :func:`smallest_reachable_p`; below
:func:`groups_needed` groups (7 at alpha 0.01) no term could ever be kept, so the calibration
refuses the test and says what to do instead. Groups, not single points, are the pairs because
the readings of one pose (or neighbouring samples of a trajectory) share their errors; a rank
test, not a t-test, because the differences are heavy-tailed (the poses with the largest torques
gain most). Measured false-positive rates and power: docs/calibration.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..model.robot_model import RobotModel
from .parameters import ParameterSpace

PARALLEL_AXES_TOLERANCE = math.radians(1.0)
TORQUE_RANGE_FRACTION = 0.05
DEFAULT_ALPHA = 0.01
DEFAULT_FOLDS = 5
THINNED_SAMPLES = 50_000
"""Training samples at most in the cross-validation of the model selection, the nominal fit (the
"before" reference) and the first solve of the geometric fit: above it every s-th sample (s the
smallest stride that stays within the bound). The final fits (the geometric polish, the chosen
model's training fit, the fit on all samples, the covariance) use all samples, so the calibrated
values are those of all the data. The demo's 7,600 samples decide with p = 2e-11: 50,000 leave
ample power."""
SELECTION_TEST = (
    "one-sided Wilcoxon signed-rank test on per-group held-out mean squared errors"
)
LOGO_LIMIT = 200
"""Up to this many groups the cross-validation leaves one group out at a time; above it, k folds of
whole groups (``selection_folds``). The test's pairs are the groups either way."""


def parallel_axes_joints(
    model: RobotModel, tolerance: float = PARALLEL_AXES_TOLERANCE
) -> list[int]:
    """Joints whose axis and the next are nearly parallel (there standard DH is singular).

    Args:
        model: the model (its alpha values).
        tolerance: the angle from parallel, rad (|sin alpha_i| < sin tolerance).

    Returns:
        0-based joints i (< dof - 1) whose axis z_{i-1} and the next axis z_i are within
        ``tolerance`` of parallel.
    """
    table = model.dh_table()
    return [i for i in range(model.dof - 1) if abs(math.sin(table[i, 3])) < math.sin(tolerance)]


def term_reasons(model: RobotModel, space: ParameterSpace, torques: NDArray[np.float64],
                 beta: str, compliance: str | Sequence[int]) -> dict[str, str]:
    """Reasons for the beta and compliance entries fixed before the identifiability analysis.

    Args:
        model: the nominal model.
        space: the parameter space (only its names are used).
        torques: (N, 6) g(q) of the samples, N m (empty without compliance terms).
        beta: "auto", "none" or "on".
        compliance: "auto", "none", "all" or the 1-based joints to estimate.

    Returns:
        Parameter name -> reason, for the entries that are not candidates (switched off, no next
        axis, axes not parallel, a torque that hardly varies).
    """
    reasons: dict[str, str] = {}
    parallel = parallel_axes_joints(model)
    table = model.dh_table()
    for i in range(model.dof):
        name = f"beta_{i + 1}"
        if beta == "none":
            reasons[name] = "Hayati beta switched off (--beta none)"
        elif i == model.dof - 1:
            reasons[name] = (
                "joint 6 has no next axis: a rotation of the flange is absorbed by the marker "
                "offsets"
            )
        elif i not in parallel:
            reasons[name] = (
                f"axes {i + 1} and {i + 2} are "
                f"{math.degrees(abs(math.asin(abs(math.sin(table[i, 3]))))):.1f}"
                " deg from parallel: standard DH is complete there (beta only replaces the "
                "redundant d "
                "of nearly parallel axes)"
            )
    ranges = np.ptp(torques, axis=0) if torques.size else np.zeros(model.dof)
    largest = float(ranges.max(initial=0.0))
    chosen = None if isinstance(compliance, str) else {int(j) for j in compliance}
    for j in range(model.dof):
        name = f"compliance_{j + 1}"
        if compliance == "none":
            reasons[name] = "compliance switched off (--compliance none)"
        elif chosen is not None and j + 1 not in chosen:
            reasons[name] = "not among the joints given to --compliance"
        elif largest <= 0.0 or ranges[j] < TORQUE_RANGE_FRACTION * largest:
            reasons[name] = (
                f"the gravity torque of joint {j + 1} hardly varies in the data (range "
                f"{ranges[j]:.3g} Nm): "
                "its deflection is a constant offset"
            )
    return {name: reason for name, reason in reasons.items() if name in space.names}


def selection_subset(sample_count: int, max_samples: int | None) -> NDArray[np.intp]:
    """Indices of the training samples the cross-validation runs on: all, or every s-th.

    Args:
        sample_count: training samples, in time order.
        max_samples: the bound (``None``: no bound).

    Returns:
        Sorted indices: ``arange(sample_count)`` within the bound, else ``arange(0, n, s)`` with
        s = ceil(n / max_samples). The thinning is uniform in time, so the time blocks of the test
        keep their span and every stretch of the trajectory keeps its share of the samples;
        neighbouring samples of a trajectory share most of their error, so little power is lost.

    Raises:
        ValueError: ``max_samples`` below 1.
    """
    if max_samples is None or sample_count <= max_samples:
        return np.arange(sample_count)
    if max_samples < 1:
        raise ValueError(f"max_samples must be at least 1, got {max_samples}")
    stride = -(-sample_count // max_samples)
    return np.arange(0, sample_count, stride)


def _average_ranks(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Ranks 1..n of ``values``, ties sharing their average rank."""
    order = np.argsort(values, kind="stable")
    ranks = np.empty(values.size)
    ranks[order] = np.arange(1, values.size + 1)
    unique, inverse = np.unique(values, return_inverse=True)
    if unique.size < values.size:
        sums = np.bincount(inverse, weights=ranks)
        counts = np.bincount(inverse)
        ranks = (sums / counts)[inverse]
    return ranks


EXACT_LIMIT = 16
"""Up to this many non-zero differences the signed-rank p-value is exact (all 2^n sign patterns)."""


def paired_one_sided_p_value(differences: NDArray[np.float64]) -> float:
    """Wilcoxon signed-rank p-value of H0 "d is symmetric about 0 or below" against "d is shifted
    above 0".

    Zero differences are dropped; ranks of |d| with ties averaged; W+ = the rank sum of the
    positive d. Exact over all sign patterns for n <= :data:`EXACT_LIMIT`, else the normal
    approximation with the tie correction and a continuity correction of 1/2.

    Args:
        differences: the paired differences (NaN and zeros are dropped).

    Returns:
        The one-sided p-value (1 without a non-zero difference).
    """
    d = np.asarray(differences, dtype=float)
    d = d[np.isfinite(d) & (d != 0.0)]
    n = d.size
    if n == 0:
        return 1.0
    ranks = _average_ranks(np.abs(d))
    w_plus = float(ranks[d > 0].sum())
    if n <= EXACT_LIMIT:
        # the exact null distribution of W+ over the 2^n sign patterns, by dynamic programming on
        # doubled ranks (averaged ranks of ties are multiples of 1/2)
        doubled = np.rint(2.0 * ranks).astype(np.int64)
        patterns = np.zeros(int(doubled.sum()) + 1)
        patterns[0] = 1.0
        for r in doubled:
            patterns[r:] = patterns[r:] + patterns[:-r]
        threshold = int(np.rint(2.0 * w_plus))
        return float(patterns[threshold:].sum() / 2.0**n)
    _, counts = np.unique(ranks, return_counts=True)
    variance = n * (n + 1) * (2 * n + 1) / 24.0 - float(np.sum(counts**3 - counts)) / 48.0
    z = (w_plus - n * (n + 1) / 4.0 - 0.5) / math.sqrt(variance)
    return 0.5 * math.erfc(z / math.sqrt(2.0))




def smallest_reachable_p(groups: int) -> float:
    """The smallest p-value :func:`paired_one_sided_p_value` can return on ``groups`` pairs.

    Every difference positive (W+ = n (n + 1) / 2): 2^-n exactly up to :data:`EXACT_LIMIT` pairs,
    else the normal approximation at that W+ (without ties).

    Args:
        groups: n, the number of paired groups.

    Returns:
        The smallest reachable p (1 without groups).
    """
    n = int(groups)
    if n <= 0:
        return 1.0
    if n <= EXACT_LIMIT:
        return 2.0 ** (-n)
    variance = n * (n + 1) * (2 * n + 1) / 24.0
    z = (n * (n + 1) / 4.0 - 0.5) / math.sqrt(variance)
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def groups_needed(alpha: float) -> int:
    """The fewest groups on which the selection's test can reach p < ``alpha``.

    Args:
        alpha: the significance, in (0, 1).

    Returns:
        The smallest n with :func:`smallest_reachable_p` (n) < alpha (7 at alpha 0.01).
    """
    n = 1
    while not smallest_reachable_p(n) < alpha:
        n += 1
    return n


@dataclass
class CandidateScore:
    """Held-out errors of one candidate model, per group."""

    name: str
    free_count: int
    rms_m: float
    group_mse: NDArray[np.float64]
    p_value: float | None = None
    kept: bool | None = None

    def to_dict(self) -> dict:
        """The score as JSON types.

        Returns:
            ``model``, ``free_parameters``, ``cross_validated_rms_m`` (m), ``p_value``, ``kept``.
        """
        return {
            "model": self.name,
            "free_parameters": self.free_count,
            "cross_validated_rms_m": self.rms_m,
            "p_value": self.p_value,
            "kept": self.kept,
        }


@dataclass
class ModelSelection:
    """Outcome of the selection: which families were kept (or asked for) and the scores behind it.

    ``mode`` is ``auto`` (some family was a candidate), ``explicit`` (none was) or ``skipped``.
    """

    mode: str
    chosen: list[str]
    candidates: list[CandidateScore] = field(default_factory=list)
    folds: int = 0
    """Folds of the cross-validation (= ``groups`` when leaving one group out)."""
    alpha: float = DEFAULT_ALPHA
    pruned: dict[int, float] = field(default_factory=dict)
    """Parameter index -> p-value of the members of a kept group that were dropped again on their
    own."""
    samples: int = 0
    """Training samples the cross-validation ran on (see :data:`THINNED_SAMPLES`)."""
    training_samples: int = 0
    """Training samples of the calibration (``samples`` is every s-th of them when fewer)."""
    groups: int = 0
    """Groups of the cross-validation: the pairs of the test."""
    group_kind: str = ""
    """``poses`` (static data, repeated readings together) or ``time blocks`` (continuous run)."""
    explicit: list[str] = field(default_factory=list)
    """Families estimated because the options asked for them (no test)."""
    estimated: list[str] = field(default_factory=list)
    """Names of the parameters beyond the DH geometry that were estimated."""

    @property
    def smallest_reachable_p(self) -> float | None:
        """The smallest p the test could reach on these groups (None without a test)."""
        return smallest_reachable_p(self.groups) if self.mode == "auto" else None

    @property
    def cross_validation(self) -> str | None:
        """How the held-out errors were made (None without a test)."""
        if self.mode != "auto":
            return None
        split = ("leave-one-group-out" if self.folds == self.groups
                 else f"{self.folds} folds of whole groups")
        return f"{split}, one Gauss-Newton step from the candidate's training fit"

    def to_dict(self) -> dict:
        """The selection as JSON types (``report.json`` ``model_selection``).

        Returns:
            ``mode``, ``test``, ``alpha``, ``cross_validation``, ``groups``, ``group_kind``,
            ``smallest_reachable_p``, ``folds``, ``samples`` (cross-validated),
            ``training_samples``, ``chosen_terms``, ``explicit_terms``, ``estimated_parameters``
            and the ``candidates``.
        """
        return {
            "mode": self.mode,
            "test": SELECTION_TEST if self.candidates else None,
            "alpha": self.alpha,
            "cross_validation": self.cross_validation,
            "groups": self.groups,
            "group_kind": self.group_kind,
            "smallest_reachable_p": self.smallest_reachable_p,
            "folds": self.folds,
            "samples": self.samples,
            "training_samples": self.training_samples,
            "chosen_terms": self.chosen,
            "explicit_terms": self.explicit,
            "estimated_parameters": self.estimated,
            "candidates": [c.to_dict() for c in self.candidates],
        }


HeldOutErrors = Callable[[NDArray[np.bool_]], tuple[NDArray[np.float64], float]]
"""free mask -> (per-group held-out mean squared error (G,) m^2, held-out RMS m)."""


def _score(held_out: HeldOutErrors, free: NDArray[np.bool_], label: str,
           reference: NDArray[np.float64] | None, sign: float = 1.0,
           ) -> CandidateScore:
    """Score ``free``; p of "it beats ``reference``" (sign 1) or "``reference`` beats it" (-1)."""
    mse, rms = held_out(free)
    p = None if reference is None else paired_one_sided_p_value(sign * (reference - mse))
    return CandidateScore(label, int(free.sum()), rms, mse, p, None if p is None else False)


def _p(score: CandidateScore) -> float:
    """The p-value of a score that was tested against a reference."""
    assert score.p_value is not None
    return score.p_value


def _prune(current: NDArray[np.bool_], reference: CandidateScore, members: list[int],
           held_out: HeldOutErrors, alpha: float, names: Sequence[str] | None,
           candidates: list[CandidateScore], pruned: dict[int, float],
           ) -> tuple[NDArray[np.bool_], CandidateScore]:
    """Backward pruning inside one kept family (see :func:`select_groups`)."""
    while len(members) > 1:
        trials = []
        for i in members:
            free = current.copy()
            free[i] = False
            label = f"pruning: without {names[i] if names is not None else i}"
            score = _score(held_out, free, label, reference.group_mse, sign=-1.0)
            score.kept = True
            trials.append((_p(score), i, free, score))
        p, i, free, score = max(trials, key=lambda item: item[0])
        candidates.extend(trial[3] for trial in trials)
        if p < alpha:
            break
        score.kept = False  # the smaller model is as good: the member goes
        pruned[i] = p
        members.remove(i)
        current, reference = free, score
    return current, reference


def select_groups(
    base_free: NDArray[np.bool_],
    families: dict[str, NDArray[np.intp]],
    held_out: HeldOutErrors,
    alpha: float = DEFAULT_ALPHA,
    names: Sequence[str] | None = None,
) -> tuple[NDArray[np.bool_], ModelSelection]:
    """Free mask of the chosen model, by forward selection of families from ``base_free``, then
    pruning inside the kept families.

    Each round scores every remaining family added to the current model and keeps the most
    significant one if its p-value is below ``alpha``; the next round tests the rest against the
    enlarged model (so a large effect, such as the sag under gravity, does not hide a smaller one,
    such as beta). Then each kept family of several parameters (e.g. the compliances of joints 2
    and 3) is pruned backward: the member whose removal is least significantly worse (largest p
    of "with it is better") is dropped while that p is not below ``alpha`` and more than one
    member is left.

    Args:
        base_free: the free mask of the model without any candidate family.
        families: family name -> parameter indices of its candidates.
        held_out: free mask -> (per-group held-out mean squared errors m^2, held-out RMS m).
        alpha: significance of the one-sided signed-rank test.
        names: parameter names by index, to label the pruning candidates.

    Returns:
        (the chosen free mask, the :class:`ModelSelection` with every candidate's score; its
        ``groups`` and ``folds`` are the caller's to fill).

    Raises:
        CalibrationError: from ``held_out`` (e.g. a fit that cannot be done).
    """
    current = base_free.copy()
    reference = _score(held_out, current, "geometric", None)
    candidates = [reference]
    kept: list[str] = []
    remaining = dict(families)
    while remaining:
        round_scores = []
        for name, indices in remaining.items():
            free = current.copy()
            free[indices] = True
            label = " + ".join(["geometric", *kept, name])
            score = _score(held_out, free, label, reference.group_mse)
            candidates.append(score)
            round_scores.append((_p(score), name, free, score))
        p, name, free, score = min(round_scores, key=lambda item: item[0])
        if not p < alpha:
            break
        score.kept = True
        kept.append(name)
        current, reference = free, score
        del remaining[name]
    pruned: dict[int, float] = {}
    for name in kept:
        members = [int(i) for i in families[name]]
        current, reference = _prune(current, reference, members, held_out, alpha, names,
                                    candidates, pruned)
    return current, ModelSelection("auto", kept, candidates, alpha=alpha, pruned=pruned)
