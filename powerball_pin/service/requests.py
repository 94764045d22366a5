"""Parsing and checking the JSON body of a service request, with the HTTP status of each failure.

Bodies are strict JSON in UTF-8 (RFC 8259): no NaN / Infinity, nesting bounded by the
interpreter's recursion limit (a ``RecursionError`` is a 400), size bounded by the service before
parsing (:mod:`.app`). This is :func:`json.loads` itself rather than the file parser
:func:`powerball_pin.model.input_limits.load_json`, whose character-by-character depth scan costs
about 1 us per byte (0.7 s for a 10,000-pose batch). The body is one object whose keys are
checked against the endpoint's list, so a misspelt key is named instead of silently ignored.
Numbers arrive in the units their key names (``q_rad`` in radians, ``position_m`` in metres);
quaternions are ``quaternion_wxyz`` (scalar first) or ``quaternion_xyzw`` (scalar last, ROS /
SciPy), normalised after a check that the norm is 1 within :data:`QUATERNION_NORM_TOLERANCE`.
No request names a file path.

Statuses: 400 for malformed input, 413 for a batch over the service's limit (the body limit is
enforced before parsing, :mod:`.app`), 422 for a well-formed request without an answer
(an unreachable pose).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import PowerballError

QUATERNION_NORM_TOLERANCE = 1e-6
"""A pose's quaternion must have norm 1 within this (it is then normalised)."""

BAD_REQUEST = 400
PAYLOAD_TOO_LARGE = 413
UNPROCESSABLE = 422


