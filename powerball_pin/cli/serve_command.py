"""``powerball serve``: the model as a local HTTP/JSON service (docs/service.md).

Loopback only by default; any other ``--host`` needs ``--token``. Stops cleanly on Ctrl-C,
SIGTERM or SIGHUP (exit status 0).
"""

from __future__ import annotations

import argparse

from .arguments import add_model_argument, finite_float


def register(subparsers: argparse._SubParsersAction) -> None:
    serve = subparsers.add_parser(
        "serve", help="serve FK, IK, Jacobians and compensation over HTTP/JSON, and a browser page")
    add_model_argument(serve)
    serve.add_argument("--host", default="127.0.0.1",
                       help="address to bind (default 127.0.0.1; a non-loopback address needs "
                            "--token)")
    serve.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0: any)")
    serve.add_argument("--token", default=None,
                       help="bearer token every request must carry (Authorization: Bearer "
                            "TOKEN); at least 16 characters")
    serve.add_argument("--watch", action="store_true",
                       help="reload the model file when it changes (old or new model per "
                            "request, never a mix)")
    serve.add_argument("--max-body-bytes", type=int, default=4 * 1024 * 1024, metavar="N",
                       help="largest request body, bytes (413 beyond; default 4 MiB)")
    serve.add_argument("--max-batch", type=int, default=10_000, metavar="N",
                       help="most configurations or poses per batch request (413 beyond)")
    serve.add_argument("--request-seconds", type=finite_float, default=10.0, metavar="S",
                       help="longest batch computation before a 503 (default 10; a single pose "
                            "is answered at once)")
    serve.set_defaults(func=run_serve)


def run_serve(args: argparse.Namespace) -> int:
    from ..service.operations import Limits
    from ..service.server import ServiceError, serve

    if args.max_body_bytes < 1024 or args.max_batch < 1 or not args.request_seconds > 0:
        raise ServiceError("--max-body-bytes must be at least 1024, --max-batch at least 1, "
                           "--request-seconds positive")
    if args.watch and args.model is None:
        raise ServiceError("--watch needs --model FILE")
    limits = Limits(max_body_bytes=args.max_body_bytes, max_batch=args.max_batch,
                    request_seconds=args.request_seconds)
    return serve(args.model, args.host, args.port, args.token, args.watch, limits)
