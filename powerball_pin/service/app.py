"""The HTTP layer of ``powerball serve``: a tornado application over :mod:`.operations`.

Every answer is JSON (``{"error": "<one line>", "status": N}`` on failure) except the model's
YAML and URDF, the OpenAPI document and the browser page. The safety rules:

* a bearer token, when the service has one, on every request (``Authorization: Bearer T``,
  compared with :func:`hmac.compare_digest`, constant time): 401 without it;
* ``Host`` must be a loopback name or the bound address (403 otherwise: a web page elsewhere
  cannot reach the service by DNS rebinding), and a POST must say ``Content-Type:
  application/json`` (415 otherwise: a cross-origin page cannot send that without a CORS
  preflight, which the service never grants);
* the body is streamed and counted: 413 as soon as it passes ``max_body_bytes`` (from
  ``Content-Length`` before reading anything); batches over ``max_batch`` are 413 as well;
* one pose or configuration is computed at once on the event loop (:data:`INLINE`); batches and
  the page run on one worker thread with their own copies of the model's buffers, and an answer
  that takes longer than ``request_seconds`` is 503; slow clients are cut by the server's header
  and body timeouts (:mod:`.server`).
"""

from __future__ import annotations

import asyncio
import hmac
import json
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import tornado.web

from .operations import POST_OPERATIONS, Limits, frames, info, joint_limits
from .requests import PAYLOAD_TOO_LARGE, RequestError
from .state import ModelHolder

CHUNK_SLACK = 65536
"""Tornado reads a chunked body in chunks of this: it drops the connection at twice the body limit
(plus this), after the service has answered 413 at the limit."""
FORM = "application/x-www-form-urlencoded"
"""The one other body type: a single field ``json=<JSON text>`` (Octave's ``webwrite`` sends only
forms)."""
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "[::1]", "::1")


class Service:
    """What the handlers share: the model holder, the limits, the token and the worker thread.

    Args:
        holder: the current model.
        limits: per-request limits.
        token: the bearer token every request must carry, or None.
        host: the bound address (accepted in the ``Host`` header besides loopback names).
    """

    def __init__(self, holder: ModelHolder, limits: Limits, token: str | None = None,
                 host: str = "127.0.0.1") -> None:
        self.holder, self.limits = holder, limits
        self.token = None if token is None else token.encode()
        self.hosts = {*LOOPBACK_HOSTS, host, f"[{host}]"}
        self.executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="powerball-serve")
        self.served = 0
        """Requests answered (any status)."""
        self.in_flight = 0
        """Requests received and not yet answered."""

    async def compute(self, function: Any, *args: Any, timed: bool = True) -> Any:
        """Run ``function(*args)`` on the worker thread, at most ``request_seconds``.

        Args:
            function: the computation.
            *args: its arguments.
            timed: apply the time limit (False for the page's first build: bounded work that
                no request controls, seconds on a busy machine).

        Returns:
            Its result.

        Raises:
            RequestError: (503) it took longer than the limit.
        """
        future = self.executor.submit(function, *args)
        try:
            return await asyncio.wait_for(asyncio.wrap_future(future),
                                          self.limits.request_seconds if timed else None)
        except asyncio.TimeoutError:
            future.cancel()
            raise RequestError(f"the computation took longer than {self.limits.request_seconds:g} "
                               "s (the service's request time limit)", 503) from None


def host_name(host: str) -> str:
    """The name or address part of a ``Host`` header (the port dropped; IPv6 keeps its brackets).

    Args:
        host: the header value, e.g. ``127.0.0.1:8080`` or ``[::1]:8080``.

    Returns:
        ``127.0.0.1``, ``[::1]``.
    """
    if host.startswith("["):
        return host[: host.index("]") + 1] if "]" in host else host
    return host.rsplit(":", 1)[0]


def form_json(body: bytes) -> bytes:
    """The JSON text of a form body ``json=<url-encoded JSON>``.

    Args:
        body: the raw form body.

    Returns:
        The JSON text, UTF-8.

    Raises:
        RequestError: (400) anything but exactly one field named ``json``.
    """
    from urllib.parse import parse_qs

    try:
        fields = parse_qs(body.decode("ascii"), strict_parsing=True, max_num_fields=1)
    except (UnicodeDecodeError, ValueError):
        fields = {}
    if list(fields) != ["json"] or len(fields["json"]) != 1:
        raise RequestError(f"form body: must be one field json=<JSON text> ({FORM})")
    return fields["json"][0].encode()


def error_body(status: int, message: str) -> str:
    """The one-line JSON error answer.

    Args:
        status: the HTTP status.
        message: the reason, one line.

    Returns:
        ``{"error": message, "status": status}`` as text.
    """
    return json.dumps({"error": " ".join(message.split()), "status": status})


