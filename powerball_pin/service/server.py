"""Running the service: bind, announce, watch the model file, stop cleanly.

:func:`serve` is what ``powerball serve`` runs. It binds only to loopback (127.0.0.0/8, ::1,
``localhost``) unless a bearer token is given (:func:`check_bind`), says at start which it is,
cuts slow clients with tornado's header and body timeouts, polls the model file with
``--watch`` (:meth:`~powerball_pin.service.state.ModelHolder.reload`, on a thread of its own so
requests keep being answered from the old model meanwhile), and on SIGTERM, SIGHUP or Ctrl-C
stops accepting connections, lets the requests under way finish (at most
:data:`DRAIN_SECONDS`) and returns.
"""

from __future__ import annotations

import asyncio
import ipaddress
import signal
import sys
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from ..errors import PowerballError
from .operations import Limits

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
WATCH_SECONDS = 0.5
"""How often ``--watch`` looks at the model file's modification time, size and inode."""
DRAIN_SECONDS = 5.0
"""How long a stop waits for requests under way."""


class ServiceError(PowerballError, ValueError):
    """A service that cannot start as asked (an address without a token, a bad limit)."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address (127.0.0.0/8, ::1) or ``localhost``.

    Args:
        host: an IP literal or ``localhost``.

    Returns:
        True for loopback.

    Raises:
        ServiceError: ``host`` is neither an IP address nor ``localhost`` (names are not
            resolved: what a name means can change).
    """
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        raise ServiceError(f"--host: {host!r} is not an IP address (or localhost)") from None


def check_bind(host: str, token: str | None) -> bool:
    """Refuse a non-loopback address without a token.

    Args:
        host: the address to bind.
        token: the bearer token, or None.

    Returns:
        Whether the address is loopback.

    Raises:
        ServiceError: a non-loopback address and no token, or an empty token.
    """
    if token is not None and len(token) < 16:
        raise ServiceError("--token: use at least 16 characters (e.g. "
                           "python -c 'import secrets; print(secrets.token_urlsafe())')")
    loopback = is_loopback(host)
    if not loopback and token is None:
        raise ServiceError(f"--host {host} is not a loopback address: anyone who reaches it "
                           "could use the service; give --token TOKEN (clients send "
                           "Authorization: Bearer TOKEN)")
    return loopback


@dataclass
class Running:
    """A started service, for callers that run it in a thread (tests, benchmarks).

    Attributes:
        url: ``http://host:port``.
        port: the bound port (useful with port 0).
        stop: ask the service to stop (thread-safe).
        in_flight: the number of requests received and not yet answered.
    """

    url: str
    port: int
    stop: Callable[[], None] = field(repr=False)
    in_flight: Callable[[], int] = field(repr=False, default=lambda: 0)


def _announce(say: Callable[[str], None], url: str, holder, host: str, token: str | None,
              loopback: bool) -> None:
    """The start lines: where it listens, the model, and who may ask (loopback or a token)."""
    say(f"listening on {url}/ (model {holder.current.source}, revision 1, "
        f"{holder.current.solver.geometry_class} IK)")
    say("loopback only" if loopback else f"{host} is NOT loopback: every request needs "
        "Authorization: Bearer TOKEN (the page: " + url + "/?access_token=TOKEN)")
    if token is not None and loopback:
        say("every request needs Authorization: Bearer TOKEN")


async def _watch_loop(holder, loop: asyncio.AbstractEventLoop, reloader: ThreadPoolExecutor,
                      stopping: asyncio.Event, say: Callable[[str], None]) -> None:
    """Every :data:`WATCH_SECONDS` until the stop: reload a changed model file on the reload
    thread and publish it whole (or keep the old model and say why)."""
    while not stopping.is_set():
        if holder.changed():
            published = await loop.run_in_executor(reloader, holder.reload)
            if published:
                say(f"model reloaded: revision {holder.current.revision} "
                    f"(sha256 {holder.current.sha256[:12]})")
            elif holder.last_error:
                say(f"model file not reloaded, still revision {holder.current.revision}: "
                    f"{holder.last_error}")
        try:
            await asyncio.wait_for(stopping.wait(), WATCH_SECONDS)
        except asyncio.TimeoutError:
            pass


