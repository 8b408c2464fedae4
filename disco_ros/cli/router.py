"""`disco router`: a Zenoh router for the cell, like rmw_zenoh's `ros2 run rmw_zenoh_cpp rmw_zenohd`.

Listens on tcp/[::]:7447 by default (rmw_zenoh's router config; sessions connect to
tcp/localhost:7447), reads ZENOH_ROUTER_CONFIG_URI and ZENOH_CONFIG_OVERRIDE as rmw_zenohd does.
Nodes find each other through it and then talk peer to peer.
"""
from __future__ import annotations

HELP = "run the Zenoh router the nodes connect to (like rmw_zenohd)"


def add_arguments(p) -> None:
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help="endpoint to listen on, repeatable (default tcp/[::]:7447 or the config file's)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help="another router to connect to, repeatable")
    p.add_argument("--quiet", action="store_true", help="no start-up line")


def main(args) -> int:
    import json
    import signal
    import sys
    import threading

    import zenoh

    from disco_ros.runtime._zenoh import make_config

    cfg = make_config("router")
    if args.listen:
        cfg.insert_json5("listen/endpoints", json.dumps(args.listen))
    if args.connect:
        cfg.insert_json5("connect/endpoints", json.dumps(args.connect))
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError as exc:
        print(f"disco router: cannot start: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        where = ", ".join(args.listen) if args.listen else cfg.get_json("listen/endpoints")
        print(f"disco router {session.zid()} listening on {where}", flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        session.close()
    return 0
