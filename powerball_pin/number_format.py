"""Numbers as people read them: fixed decimals without a ``-0.0000``, JSON without ``-0.0``.

``f"{-1e-9:.4f}"`` is ``"-0.0000"`` and ``json.dumps(-0.0)`` is ``"-0.0"``: a sign on a number
that is zero at the printed precision says something the value does not. Every table, JSON
document and view label of joint angles and poses formats through :func:`fixed` and
:func:`plain_float` (the ``powerball ik`` / ``fk`` printouts, their ``--json``, the IK view's
labels). No imports: any layer may use it.
"""

from __future__ import annotations


def plain_float(value: float) -> float:
    """``value`` with a negative zero made positive (``-0.0 + 0.0`` is ``+0.0`` in IEEE 754).

    Args:
        value: a float (NaN and infinities pass through).

    Returns:
        The same number, ``0.0`` for ``-0.0``.
    """
    return value + 0.0


def fixed(value: float, decimals: int = 4, sign: bool = False) -> str:
    """``value`` with ``decimals`` digits after the point, never a minus on a printed zero.

    Args:
        value: the number.
        decimals: digits after the decimal point.
        sign: always print the sign (``+0.50``, ``-0.50``, ``+0.00``), as the ``+`` format flag.

    Returns:
        The text, e.g. ``fixed(-1e-9) == "0.0000"``, ``fixed(-0.25, 2, sign=True) == "-0.25"``.
    """
    text = f"{value:{'+' if sign else ''}.{decimals}f}"
    if text[0] == "-" and text.strip("-0.") == "":
        text = ("+" if sign else "") + text[1:]
    return text
