"""The candidate families of physical terms beyond the DH geometry, as data.

Each :class:`TermFamily` names a block of the parameter vector (a slice of
:class:`.parameters.ParameterSpace`) and the :class:`.result.CalibrationOptions` field that says
what to do with it: ``"auto"`` (a candidate of the model selection, :mod:`.model_selection`),
``"none"`` (fixed at its start value) or an explicit choice (``"on"``, ``"all"``, joint numbers:
estimated without a test). The pipeline, the selection and the summary iterate over
:data:`TERM_FAMILIES`; a new family is one more entry here: its slice in the parameter space, its
option field, and optionally its candidate groups and fixed-entry reasons, e.g. the joint-angle
harmonics (one group per joint)::

    TermFamily("harmonics", "harmonics", attrgetter("harmonic_slice"),
               "joint-angle harmonic errors", candidates=harmonic_groups,
               reasons=harmonic_reasons),

(the parameter space must then carry the block: ``ParameterSpace(..., harmonics=...)`` in
:func:`.pipeline.start`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from operator import attrgetter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .harmonic_terms import harmonic_groups, harmonic_reasons
from .parameters import ParameterSpace

Candidates = Callable[[ParameterSpace, NDArray[np.bool_], Any], dict[str, NDArray[np.intp]]]
"""(space, free mask, the option's setting) -> candidate group name -> parameter indices."""
Reasons = Callable[[ParameterSpace, Any], dict[str, str]]
"""(space, the option's setting) -> parameter name -> reason it is fixed before the analysis."""


@dataclass(frozen=True)
class TermFamily:
    """One family of candidate terms: its name (in reports and the selection), the option field,
    the parameter block, a short description and two optional hooks.

    ``candidates`` splits an ``auto`` family into several candidate groups, each tested on its own
    (e.g. one per joint); without it the family's free entries are one group named ``name``.
    ``reasons`` gives the entries fixed before the identifiability analysis (switched off, not
    among the joints asked for); beta and compliance have theirs in
    :func:`.model_selection.term_reasons`.
    """

    name: str
    option: str
    part: Callable[[ParameterSpace], slice | None]
    description: str
    candidates: Candidates | None = None
    reasons: Reasons | None = None

    def setting(self, options: Any) -> Any:
        """What the options ask for this family.

        Args:
            options: a :class:`.result.CalibrationOptions`.

        Returns:
            ``"auto"``, ``"none"`` or the explicit choice (``"on"``, ``"all"``, joint numbers).
        """
        return getattr(options, self.option)

    def groups(self, space: ParameterSpace, options: Any) -> dict[str, NDArray[np.intp]]:
        """The candidate groups of the model selection (empty unless the option is ``auto``).

        Args:
            space: the parameter space after the identifiability analysis (its free mask).
            options: a :class:`.result.CalibrationOptions`.

        Returns:
            Group name -> the free parameter indices of its members.
        """
        setting = self.setting(options)
        if setting != "auto":
            return {}
        if self.candidates is not None:
            return self.candidates(space, space.free, setting)
        part = self.part(space)
        if part is None:
            return {}
        indices = np.arange(part.start, part.stop)[space.free[part]]
        return {self.name: indices} if indices.size else {}

    def explicit(self, options: Any) -> bool:
        """True when the family is asked for explicitly (estimated without a test).

        Args:
            options: a :class:`.result.CalibrationOptions`.

        Returns:
            Neither ``"auto"`` nor ``"none"``.
        """
        return self.setting(options) not in ("auto", "none")


TERM_FAMILIES: tuple[TermFamily, ...] = (
    TermFamily("beta", "beta", attrgetter("beta_slice"),
               "Hayati beta where consecutive axes are nearly parallel"),
    TermFamily("compliance", "compliance", attrgetter("compliance_slice"),
               "joint compliance under gravity, q_eff = q - C g(q)"),
    TermFamily("harmonics", "harmonics", attrgetter("harmonic_slice"),
               "joint-angle harmonic errors, q_eff = q + s sin q + c cos q",
               candidates=harmonic_groups, reasons=harmonic_reasons),
)
"""The candidate families, in the order the selection tries them."""