def serve(model_path: str | Path | None = None, host: str = DEFAULT_HOST,
          port: int = DEFAULT_PORT, token: str | None = None, watch: bool = False,
          limits: Limits | None = None, out: TextIO | None = None,
          on_ready: Callable[[Running], None] | None = None) -> int:
    """Run the service until SIGTERM, SIGHUP, Ctrl-C or ``Running.stop()``.

    Args:
        model_path: the model file (None: the embedded nominal Powerball).
        host: the address to bind (loopback unless ``token``).
        port: the TCP port (0: any free port, printed).
        token: the bearer token every request must carry, or None.
        watch: reload the model file when it changes.
        limits: the request limits (default :class:`~powerball_pin.service.operations.Limits`).
        out: where the start, reload and stop lines go (default stdout).
        on_ready: called with the :class:`Running` service once it listens.

    Returns:
        0 after a clean stop.

    Raises:
        ServiceError: an address without a token.
        ModelFileError: the model file does not load.
        OSError: the port cannot be bound.
    """
    import tornado.httpserver
    import tornado.netutil

    from .app import Service, make_app
    from .state import ModelHolder, warm_up

    out = out or sys.stdout
    limits = limits or Limits()
    loopback = check_bind(host, token)
    holder = ModelHolder(model_path)
    warm_up(holder.current)
    service = Service(holder, limits, token, host)
    loop = asyncio.new_event_loop()
    asyncio.set_event_loop(loop)
    sockets = tornado.netutil.bind_sockets(port, address=host.strip("[]"))
    server = tornado.httpserver.HTTPServer(
        make_app(service), max_body_size=limits.max_body_bytes,
        idle_connection_timeout=limits.idle_seconds, body_timeout=limits.body_seconds)
    server.add_sockets(sockets)
    bound = sockets[0].getsockname()[1]
    shown = f"[{host.strip('[]')}]" if ":" in host else host
    url = f"http://{shown}:{bound}"
    stopping = asyncio.Event()

    def say(text: str) -> None:
        print(f"powerball serve: {text}", file=out, flush=True)

    _announce(say, url, holder, host, token, loopback)
    reloader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="powerball-watch")

    def request_stop(*_: object) -> None:
        try:
            loop.call_soon_threadsafe(stopping.set)
        except RuntimeError:  # the loop is closed: the service has stopped already
            pass

    async def main() -> None:
        watcher = (loop.create_task(_watch_loop(holder, loop, reloader, stopping, say))
                   if watch else None)
        if on_ready is not None:
            on_ready(Running(url, bound, request_stop, lambda: service.in_flight))
        await stopping.wait()
        if watcher is not None:
            await watcher
        server.stop()  # no new connections
        deadline = loop.time() + DRAIN_SECONDS
        while service.in_flight and loop.time() < deadline:  # let the answers under way go out
            await asyncio.sleep(0.02)
        try:
            await asyncio.wait_for(server.close_all_connections(), DRAIN_SECONDS)
        except asyncio.TimeoutError:
            pass

    in_main = threading.current_thread() is threading.main_thread()
    signals = (signal.SIGINT, signal.SIGTERM, *((signal.SIGHUP,) if hasattr(signal, "SIGHUP")
                                                else ()))
    previous = {s: signal.signal(s, request_stop) for s in signals} if in_main else {}
    try:
        loop.run_until_complete(main())
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        service.executor.shutdown(wait=False, cancel_futures=True)
        reloader.shutdown(wait=False, cancel_futures=True)
        loop.close()
        asyncio.set_event_loop(None)
    say(f"stopped after {service.served} requests")
    return 0
