"""The OpenAPI 3.1 document of the service (``GET /openapi.json``; checked in as
docs/openapi.json, a test keeps the two equal).

Built from one table of fields (:data:`FIELDS`: JSON schema and description with the unit or the
quaternion order of every key) and one of endpoints (:data:`ENDPOINTS`: which keys each request
reads and each answer holds), so the document names exactly the keys :mod:`.operations` accepts;
a test posts to every endpoint and checks each answer's keys against it.
"""

from __future__ import annotations

from typing import Any

NUMBER = {"type": "number"}
BOOL = {"type": "boolean"}
TEXT = {"type": "string"}
REVISION = {"type": "integer"}


def _array(item: dict[str, Any], length: int | None = None) -> dict[str, Any]:
    schema: dict[str, Any] = {"type": "array", "items": item}
    if length is not None:
        schema.update(minItems=length, maxItems=length)
    return schema


MATRIX = _array(_array(NUMBER, 4), 4)
VECTOR = _array(NUMBER)
POSE = {"$ref": "#/components/schemas/Pose"}
SOLUTION = {"$ref": "#/components/schemas/Solution"}

FIELDS: dict[str, tuple[dict[str, Any], str]] = {
    "q_rad": (VECTOR, "joint angles q1..qn, rad (a batch: N x n)"),
    "q_effective_rad": (VECTOR, "joint angles the arm stands at under gravity, rad"),
    "q_commanded_rad": (VECTOR, "joint angles to command, rad"),
    "previous_q_rad": (VECTOR, "the current configuration, rad: solutions sorted by distance to "
                               "it (batch: n or N x n)"),
    "frame": (TEXT, "frame name (GET /v1/frames); default dh_flange "
              "(DH frame 6); 'flange' (REP 199's now, DH frame 6 before) is refused"),
    "deflected": (BOOL, "evaluate at the deflected angles q - C g(q) (the arm under gravity); "
                        "default false"),
    "reference": ({"type": "string", "enum": ["local_world_aligned", "local"]},
                  "Jacobian reference: at the frame origin with world axes, or frame axes"),
    "pose": (POSE, "target pose of frame in the world"),
    "poses": ({"oneOf": [_array(POSE), {"type": "object", "properties": {
        "matrix_m": _array(MATRIX)}}]}, "N target poses"),
    "respect_limits": (BOOL, "only solutions inside the joint limits; default true"),
    "nearest_only": (BOOL, "only the solution nearest previous_q_rad; default false"),
    "model_revision": (REVISION, "1 at start, +1 per reload of the model file (--watch)"),
    "matrix_m": (MATRIX, "T_frame_to_world, 4x4 row by row; translation in m (batch: N x 4 x 4)"),
    "position_m": (VECTOR, "frame origin in the world, m (batch: N x 3)"),
    "quaternion_wxyz": (VECTOR, "frame orientation, unit quaternion, order w x y z (scalar "
                                "first, w >= 0; batch: N x 4)"),
    "linear_m_per_rad": (_array(VECTOR), "Jacobian rows vx vy vz, 3 x n, (m/s) per (rad/s)"),
    "angular_rad_per_rad": (_array(VECTOR), "Jacobian rows wx wy wz, 3 x n, (rad/s) per "
                                            "(rad/s)"),
    "method": (TEXT, "IK path: analytic, refined or search"),
    "topologies": (_array(TEXT), "every branch code of the model, in branch order"),
    "solutions": (_array(SOLUTION), "the solutions, nearest previous_q_rad first when given"),
    "dropped": ({"type": "object", "additionalProperties": TEXT},
                "topology code -> why it is not among the solutions"),
    "valid": (_array(_array(BOOL)), "N x B: the branch reaches the pose"),
    "within_limits": (_array(_array(BOOL)), "N x B: valid and inside the joint limits"),
    "singular": (_array(_array(BOOL)), "N x B: at an elbow, shoulder or wrist singularity"),
    "gravity_torques_nm": (VECTOR, "gravity torque on each joint at q_rad, N m"),
    "joint_names": (_array(TEXT), "joint names in order"),
    "lower_rad": (VECTOR, "lower position limit of each joint, rad"),
    "upper_rad": (VECTOR, "upper position limit of each joint, rad"),
    "velocity_rad_per_s": (VECTOR, "velocity limit of each joint, rad/s"),
    "frames": (_array(TEXT), "frames FK and Jacobians accept"),
    "ik_frames": (_array(TEXT), "frames an IK target may name"),
    "nodes": (_array(TEXT), "scene-node names below an arm's root"),
    "matrices_column_major_m": (_array(_array(VECTOR)), "K x nodes x 16: each node's pose in "
                                "the arm frame, column-major as Meshcat reads it, m"),
}

