"""Cross-validation of candidate calibration models over groups, and the choice of the physical
terms.

The (training) samples are in groups that share no error (:mod:`.pose_groups`: poses or time
blocks); a fold is one group (leave-one-group-out) or, above :data:`.model_selection.LOGO_LIMIT`
groups, every k-th group. A candidate model (a free-parameter mask) is fitted once on all the
samples given (the caller's ``start``, warm-started); the fit without fold f is then **one
Gauss-Newton step from that fit**, on the normal equations of the robust loss (IRLS weights
rho' at the fit)::

    A = sum_f A_f,  g = sum_f g_f,  (A_f, g_f) = (J_f^T W_f J_f, J_f^T W_f r_f)
    x_-f = x - (A - A_f)^-1 (g - g_f)

and the fold's held-out residuals are those of the linearised model, ``r_f + J_f (x_-f - x)``.
Leaving out a few percent of the data moves the estimate by about one standard deviation, where
the model is linear to a small fraction of that, so the step lands on the refit's optimum to
second order (the tests compare it with refits); it costs one residual and one Jacobian
evaluation of the samples per candidate (two in slabs for large sets) instead of one
Levenberg-Marquardt fit per fold. :func:`select_terms` runs :func:`.model_selection.select_groups`
on those errors and gives the reasons for the terms left out.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import CalibrationError
from ..model.robot_model import RobotModel
from .measurement_model import MarkerMeasurementModel
from .model_selection import LOGO_LIMIT, ModelSelection, select_groups
from .observations import MarkerObservations
from .parameters import ParameterSpace
from .solvers import loss_weights


def fold_of_groups(groups: int, folds: int) -> NDArray[np.intp]:
    """The fold of every group: itself up to :data:`.model_selection.LOGO_LIMIT` groups, else
    round-robin over ``folds``.

    Args:
        groups: G, the number of groups.
        folds: k, used above the limit.

    Returns:
        (G,) fold indices.
    """
    index = np.arange(groups, dtype=np.intp)
    return index if groups <= LOGO_LIMIT else index % folds


SLAB_POINTS = 20_000
"""Seen marker positions per evaluation slab of the cross-validation: its Jacobian (3 rows per
point, one column per free parameter) is held whole, about 20 MB at 45 columns."""


class CrossValidation:
    """Per-group held-out errors of candidate models on one set of samples (module docstring).

    The samples are evaluated in slabs of whole folds (at most :data:`SLAB_POINTS` seen points
    each, one slab for a static campaign): residuals and Jacobian once per slab and candidate,
    the folds' normal equations and held-out residuals are row blocks of them.

    Args:
        robot: the nominal model (kinematics, masses).
        space: the parameter space; a candidate is a free mask within its free parameters.
        observations: the samples.
        torques: g(q) (N, 6) N m of the samples, or None without compliance terms.
        group: (N,) group index 0..G-1 of every sample.
        folds: k, when there are more groups than :data:`.model_selection.LOGO_LIMIT`.
        loss: the robust loss of the training fits.
        scale: its scale (m), or None (linear loss).
        start: free mask -> the model's parameter vector fitted on all of ``observations``.
    """

    def __init__(self, robot: RobotModel, space: ParameterSpace, observations: MarkerObservations,
                 torques: NDArray[np.float64] | None, group: NDArray[np.intp], folds: int,
                 loss: str, scale: float | None,
                 start: Callable[[NDArray[np.bool_]], NDArray[np.float64]]) -> None:
        self.space, self.observations, self.start = space, observations, start
        self.loss, self.scale = loss, scale
        self.group = np.asarray(group, dtype=np.intp)
        self.group_count = int(self.group.max()) + 1 if self.group.size else 0
        self.fold_of_group = fold_of_groups(self.group_count, folds)
        self.fold_count = int(self.fold_of_group.max()) + 1 if self.group_count else 0
        fold = self.fold_of_group[self.group]
        points = observations.valid.sum(axis=1)
        per_fold = np.bincount(fold, weights=points, minlength=self.fold_count)
        slab_of_fold = (np.cumsum(per_fold) - per_fold) // SLAB_POINTS
        self.slabs: list[tuple[MarkerMeasurementModel, NDArray[np.intp], NDArray[np.intp]]] = []
        for slab in np.unique(slab_of_fold).astype(int):
            rows = np.flatnonzero(slab_of_fold[fold] == slab)
            model = MarkerMeasurementModel(
                robot, observations.subset(rows), space, None if torques is None else torques[rows]
            )
            sample = rows[model.sample_index]  # the sample of every seen point
            self.slabs.append((model, fold[sample], self.group[sample]))

    def _evaluate(self, slab: int, vector: NDArray[np.float64], columns: NDArray[np.intp]):
        """(residuals (V, 3), Jacobian (V, 3, C), IRLS weights (V, 3)) of one slab."""
        model = self.slabs[slab][0]
        r = model.residuals(vector)
        J = model.jacobian(vector, free_only=True)[:, columns]
        w = (np.ones_like(r) if self.loss == "linear" or self.scale is None
             else loss_weights(r, self.scale, self.loss))
        return r.reshape(-1, 3), J.reshape(-1, 3, columns.size), w.reshape(-1, 3)

    def held_out(self, free: NDArray[np.bool_]) -> tuple[NDArray[np.float64], float]:
        """Held-out mean squared error of every group (m^2 per seen marker position) and the
        held-out RMS (m) of the model with ``free`` parameters.

        The fold's residuals at the one-step estimate are linearised, ``r_f + J_f (x_-f - x)``
        (the step is about one standard deviation, so the neglected term is second order).

        Args:
            free: the candidate's free-parameter mask (within the space's free parameters).

        Returns:
            ((G,) per-group mean of |e|^2 over the group's seen markers, NaN if none is seen;
            the RMS of |e| over all held-out points).

        Raises:
            CalibrationError: no free parameter.
        """
        columns = np.flatnonzero(free[self.space.free])
        if columns.size == 0:
            raise CalibrationError("the cross-validation needs at least one free parameter")
        vector = self.start(free)
        kept = [self._evaluate(0, vector, columns)] if len(self.slabs) == 1 else None
        A_f = np.zeros((self.fold_count, columns.size, columns.size))
        g_f = np.zeros((self.fold_count, columns.size))
        for slab, (_, point_fold, _) in enumerate(self.slabs):
            r, J, w = kept[0] if kept else self._evaluate(slab, vector, columns)
            for f in np.unique(point_fold):
                at = point_fold == f
                Jw = (J[at] * w[at][:, :, None]).reshape(-1, columns.size)
                A_f[f] = Jw.T @ J[at].reshape(-1, columns.size)
                g_f[f] = Jw.T @ r[at].reshape(-1)
        A_all, g_all = A_f.sum(axis=0), g_f.sum(axis=0)
        try:
            steps = np.linalg.solve(A_all[None] - A_f, -(g_all[None] - g_f)[..., None])[..., 0]
        except np.linalg.LinAlgError:  # a fold the others cannot do without: least squares
            steps = np.stack([np.linalg.lstsq(A_all - A, -(g_all - g), rcond=1e-13)[0]
                              for A, g in zip(A_f, g_f, strict=True)])
        sums = np.zeros(self.group_count)
        counts = np.zeros(self.group_count)
        for slab, (_, point_fold, point_group) in enumerate(self.slabs):
            r, J, _ = kept[0] if kept else self._evaluate(slab, vector, columns)
            for f in np.unique(point_fold):
                at = point_fold == f
                squared = np.sum((r[at] + J[at] @ steps[f]) ** 2, axis=1)
                sums += np.bincount(point_group[at], weights=squared, minlength=self.group_count)
                counts += np.bincount(point_group[at], minlength=self.group_count)
        with np.errstate(invalid="ignore", divide="ignore"):
            mse = sums / counts
        rms = float(np.sqrt(sums.sum() / max(counts.sum(), 1.0)))
        return mse, rms


def select_terms(
    cross_validation: CrossValidation,
    base_free: NDArray[np.bool_],
    families: dict[str, NDArray[np.intp]],
    alpha: float,
    names: Sequence[str],
) -> tuple[NDArray[np.bool_], ModelSelection, dict[str, str], str | None]:
    """Forward selection of the term families by cross-validation, then pruning inside them.

    Args:
        cross_validation: the held-out errors of the candidates.
        base_free: the free mask of the model without any candidate family.
        families: family name ("beta", "compliance", ...) -> the parameter indices of its
            candidates.
        alpha: the significance of the test.
        names: parameter names by index.

    Returns:
        (chosen free mask, the selection and its scores, parameter name -> reason for each
        candidate left out, a note when the selection had to be skipped or None). A selection
        that fails (e.g. a fit that cannot be done) keeps ``base_free``.
    """
    try:
        chosen_free, selection = select_groups(
            base_free, families, cross_validation.held_out, alpha, names
        )
        note = None
    except CalibrationError as error:
        note = f"model selection skipped ({error}): {', '.join(families)} not estimated"
        chosen_free, selection = base_free, ModelSelection("skipped", [], alpha=alpha)
    selection.samples = cross_validation.observations.sample_count
    selection.groups = cross_validation.group_count
    selection.folds = cross_validation.fold_count
    reasons: dict[str, str] = {}
    for kind, indices in families.items():
        if kind not in selection.chosen:
            scores = [c for c in selection.candidates if c.name.endswith(f" + {kind}")]
            reason = (
                "model selection skipped (see notes)"
                if not scores
                else "not kept by the model selection: the held-out error over "
                f"{selection.groups} groups did not drop beyond noise "
                f"(p = {scores[-1].p_value:.3g} >= {alpha:g})"
            )
            for i in indices:
                reasons[names[i]] = reason
    for i, p in selection.pruned.items():
        reasons[names[i]] = (
            "dropped by the model selection: without it the held-out error is not "
            f"significantly worse (p = {p:.3g} >= {alpha:g})"
        )
    return chosen_free, selection, reasons, note