@tornado.web.stream_request_body
class ServiceHandler(tornado.web.RequestHandler):
    """Base handler: the checks of the module docstring, JSON errors, a counted streamed body."""

    service: Service

    def initialize(self, service: Service, content: Any = None) -> None:
        """Tornado's per-request set-up.

        Args:
            service: the shared state.
            content: the endpoint's computation.
        """
        self.service = service
        self.content = content
        self.chunks: list[bytes] = []
        self.size = 0
        self.counted = False
        self.form = False

    def set_default_headers(self) -> None:
        """JSON, never cached, no content sniffing."""
        self.set_header("Content-Type", "application/json; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.set_header("X-Content-Type-Options", "nosniff")
        self.set_header("Server", "powerball-pin")

    def fail(self, status: int, message: str) -> None:
        """Answer with the JSON error (unless an answer is already under way).

        Args:
            status: the HTTP status.
            message: the one-line reason.
        """
        if self._finished:
            return
        self.clear()
        self.set_status(status)
        if status == 401:
            self.set_header("WWW-Authenticate", 'Bearer realm="powerball-pin"')
        self.finish(error_body(status, message))

    def prepare(self) -> None:
        """Host, token, media type and body length, before the body is read."""
        self.service.in_flight += 1
        self.counted = True
        limits = self.service.limits
        host = host_name(self.request.host)
        if host not in self.service.hosts:
            return self.fail(403, f"Host {self.request.host!r:.80} is not this service's address")
        if self.service.token is not None:
            given = self.request.headers.get("Authorization", "")
            scheme, _, value = given.partition(" ")
            if scheme.lower() != "bearer":
                value = ""
            if self.request.path == "/" and self.request.method == "GET" and not value:
                value = self.get_query_argument("access_token", "")  # the page: a browser link
            if not hmac.compare_digest(value.strip().encode(), self.service.token):
                return self.fail(401, "missing or wrong bearer token (Authorization: Bearer "
                                      "TOKEN)")
        if self.request.method == "POST":
            media = self.request.headers.get("Content-Type", "").split(";")[0].strip().lower()
            if media not in ("application/json", FORM):
                return self.fail(415, "POST bodies must be sent as Content-Type: "
                                      f"application/json (or {FORM} with one field json=TEXT)")
            self.form = media == FORM
            length = self.request.headers.get("Content-Length")
            connection: Any = self.request.connection  # tornado's HTTP1Connection
            if length is not None and length.isdigit() and int(length) > limits.max_body_bytes:
                connection.set_max_body_size(limits.max_body_bytes)
                return self.fail(PAYLOAD_TOO_LARGE, f"request body of {int(length)} bytes, more "
                                 f"than the {limits.max_body_bytes} this service accepts")
            connection.set_max_body_size(2 * limits.max_body_bytes + CHUNK_SLACK)
        return None

    def data_received(self, chunk: bytes) -> None:
        """Count and keep a piece of the body; 413 once past the limit.

        Args:
            chunk: the bytes received.
        """
        self.size += len(chunk)
        if self.size > self.service.limits.max_body_bytes:
            self.chunks.clear()
            limit = self.service.limits.max_body_bytes
            self.fail(PAYLOAD_TOO_LARGE, f"request body over the {limit} bytes this service "
                                         "accepts")
        elif not self._finished:
            self.chunks.append(chunk)

    def write_error(self, status_code: int, **kwargs: Any) -> None:
        """Tornado's own errors (405, 500) as the one-line JSON error.

        Args:
            status_code: the HTTP status.
            **kwargs: tornado's exception information (not shown).
        """
        reason = self._reason if status_code != 500 else "internal error (a bug: see the log)"
        if status_code == 405:
            reason = f"{self.request.method} is not allowed on {self.request.path} (see " \
                     "/openapi.json)"
        self.finish(error_body(status_code, reason))

    def on_finish(self) -> None:
        """Count the answer."""
        self.service.served += 1
        self._uncount()

    def on_connection_close(self) -> None:
        """The client went away before its answer."""
        super().on_connection_close()
        self._uncount()

    def _uncount(self) -> None:
        if self.counted:
            self.counted = False
            self.service.in_flight -= 1


INLINE = frozenset({"/v1/fk", "/v1/jacobian", "/v1/ik", "/v1/ik/compensated", "/v1/deflection",
                    "/v1/deflection/compensate"})
"""Endpoints of one pose or configuration: bounded work (microseconds to a few milliseconds),
computed on the event loop with the snapshot's own Kinematics and IK solver, which saves two thread
hand-offs per request. Batches and the page run on the worker thread with the worker's copies
(:func:`~powerball_pin.service.state.worker_snapshot`), so no two threads share a buffer."""


def _on_worker(content: Any, snapshot: Any, *args: Any) -> Any:
    from .state import worker_snapshot

    return content(worker_snapshot(snapshot), *args)


class PostHandler(ServiceHandler):
    """``POST`` endpoints: the body goes to the operation of :data:`POST_OPERATIONS`."""

    async def post(self) -> None:
        """Compute the answer from one model snapshot: a single pose or configuration at once on
        the event loop, a batch (or the page's arms) on the worker thread under the time limit."""
        if self._finished:
            return
        service = self.service
        snapshot = service.holder.current  # one snapshot for the whole request
        try:
            body = b"".join(self.chunks)
            body = form_json(body) if self.form else body
            if self.request.path in INLINE:
                answer = self.content(snapshot, body, service.limits)
            else:
                answer = await service.compute(_on_worker, self.content, snapshot, body,
                                               service.limits)
        except RequestError as error:
            return self.fail(error.status, str(error))
        if not self._finished:
            self.finish(json.dumps(answer, allow_nan=False))


class GetHandler(ServiceHandler):
    """``GET`` endpoints: ``content(snapshot, limits)`` returns (media type, text or JSON value)."""

    async def get(self) -> None:
        """Compute the answer on the worker thread from one model snapshot."""
        if self._finished:
            return
        snapshot = self.service.holder.current
        try:
            if self.request.path != "/":
                media, value = self.content(snapshot, self.service.limits)
            else:
                media, value = await self.service.compute(_on_worker, self.content, snapshot,
                                                          self.service.limits, timed=False)
        except RequestError as error:
            return self.fail(error.status, str(error))
        self.set_header("Content-Type", media)
        self.finish(value if isinstance(value, str) else json.dumps(value, allow_nan=False))


class NotFoundHandler(ServiceHandler):
    """Anything else: 404 (or 405 for a known path with another method) as JSON."""

    def prepare(self) -> None:
        """The checks of every request, then 404."""
        super().prepare()
        self.fail(404, f"no endpoint {self.request.path!r:.80} (see /openapi.json)")


def _json(function: Any) -> Any:
    def content(snapshot: Any, limits: Limits) -> tuple[str, Any]:
        return "application/json; charset=utf-8", function(snapshot, limits)
    return content


def _text(media: str, attribute: str) -> Any:
    def content(snapshot: Any, limits: Limits) -> tuple[str, str]:
        return media, getattr(snapshot, attribute)
    return content


def get_contents() -> dict[str, Any]:
    """Path -> content function of every GET endpoint.

    Returns:
        The mapping (the page and OpenAPI document included).
    """
    from .openapi import openapi_document
    from .page import page_html

    return {
        "/": lambda snapshot, limits: ("text/html; charset=utf-8", page_html(snapshot)),
        "/openapi.json": lambda snapshot, limits: ("application/json; charset=utf-8",
                                                   openapi_document()),
        "/v1/info": _json(info),
        "/v1/limits": _json(lambda snapshot, limits: joint_limits(snapshot)),
        "/v1/frames": _json(lambda snapshot, limits: frames(snapshot)),
        "/v1/model": _text("application/json; charset=utf-8", "model_json"),
        "/v1/model.yaml": _text("application/yaml; charset=utf-8", "model_yaml"),
        "/v1/model.urdf": _text("application/xml; charset=utf-8", "urdf"),
    }


def make_app(service: Service) -> tornado.web.Application:
    """The tornado application of a service.

    Args:
        service: the shared state.

    Returns:
        The application (listen with :class:`tornado.httpserver.HTTPServer`).
    """
    from .page import VIEW_OPERATIONS

    routes: list[Any] = []
    for path, content in get_contents().items():
        routes.append((path.replace(".", r"\."), GetHandler, {"service": service,
                                                               "content": content}))
    for path, operation in {**POST_OPERATIONS, **VIEW_OPERATIONS}.items():
        routes.append((path, PostHandler, {"service": service, "content": operation}))
    return tornado.web.Application(routes, default_handler_class=NotFoundHandler,
                                   default_handler_args={"service": service},
                                   compress_response=False, serve_traceback=False,
                                   log_function=log_request)


def log_request(handler: tornado.web.RequestHandler) -> None:
    """Log 5xx answers (bugs, time-outs) to the ``powerball_pin.service`` logger; 4xx are the
    client's business and stay quiet.

    Args:
        handler: the finished request's handler.
    """
    if handler.get_status() >= 500:
        import logging

        logging.getLogger("powerball_pin.service").warning(
            "%d %s %s", handler.get_status(), handler.request.method, handler.request.path)