BATCH_IK_Q = (_array(_array({"oneOf": [VECTOR, {"type": "null"}]})),
              "N x B x n joint angles, rad; null for a branch that does not reach the pose")
BATCH_FIELDS: dict[str, tuple[dict[str, Any], str]] = {
    "q_rad": (_array(VECTOR), "N configurations, N x n joint angles, rad"),
    "matrix_m": (_array(MATRIX), "N x 4 x 4 T_frame_to_world, row by row; translation in m"),
    "position_m": (_array(VECTOR), "N x 3 frame origins in the world, m"),
    "quaternion_wxyz": (_array(VECTOR), "N x 4 unit quaternions, order w x y z (w >= 0)"),
}
OVERRIDES: dict[str, dict[str, tuple[dict[str, Any], str]]] = {
    "/v1/fk/batch": BATCH_FIELDS,
    "/v1/ik/batch": {"q_rad": BATCH_IK_Q, "previous_q_rad": (
        {"oneOf": [VECTOR, _array(VECTOR)]}, "the current configuration(s), rad: n or N x n")},
    "/v1/view/arm_poses": {"q_rad": (_array(VECTOR), "K configurations (K <= 16), K x n, rad")},
}
"""Keys whose shape differs on an endpoint (batches)."""

INFO_KEYS = ("service", "version", "model_revision", "model_source", "model_sha256", "dof",
             "geometry_class", "ik_method", "topologies", "max_body_bytes", "max_batch",
             "request_seconds")

# path -> (summary, request keys (required marked with *), answer keys)
ENDPOINTS: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    "/v1/fk": ("forward kinematics of one configuration (rigid, or deflected under gravity)",
               ("q_rad*", "frame", "deflected"),
               ("model_revision", "frame", "deflected", "matrix_m", "position_m",
                "quaternion_wxyz")),
    "/v1/fk/batch": ("forward kinematics of N configurations", ("q_rad*", "frame", "deflected"),
                     ("model_revision", "frame", "deflected", "matrix_m", "position_m",
                      "quaternion_wxyz")),
    "/v1/jacobian": ("frame Jacobian [v; omega] = J dq", ("q_rad*", "frame", "reference",
                                                          "deflected"),
                     ("model_revision", "frame", "reference", "deflected", "linear_m_per_rad",
                      "angular_rad_per_rad")),
    "/v1/ik": ("every IK solution of one pose (422 when there is none)",
               ("pose*", "frame", "previous_q_rad", "respect_limits", "nearest_only"),
               ("model_revision", "frame", "method", "topologies", "respect_limits",
                "solutions", "dropped")),
    "/v1/ik/batch": ("every IK branch of N poses", ("poses*", "frame", "previous_q_rad"),
                     ("model_revision", "frame", "method", "topologies", "q_rad", "valid",
                      "within_limits", "singular")),
    "/v1/ik/compensated": ("IK under load: commanded angles whose deflected pose is the target",
                           ("pose*", "frame", "previous_q_rad", "respect_limits"),
                           ("model_revision", "frame", "respect_limits", "solutions")),
    "/v1/deflection": ("where the arm stands under gravity: q_eff = q - C g(q)", ("q_rad*",),
                       ("model_revision", "q_effective_rad", "gravity_torques_nm")),
    "/v1/deflection/compensate": ("commanded angles whose deflected configuration is given",
                                  ("q_effective_rad*",), ("model_revision", "q_commanded_rad")),
    "/v1/view/arm_poses": ("link poses of arms at K configurations (the browser page)",
                           ("q_rad*",), ("model_revision", "nodes", "matrices_column_major_m")),
}

GET_ENDPOINTS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "/v1/info": ("the model's identity and the service's limits", "json", INFO_KEYS),
    "/v1/limits": ("joint limits", "json", ("model_revision", "joint_names", "lower_rad",
                                            "upper_rad", "velocity_rad_per_s")),
    "/v1/frames": ("frame names", "json", ("model_revision", "frames", "ik_frames")),
    "/v1/model": ("the model as JSON (SI units: m, rad, kg; docs/model.md)", "json", ()),
    "/v1/model.yaml": ("the model file (YAML with units)", "application/yaml", ()),
    "/v1/model.urdf": ("the model's URDF", "application/xml", ()),
    "/openapi.json": ("this document", "json", ()),
    "/": ("the browser page (Meshcat scene, movable target, IK from the service)", "text/html",
          ()),
}

ERRORS = {
    "400": "malformed request (bad JSON, NaN, wrong shape, unknown key or frame)",
    "401": "missing or wrong bearer token", "403": "Host header not this service's address",
    "413": "body or batch too large", "415": "POST body not Content-Type: application/json",
    "422": "no answer (unreachable pose)", "503": "computation over the request time limit",
}


