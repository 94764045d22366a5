"""Optional ahead-of-use compilation of numeric kernels with Numba (extra ``fast``).

A kernel is written once, as plain Python on floats and NumPy arrays (loops,
``math`` functions, no Python objects), and decorated with :func:`kernel`:

* with Numba installed (``pip install 'powerball-pin[fast]'``) it is compiled to
  machine code on first call (``nopython`` mode, no ``fastmath``: IEEE-754
  arithmetic in source order, so the compiled and interpreted kernels agree to
  the last bits of libm's ``atan2``/``sin``/``cos``), cached on disk beside the
  module (``__pycache__``) so later processes load it in milliseconds;
* without Numba, or with the environment variable ``POWERBALL_PIN_NO_NUMBA=1``,
  the same function runs in the interpreter (the pure-Python/NumPy fallback),
  with the same results, only slower.

The interpreted original stays reachable as ``compiled_function.py_func``, which
is what the tests compare against. Why Numba: it is pip-installable wheels for
every platform NumPy supports, well kept (PyData/Anaconda), needs no C compiler
on the user's machine, and keeps one source for the compiled and the fallback
kernel (a C extension would be a second implementation of each equation).
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Callable
from functools import lru_cache
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

DISABLE_VARIABLE = "POWERBALL_PIN_NO_NUMBA"

_switched_off = [False]


def interpret_kernels() -> None:
    """Run the kernels imported from now on interpreted, for the rest of the process: for a
    one-shot command (``powerball ik``), where Numba's start-up (0.6-1 s, more under load) exceeds
    what compiled code saves on one pose. Call it before the kernels' modules are imported (the
    kernels already imported keep their form).
    """
    _switched_off[0] = True
    numba_available.cache_clear()


@lru_cache(maxsize=1)
def numba_available() -> bool:
    """True when Numba is installed and :data:`DISABLE_VARIABLE` is not set to a true value.

    Asks the import system whether Numba is there without importing it (the import costs
    0.3-0.5 s: a caller that only asks, such as a small IK batch, must not pay it).
    """
    if _switched_off[0] or os.environ.get(DISABLE_VARIABLE, "").strip().lower() in {
            "1", "true", "yes", "on"}:
        return False
    if "numba" in sys.modules:
        return True
    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):
        return False


def kernel(function: F) -> F:
    """Compile ``function`` with ``numba.njit(cache=True)`` when Numba is available, else return it.

    Either way the result has ``py_func``, the interpreted original.
    """
    try:
        if not numba_available():
            raise ImportError(DISABLE_VARIABLE)
        import numba
    except ImportError:  # switched off, or installed but broken: the interpreted original
        function.py_func = function  # type: ignore[attr-defined]
        return function

    return numba.njit(cache=True, fastmath=False, nogil=True)(function)  # type: ignore[return-value]
