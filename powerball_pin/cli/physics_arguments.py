"""``--compliance``, ``--beta``, ``--harmonic-error`` and ``--payload`` of ``powerball simulate``
and ``powerball demo``.

Values are parsed here into the simulator's SI settings (rad/Nm, rad, kg, m); a bad value is one
argparse error line (exit status 2). Imports nothing heavy.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

JOINTS = 6
REALISTIC = "realistic"
NONE = "none"


def _numbers(text: str, what: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected {what} or numbers separated by commas, got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"values must be finite, got {text!r}")
    return values


def compliance_argument(text: str) -> tuple[float, ...] | str | None:
    """``none``, ``realistic`` or six compliances in rad/Nm (``0,8.3e-5,8.3e-5,1.7e-4,5e-4,5e-4``).
    """
    text = text.strip().lower()
    if text == NONE:
        return None
    if text == REALISTIC:
        return REALISTIC
    values = _numbers(text, "none, realistic")
    if len(values) != JOINTS:
        raise argparse.ArgumentTypeError(f"expected none, realistic or {JOINTS} values in rad/Nm "
                                         f"(one per joint), got {len(values)} value(s)")
    if any(v < 0.0 for v in values) or any(v >= 0.1 for v in values):
        raise argparse.ArgumentTypeError(f"values are rad/Nm, >= 0 and below 0.1 (a stiffness of "
                                         f"1e4 Nm/rad is a compliance of 1e-4), got {text!r}")
    return tuple(values)


def beta_argument(text: str) -> tuple[float, ...] | None:
    """``none``, one angle in degrees (on joint 2, the nearly parallel axes 2-3) or six angles in
    degrees."""
    text = text.strip().lower()
    if text == NONE:
        return None
    values = _numbers(text, "none")
    if len(values) == 1:
        values = [0.0, values[0], 0.0, 0.0, 0.0, 0.0]
    if len(values) != JOINTS:
        raise argparse.ArgumentTypeError(
            f"expected none, one angle (joint 2) or {JOINTS} angles in degrees, "
            f"got {len(values)} values"
        )
    if any(abs(v) >= 10.0 for v in values):
        raise argparse.ArgumentTypeError(
            f"angles are degrees and must be small (|beta| < 10 deg), got {text!r}"
        )
    return tuple(math.radians(v) for v in values)


def harmonic_argument(text: str) -> tuple[float, ...] | None:
    """``none`` or ``JOINT:S_MRAD:C_MRAD`` terms separated by commas (``4:0.5:-0.3``): joint j's
    angle off by ``s sin q + c cos q``, milliradians; returned as 12 values in rad."""
    text = text.strip().lower()
    if text == NONE:
        return None
    values = [0.0] * (2 * JOINTS)
    for term in text.split(","):
        parts = term.split(":")
        try:
            joint, sine, cosine = int(parts[0]), float(parts[1]), float(parts[2])
        except (ValueError, IndexError):
            raise argparse.ArgumentTypeError(
                f"expected none or JOINT:S_MRAD:C_MRAD terms like 4:0.5:-0.3, got {term!r}"
            ) from None
        if len(parts) != 3 or not 1 <= joint <= JOINTS:
            raise argparse.ArgumentTypeError(
                f"expected JOINT:S_MRAD:C_MRAD with a joint 1..{JOINTS}, got {term!r}"
            )
        if not (math.isfinite(sine) and math.isfinite(cosine)) or max(
            abs(sine), abs(cosine)
        ) >= 100.0:
            raise argparse.ArgumentTypeError(
                f"harmonic errors are milliradians, finite and below 100, got {term!r}"
            )
        values[2 * joint - 2], values[2 * joint - 1] = sine * 1e-3, cosine * 1e-3
    return tuple(values)


def payload_argument(text: str) -> tuple[float, tuple[float, float, float]] | None:
    """``none``, ``KG`` or ``KG,X_MM,Y_MM,Z_MM`` (centre of mass in the flange frame, millimetres).
    """
    text = text.strip().lower()
    if text == NONE:
        return None
    values = _numbers(text.removesuffix("kg"), "none")
    if len(values) not in (1, 4):
        raise argparse.ArgumentTypeError(f"expected none, KG or KG,X_MM,Y_MM,Z_MM, got {text!r}")
    if values[0] < 0.0 or values[0] > 100.0:
        raise argparse.ArgumentTypeError(f"mass in kg must be in [0, 100], got {values[0]!r}")
    com = tuple(v * 1e-3 for v in values[1:]) if len(values) == 4 else (0.0, 0.0, 0.0)
    return values[0], (com[0], com[1], com[2])


def add_physics_arguments(
    parser: argparse.ArgumentParser, compliance: str = NONE, beta: str = NONE
) -> None:
    parser.add_argument(
        "--compliance",
        type=compliance_argument,
        default=compliance_argument(compliance),
        metavar="none|realistic|C1,...,C6",
        help="joint compliances of the true robot: none (rigid), realistic (harmonic-drive "
        "stiffness of the Powerball modules, 1.2e4/6e3/2e3 Nm/rad for shoulder/elbow/wrist) or six "
        f"values in rad/Nm; the markers are measured under gravity (default: {compliance})",
    )
    parser.add_argument(
        "--beta",
        type=beta_argument,
        default=beta_argument(beta),
        metavar="none|DEG|D1,...,D6",
        help="Hayati beta of the true robot in degrees: one value for joint 2 (axes 2-3 are "
        f"parallel) or six values (default: {beta})",
    )
    parser.add_argument(
        "--harmonic-error",
        type=harmonic_argument,
        default=None,
        metavar="none|J:S_MRAD:C_MRAD[,...]",
        help="joint-angle harmonic error of the true robot (gear/encoder eccentricity): joint J's "
        "angle off by S sin q + C cos q milliradians, e.g. 4:0.5:-0.3 (default: none)",
    )
    parser.add_argument(
        "--payload",
        type=payload_argument,
        default=None,
        metavar="none|KG[,X_MM,Y_MM,Z_MM]",
        help="payload on the flange, mass in kg and centre of mass in mm in the flange frame; "
        "also written into the nominal model (default: none)",
    )


def physics_settings(args: argparse.Namespace) -> dict[str, Any]:
    """Keyword arguments for :class:`powerball_pin.measurement.simulator.SimulationSettings`."""
    from ..measurement.simulation_settings import REALISTIC_POWERBALL_COMPLIANCE

    settings: dict[str, Any] = {
        "compliance_rad_per_nm": REALISTIC_POWERBALL_COMPLIANCE
        if args.compliance == REALISTIC
        else args.compliance,
        "beta_rad": args.beta,
        "harmonics_rad": args.harmonic_error,
    }
    if args.payload is not None:
        settings["payload_kg"], settings["payload_com_m"] = args.payload
    return settings


def physics_summary(settings: Any) -> str:
    """One line describing the true robot's physics (for the commands' output)."""
    parts = []
    if settings.compliance_rad_per_nm is not None and any(settings.compliance_rad_per_nm):
        stiffness = ", ".join(
            "rigid" if c == 0 else f"{1.0 / c:.3g}" for c in settings.compliance_rad_per_nm
        )
        parts.append(f"joint stiffness {stiffness} Nm/rad")
    if settings.beta_rad is not None and any(settings.beta_rad):
        parts.append("beta " + ", ".join(f"J{i + 1} {math.degrees(b):.3g} deg"
                                         for i, b in enumerate(settings.beta_rad) if b))
    harmonics = settings.harmonics_rad or ()
    if any(harmonics):
        parts.append("harmonic error " + ", ".join(
            f"J{j + 1} {harmonics[2 * j] * 1e3:.3g} sin q + {harmonics[2 * j + 1] * 1e3:.3g} cos q "
            "mrad" for j in range(len(harmonics) // 2) if harmonics[2 * j] or harmonics[2 * j + 1]))
    if settings.payload_kg:
        parts.append(f"payload {settings.payload_kg:g} kg")
    return "; ".join(parts) if parts else "rigid, standard DH, no payload"
