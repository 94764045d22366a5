"""Live views: Meshcat's own server on loopback, kept running until Ctrl-C.

``meshcat.Visualizer()`` starts ``meshcat.servers.zmqserver`` as a
subprocess bound to 127.0.0.1 (ports from 6000 for ZeroMQ, 7000 for the web
page) and keeps the scene tree, so a browser opened later gets the whole
scene. Nothing listens on other interfaces.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from ..errors import VisualizationError


def start_viewer():
    """A ``meshcat.Visualizer`` with its own server on 127.0.0.1; its URL is ``viewer.url()``."""
    import contextlib
    import io

    import meshcat

    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself; we print it once
        viewer = meshcat.Visualizer()
    url = viewer.url()
    if not url.startswith(("http://127.0.0.1:", "http://localhost:")):
        raise VisualizationError(f"Meshcat server is not on loopback: {url}")
    return viewer


def serve_until_interrupted(viewer, open_browser: bool = True, announce: Callable[[str], None] | None = None,
                            poll_s: float = 0.5) -> None:
    """Print the viewer URL, open it in a browser unless told not to, and wait for Ctrl-C."""
    announce = announce or (lambda text: print(text, file=sys.stdout, flush=True))
    url = viewer.url()
    announce(f"Meshcat viewer: {url}  (Ctrl-C to stop)")
    if open_browser:
        import webbrowser

        webbrowser.open(url, new=2)
    try:
        while True:
            time.sleep(poll_s)
    finally:
        process = getattr(viewer.window, "server_proc", None)
        if process is not None and process.poll() is None:
            process.kill()
            process.wait()
