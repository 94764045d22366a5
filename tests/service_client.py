"""The real service on a free loopback port, in a thread of the test process, and a urllib client.

``running_service(...)`` starts :func:`powerball_pin.service.server.serve` with port 0 (the OS
picks a free port) and yields its :class:`~powerball_pin.service.server.Running`; leaving the
block stops it and joins the thread. ``call(url, path, body)`` posts JSON (or GETs without a
body) and returns ``(status, parsed answer)``.
"""

from __future__ import annotations

import io
import json
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def running_service(model_path=None, **options: Any) -> Iterator[Any]:
    from powerball_pin.service.server import serve

    ready = threading.Event()
    box: dict[str, Any] = {}
    out = io.StringIO()

    def on_ready(running) -> None:
        box["running"] = running
        ready.set()

    def run() -> None:
        try:
            box["status"] = serve(model_path, port=0, out=out, on_ready=on_ready, **options)
        except BaseException as error:  # reported to the test below
            box["error"] = error
            ready.set()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(600), "the service did not start"
    if "error" in box:
        raise box["error"]
    running = box["running"]
    running.log = out
    try:
        yield running
    finally:
        running.stop()
        thread.join(30)
        assert not thread.is_alive(), "the service did not stop"
        assert box.get("status") == 0


def call(url: str, path: str, body: Any = None, headers: dict[str, str] | None = None,
         method: str | None = None, timeout: float = 60.0) -> tuple[int, Any]:
    data = None if body is None else (body if isinstance(body, bytes) else
                                      json.dumps(body).encode())
    request = urllib.request.Request(url + path, data=data, method=method)
    if data is not None:
        request.add_header("Content-Type", "application/json")
    for key, value in (headers or {}).items():
        request.add_header(key, value)
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            status, text, media = response.status, response.read(), response.headers.get(
                "Content-Type", "")
    except urllib.error.HTTPError as error:
        status, text, media = error.code, error.read(), error.headers.get("Content-Type", "")
    if media.startswith("application/json"):
        return status, json.loads(text)
    return status, text.decode()
