"""Which form of the Powerball kernel to run: interpreted, or compiled by Numba.

Numba's start-up costs 0.6-1 s per process (import 0.3-0.5 s, first call 0.35-0.7 s loading the
cached machine code), while the compiled kernel saves about 15 us per single pose (4.4 us against
19 us for ``IKSolver.solve``, measured under load) and 0.01-0.1 us per pose of a batch (against
the NumPy batch).

The rule (issue 26: no call of a running process may stall at 10x its warm median): **a running
process never switches a kind of call from interpreted to compiled on its own.** Loading Numba in
the middle of a loop of single poses was a 0.6 s stall at call 1,001. So by default:

* single poses run the interpreted kernel (:mod:`powerball_pin.ik.nominal_equations`) for the
  whole process;
* a batch runs the NumPy batch of :mod:`powerball_pin.ik.batch`, except a batch of at least
  :data:`COMPILE_BATCH` poses, which loads the compiled one (:mod:`powerball_pin.ik.nominal_kernel`;
  for so many poses Numba's start-up is below the NumPy batch's own time, so that call costs at
  most about twice what it would interpreted), after which every batch runs compiled (the batch
  kernel is then warm: no stall). A small batch never imports Numba.

The compiled kernel from the first call is the user's choice: :func:`use_compiled_kernel` in code,
or the environment variable :data:`COMPILE_VARIABLE` (``POWERBALL_PIN_COMPILE=1``) set before the
process starts, which pays Numba's start-up on the first IK call. Without Numba (not installed, or
``POWERBALL_PIN_NO_NUMBA=1``) everything runs interpreted, with the same answers (bitwise for one
pose; the NumPy batch has the compiled batch's flags and its angles to 1e-15 rad, measured bitwise
equal on 100,000 poses). The refined path of a calibrated Powerball runs compiled kernels from its
first call (:func:`seed_kernel`): its start-up is that first call's.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

from ..compiled import numba_available
from .nominal_equations import pose_branches

COMPILE_VARIABLE = "POWERBALL_PIN_COMPILE"
"""Environment variable: a true value (1, true, yes, on) at start is ``use_compiled_kernel()``."""

COMPILE_BATCH = 1_000_000
"""A batch of at least this many poses loads the compiled kernel (its start-up is then below
the time it saves)."""

_MODULE = "powerball_pin.ik.nominal_kernel"
_REFINER = "powerball_pin.ik.refine_kernel"


def _forced_at_start() -> bool | None:
    """True when :data:`COMPILE_VARIABLE` is set to a true value, else None (automatic)."""
    value = os.environ.get(COMPILE_VARIABLE, "").strip().lower()
    return True if value in {"1", "true", "yes", "on"} else None


_state: dict[str, bool | None] = {"forced": _forced_at_start(), "batch_warm": False}


def use_compiled_kernel(enabled: bool | None = True) -> bool:
    """Choose the Powerball kernel's form for the rest of the process.

    Args:
        enabled: True: compiled from now on (imports Numba now, when it is installed); False:
            interpreted single poses and the NumPy batch; None: the automatic choice (module
            docstring).

    Returns:
        Whether the compiled kernel will be used (False without Numba).
    """
    _state["forced"] = enabled
    if enabled and numba_available():
        import importlib

        importlib.import_module(_MODULE)
        return True
    return False


def forced_choice() -> bool | None:
    """The choice :func:`use_compiled_kernel` forced (shared by both closed-form kernels).

    Returns:
        True (compiled), False (interpreted) or None (the automatic choice).
    """
    forced = _state["forced"]
    return None if forced is None else bool(forced)


def single_pose_kernel() -> tuple[Callable[..., int], bool]:
    """The kernel function for one pose, and whether it is the compiled one (which takes arrays;
    the interpreted one is fastest on lists of Python floats): compiled only when forced
    (:func:`use_compiled_kernel`, :data:`COMPILE_VARIABLE`).

    Returns:
        ``(pose_branches, compiled)``.
    """
    if not _state["forced"] or not numba_available():
        return pose_branches, False
    from .nominal_kernel import pose_branches as compiled_kernel

    return compiled_kernel, True


def seed_kernel() -> tuple[Callable[..., int], bool]:
    """The kernel function that seeds the refined path (a calibrated Powerball), and whether it is
    the compiled one.

    The refined path runs the compiled refine kernel (:mod:`powerball_pin.ik.refine_kernel`), so
    Numba is loaded anyway: the compiled Powerball kernel is used from the first call, unless
    :func:`use_compiled_kernel` switched it off.

    Returns:
        ``(pose_branches, compiled)`` as :func:`single_pose_kernel`.
    """
    if _state["forced"] is False or not numba_available():
        return pose_branches, False
    from .nominal_kernel import pose_branches as compiled_kernel

    return compiled_kernel, True


def compiled_refiner() -> bool:
    """Whether the compiled refine kernel may polish a closed-form branch: when it is already
    loaded (the refined path of a calibrated model loaded it) or forced; otherwise the polish runs
    in NumPy (:func:`powerball_pin.ik.refine.newton_polish`), so a nominal arm never loads Numba
    mid-process.

    Returns:
        True for the compiled refiner.
    """
    forced = _state["forced"]
    if forced is not None:
        return bool(forced) and numba_available()
    return _REFINER in sys.modules


def compiled_batch(count: int) -> bool:
    """Whether a batch of ``count`` poses runs the compiled kernel: as forced, else for at least
    :data:`COMPILE_BATCH` poses or once a compiled batch has run in this process.

    Args:
        count: the number of poses of the batch.

    Returns:
        True for the compiled batch (the caller runs it: the batch kernel is warm from then on),
        False for the NumPy one.
    """
    forced = _state["forced"]
    if forced is not None:
        return bool(forced) and numba_available()
    if _state["batch_warm"] or (count >= COMPILE_BATCH and numba_available()):
        _state["batch_warm"] = True
        return True
    return False
