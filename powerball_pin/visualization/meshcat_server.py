"""Meshcat's ZeroMQ / websocket server, bound to one address and ending with the command that
started it.

Meshcat's own ``meshcat.servers.zmqserver`` binds ZeroMQ to 127.0.0.1 but its web
server (tornado ``Application.listen(port)``) to every interface, IPv4 and IPv6,
so any host that reaches the machine gets the whole scene over the websocket; and
it starts in a session of its own, so it outlives its parent. This entry point
runs the same bridge with the web server bound to ``--host`` (default 127.0.0.1)
and stops when its parent process (``--parent-pid``) is gone, whatever ended it
(Ctrl-C, SIGTERM, kill -9). Run by :func:`powerball_pin.visualization.server.start_viewer`::

    python -m powerball_pin.visualization.meshcat_server --host 127.0.0.1 --parent-pid PID

It prints ``zmq_url=...`` and ``web_url=...`` lines, as Meshcat's server does.
"""

from __future__ import annotations

import argparse
import os

PARENT_POLL_MS = 500


def main() -> (
    None
):  # pragma: no cover - runs in the server subprocess (exercised by the live-view tests)
    """Run the Meshcat bridge on ``--host``; print its URLs; end with ``--parent-pid``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--parent-pid", type=int, default=None)
    args = parser.parse_args()

    import tornado.ioloop
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class BoundBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen, host = app.listen, self.host

            def listen_on_host(port, **kwargs):
                return listen(port, address=host, **kwargs)

            app.listen = listen_on_host
            return app

        def setup_zmq(self, url):
            # the command channel is between this process and its parent only: always loopback
            # IPv4 (ZMQ needs an IPv6 literal bracketed and its IPv6 option; "::1" looped over
            # every port as "in use")
            method, _, rest = url.partition("://")
            return super().setup_zmq(f"{method}://127.0.0.1:{rest.rsplit(':', 1)[1]}")

    bridge = BoundBridge(host=args.host)
    if ":" in args.host:  # an IPv6 literal is bracketed in a URL (RFC 3986)
        bridge.web_url = bridge.web_url.replace(f"//{args.host}:", f"//[{args.host}]:", 1)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    if args.parent_pid is not None:
        def parent_gone() -> None:
            if os.getppid() != args.parent_pid:
                tornado.ioloop.IOLoop.current().stop()

        tornado.ioloop.PeriodicCallback(parent_gone, PARENT_POLL_MS).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":  # pragma: no cover
    main()
