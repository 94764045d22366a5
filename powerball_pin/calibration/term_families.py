"""The candidate families of physical terms beyond the DH geometry, as data.

Each :class:`TermFamily` names a block of the parameter vector (a slice of
:class:`.parameters.ParameterSpace`) and the :class:`.result.CalibrationOptions` field that says
what to do with it: ``"auto"`` (a candidate of the model selection, :mod:`.model_selection`),
``"none"`` (fixed at its start value) or an explicit choice (``"on"``, ``"all"``, joint numbers:
estimated without a test). The pipeline, the selection and the summary iterate over
:data:`TERM_FAMILIES`; a new family (e.g. joint-angle harmonics) is one more entry here, with its
slice in the parameter space, its option field and its fixed-entry reasons in
:func:`.model_selection.term_reasons`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from operator import attrgetter
from typing import Any

from .parameters import ParameterSpace


@dataclass(frozen=True)
class TermFamily:
    """One family of candidate terms: its name (in reports and the selection), the option field,
    the parameter block and a short description."""

    name: str
    option: str
    part: Callable[[ParameterSpace], slice | None]
    description: str

    def setting(self, options: Any) -> Any:
        """What the options ask for this family.

        Args:
            options: a :class:`.result.CalibrationOptions`.

        Returns:
            ``"auto"``, ``"none"`` or the explicit choice (``"on"``, ``"all"``, joint numbers).
        """
        return getattr(options, self.option)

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
)
"""The candidate families, in the order the selection tries them."""