class RequestError(PowerballError, ValueError):
    """A request the service refuses: one line naming the key and the problem, and its status.

    Args:
        message: the one-line reason.
        status: the HTTP status (400 malformed, 413 too large, 422 no answer).
    """

    def __init__(self, message: str, status: int = BAD_REQUEST) -> None:
        super().__init__(message)
        self.status = status


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def parse_body(data: bytes, allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> dict:
    """The request body as a dict, strict JSON, only the ``allowed`` keys.

    Args:
        data: the raw body (UTF-8 JSON; empty means ``{}``).
        allowed: the keys the endpoint reads.
        required: the keys that must be present.

    Returns:
        The parsed object.

    Raises:
        RequestError: (400) not UTF-8, not JSON, NaN / Infinity, not an object, an unknown or
            missing key.
    """
    if not data.strip():
        body: Any = {}
    else:
        try:
            body = json.loads(data.decode("utf-8"), parse_constant=_no_constant)
        except UnicodeDecodeError:
            raise RequestError("request body: not UTF-8 text") from None
        except RecursionError:
            raise RequestError("request body: JSON nested too deeply") from None
        except ValueError as error:
            raise RequestError(f"request body: invalid JSON ({error})") from None
    if not isinstance(body, dict):
        raise RequestError(f"request body: must be a JSON object, got {type(body).__name__}")
    unknown = sorted(set(body) - set(allowed))
    if unknown:
        raise RequestError(
            f"request body: unknown key {unknown[0]!r}; accepted keys: {', '.join(allowed)}"
        )
    for key in required:
        if key not in body:
            raise RequestError(f"request body: missing key {key!r}")
    return body


def number_array(value: Any, key: str, shape: tuple[int | None, ...], unit: str,
                 max_rows: int | None = None) -> NDArray[np.float64]:
    """A nested list of finite numbers of a given shape as a float array.

    Args:
        value: the JSON value.
        key: its key, for the message.
        shape: the expected shape; ``None`` is any length (the batch axis).
        unit: the unit, for the message (e.g. ``"rad"``).
        max_rows: the largest length accepted on the first axis when it is ``None``.

    Returns:
        The float64 array.

    Raises:
        RequestError: 400 for anything but finite numbers of that shape, 413 for more than
            ``max_rows`` rows.
    """
    if max_rows is not None and isinstance(value, list) and len(value) > max_rows:
        raise RequestError(
            f"{key}: {len(value)} entries, more than the {max_rows} this service accepts "
            "per request (split the batch)", PAYLOAD_TOO_LARGE)
    wanted = " x ".join("N" if n is None else str(n) for n in shape)
    try:
        array = np.asarray(value)
    except ValueError:  # ragged nesting
        raise RequestError(f"{key}: must be a {wanted} array of numbers ({unit})") from None
    if array.dtype.kind not in "if" or array.ndim != len(shape) or any(
            n is not None and n != m for n, m in zip(shape, array.shape, strict=True)):
        got = "x".join(map(str, array.shape)) if array.dtype.kind in "if" else "not numbers"
        raise RequestError(f"{key}: must be a {wanted} array of numbers ({unit}), got {got}")
    array = array.astype(np.float64)
    if not np.all(np.isfinite(array)):
        raise RequestError(f"{key}: must be finite numbers ({unit})")
    return array


def joint_angles(body: dict, key: str, dof: int, optional: bool = False
                 ) -> NDArray[np.float64] | None:
    """One configuration (dof,) in radians from ``body[key]``.

    Args:
        body: the parsed body.
        key: e.g. ``"q_rad"``.
        dof: the model's number of joints.
        optional: None when the key is absent (else it is required).

    Returns:
        The (dof,) array, or None.

    Raises:
        RequestError: (400) missing, or not ``dof`` finite numbers.
    """
    if key not in body or body[key] is None:
        if optional:
            return None
        raise RequestError(f"request body: missing key {key!r}")
    return number_array(body[key], key, (dof,), "rad")


def pose(value: Any, key: str = "pose") -> NDArray[np.float64]:
    """A pose: ``{"matrix_m": 4x4}`` (rows; translation in m) or ``{"position_m": [x, y, z],
    "quaternion_wxyz": [w, x, y, z]}`` (or ``"quaternion_xyzw"``).

    Args:
        value: the JSON value.
        key: its key, for the message.

    Returns:
        The 4x4 transform (rigidity of a matrix is checked by the IK / FK it goes to).

    Raises:
        RequestError: (400) neither form, wrong shapes, non-finite numbers, a quaternion whose
            norm is not 1.
    """
    from ..model.transforms import (
        QUATERNION_KEYS,
        quaternion_to_wxyz,
        transform_from_xyz_quaternion,
    )

    if not isinstance(value, dict):
        raise RequestError(f"{key}: must be an object with matrix_m, or position_m and "
                           "quaternion_wxyz")
    if "matrix_m" in value:
        if len(value) != 1:
            raise RequestError(f"{key}: matrix_m goes alone (no position_m or quaternion)")
        return number_array(value["matrix_m"], f"{key}.matrix_m", (4, 4), "m")
    quaternions = [k for k in value if k in QUATERNION_KEYS and k != "quaternion"]
    extra = sorted(set(value) - {"position_m", *quaternions})
    if "position_m" not in value or len(quaternions) != 1 or extra:
        raise RequestError(f"{key}: give matrix_m, or position_m with one of quaternion_wxyz / "
                           "quaternion_xyzw" + (f" (unknown key {extra[0]!r})" if extra else ""))
    position = number_array(value["position_m"], f"{key}.position_m", (3,), "m")
    name = quaternions[0]
    quaternion = number_array(value[name], f"{key}.{name}", (4,), "unit quaternion")
    norm = float(np.linalg.norm(quaternion))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise RequestError(f"{key}.{name}: must be a unit quaternion, its norm is {norm:.6g}")
    wxyz = quaternion_to_wxyz(quaternion / norm, QUATERNION_KEYS[name])
    return transform_from_xyz_quaternion(position, wxyz)


def poses(value: Any, key: str, max_rows: int) -> NDArray[np.float64]:
    """N poses: a list of :func:`pose` objects, or ``{"matrix_m": N x 4 x 4}``.

    Args:
        value: the JSON value.
        key: its key, for the message.
        max_rows: the largest N accepted.

    Returns:
        (N, 4, 4) transforms, m.

    Raises:
        RequestError: 400 malformed, 413 more than ``max_rows`` poses.
    """
    if isinstance(value, dict) and set(value) == {"matrix_m"}:
        return number_array(value["matrix_m"], f"{key}.matrix_m", (None, 4, 4), "m", max_rows)
    if not isinstance(value, list):
        raise RequestError(f"{key}: must be a list of poses or {{\"matrix_m\": N x 4 x 4}}")
    if len(value) > max_rows:
        number_array(value, key, (None,), "poses", max_rows)  # raises the 413
    if not value:
        return np.zeros((0, 4, 4))
    return np.array([pose(item, f"{key}[{k}]") for k, item in enumerate(value)])


def flag(body: dict, key: str, default: bool) -> bool:
    """A boolean option.

    Args:
        body: the parsed body.
        key: its key.
        default: the value when absent.

    Returns:
        The flag.

    Raises:
        RequestError: (400) present but not true / false.
    """
    value = body.get(key, default)
    if not isinstance(value, bool):
        raise RequestError(f"{key}: must be true or false, got {value!r:.40}")
    return value


def choice(body: dict, key: str, choices: tuple[str, ...], default: str) -> str:
    """A string option out of a fixed list (or any string when ``choices`` is empty).

    Args:
        body: the parsed body.
        key: its key.
        choices: the accepted values (empty: any non-empty string).
        default: the value when absent.

    Returns:
        The string.

    Raises:
        RequestError: (400) not a string, or not one of ``choices``.
    """
    value = body.get(key, default)
    if not isinstance(value, str) or not value or len(value) > 200:
        raise RequestError(f"{key}: must be a non-empty string")
    if choices and value not in choices:
        raise RequestError(f"{key}: must be one of {', '.join(choices)}, got {value!r:.60}")
    return value