def _properties(keys: tuple[str, ...],
                overrides: dict[str, tuple[dict[str, Any], str]] | None = None) -> dict[str, Any]:
    table = {**FIELDS, **(overrides or {})}
    properties = {}
    for key in keys:
        schema, description = table.get(key, ({}, key))
        properties[key] = {**schema, "description": description}
    return properties


def _schemas() -> dict[str, Any]:
    pose = {"oneOf": [
        {"type": "object", "required": ["matrix_m"], "additionalProperties": False,
         "properties": _properties(("matrix_m",))},
        {"type": "object", "required": ["position_m", "quaternion_wxyz"],
         "additionalProperties": False, "properties": _properties(("position_m",
                                                                   "quaternion_wxyz"))},
        {"type": "object", "required": ["position_m", "quaternion_xyzw"],
         "additionalProperties": False, "properties": {
             **_properties(("position_m",)),
             "quaternion_xyzw": {**VECTOR, "description": "unit quaternion, order x y z w "
                                                          "(scalar last: ROS, SciPy)"}}},
    ], "description": "a rigid pose: 4x4 matrix (rows, m) or position (m) and unit quaternion"}
    solution_keys = ("topology", "q_rad", "q_commanded_rad", "q_effective_rad", "within_limits",
                     "singular", "singularity", "distance_to_previous_rad", "position_error_m",
                     "rotation_error_rad", "iterations")
    solution_fields: dict[str, tuple[dict[str, Any], str]] = {
        "topology": (TEXT, "branch code (Table 4.3 bits wes, or g01.. for a general 6R arm)"),
        "within_limits": (BOOL, "inside the joint limits (compensated: the commanded angles)"),
        "singular": (BOOL, "at an elbow, shoulder or wrist singularity"),
        "singularity": (TEXT, "which singularity, or empty"),
        "distance_to_previous_rad": ({"type": ["number", "null"]},
                                     "Euclidean joint distance to previous_q_rad, rad"),
        "position_error_m": ({"type": ["number", "null"]}, "position error of the pose, m"),
        "rotation_error_rad": ({"type": ["number", "null"]}, "rotation error of the pose, rad"),
        "iterations": ({"type": "integer"}, "refinement iterations (0 on the analytic path)"),
    }
    return {
        "Pose": pose,
        "Solution": {"type": "object", "properties": _properties(solution_keys, solution_fields)},
        "Error": {"type": "object", "required": ["error", "status"], "properties": {
            "error": {"type": "string", "description": "the reason, one line"},
            "status": {"type": "integer", "description": "the HTTP status"}}},
    }


def _error_responses() -> dict[str, Any]:
    body = {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}
    return {code: {"description": text, "content": body} for code, text in ERRORS.items()}


def openapi_document() -> dict[str, Any]:
    """The OpenAPI 3.1 document of every endpoint.

    Returns:
        The document as JSON-ready values.
    """
    from .. import __version__

    paths: dict[str, Any] = {}
    for path, (summary, request, answer) in ENDPOINTS.items():
        keys = tuple(k.rstrip("*") for k in request)
        overrides = OVERRIDES.get(path, {})
        paths[path] = {"post": {
            "summary": summary,
            "requestBody": {"required": True, "content": {"application/json": {"schema": {
                "type": "object", "additionalProperties": False,
                "required": [k.rstrip("*") for k in request if k.endswith("*")],
                "properties": _properties(keys, overrides)}}}},
            "responses": {"200": {"description": "the answer", "content": {"application/json": {
                "schema": {"type": "object", "properties": _properties(answer, overrides)}}}},
                **_error_responses()}}}
    for path, (summary, media, answer) in GET_ENDPOINTS.items():
        media_type = "application/json" if media == "json" else media
        schema: dict[str, Any] = {"type": "object", "properties": _properties(answer)} \
            if answer else {"type": "object" if media == "json" else "string"}
        paths[path] = {"get": {"summary": summary, "responses": {
            "200": {"description": "the answer", "content": {media_type: {"schema": schema}}},
            **{k: v for k, v in _error_responses().items() if k in ("401", "403")}}}}
    return {
        "openapi": "3.1.0",
        "info": {"title": "powerball-pin model service", "version": __version__,
                 "description": "FK, Jacobians, IK (all solutions), batch FK / IK, deflection "
                 "under load and its compensation for one robot model (powerball serve). SI "
                 "units named in every key; quaternions w x y z unless a key says xyzw. "
                 "POST bodies are JSON objects (Content-Type: application/json)."},
        "servers": [{"url": "http://127.0.0.1:8765"}],
        "components": {"schemas": _schemas(), "securitySchemes": {
            "bearer": {"type": "http", "scheme": "bearer",
                       "description": "required when the service was started with --token"}}},
        "security": [{}, {"bearer": []}],
        "paths": paths,
    }
