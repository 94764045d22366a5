"""Which form of the Powerball kernel to run: interpreted, or compiled by Numba.

Numba's start-up costs 0.6-1 s per process (import 0.3-0.5 s, first call 0.35-0.7 s loading the
cached machine code), while the compiled kernel saves about 15 us per single pose (4.4 us against
19 us for ``IKSolver.solve``, measured under load) and 0.01-0.1 us per pose of a batch (against
the NumPy batch).
So by default the interpreted kernel (:mod:`powerball_pin.ik.nominal_equations`; the NumPy batch
of :mod:`powerball_pin.ik.batch` for N poses) serves the first :data:`COMPILE_AFTER` single poses
of a process, and the compiled one (:mod:`powerball_pin.ik.nominal_kernel`) the rest; a batch
uses it once it is loaded, or for at least :data:`COMPILE_BATCH` poses. A one-shot
``powerball ik`` never imports Numba. :func:`use_compiled_kernel` overrides the choice. Without
Numba (not installed, or ``POWERBALL_PIN_NO_NUMBA=1``) everything runs interpreted, with the same
answers (bitwise for one pose; the NumPy batch has the compiled batch's flags and its angles to
1e-15 rad, measured bitwise equal on 100,000 poses).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from ..compiled import numba_available
from .nominal_equations import pose_branches

COMPILE_AFTER = 1000
"""Single poses solved interpreted in a process before the compiled kernel is loaded."""

COMPILE_BATCH = 1_000_000
"""A batch of at least this many poses loads the compiled kernel (its start-up is then below
the time it saves)."""

_MODULE = "powerball_pin.ik.nominal_kernel"
_state: dict[str, int | bool | None] = {"calls": 0, "forced": None}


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
    the interpreted one is fastest on lists of Python floats).

    Returns:
        ``(pose_branches, compiled)``.
    """
    forced = _state["forced"]
    if forced is None:
        calls = _state["calls"]
        assert isinstance(calls, int)
        _state["calls"] = calls + 1
        compiled = calls >= COMPILE_AFTER
    else:
        compiled = bool(forced)
    if not compiled or not numba_available():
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


def compiled_batch(count: int) -> bool:
    """Whether a batch of ``count`` poses runs the compiled kernel.

    Args:
        count: the number of poses of the batch.

    Returns:
        True for the compiled batch, False for the NumPy one.
    """
    forced = _state["forced"]
    if forced is not None:
        return bool(forced) and numba_available()
    return numba_available() and (_MODULE in sys.modules or count >= COMPILE_BATCH)
