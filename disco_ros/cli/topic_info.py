"""`disco topic info TOPIC`: type and publisher/subscription counts (like `ros2 topic info`)."""
from __future__ import annotations

HELP = "show a topic's type and who publishes and subscribes to it"


def add_arguments(p) -> None:
    p.add_argument("topic", help="topic name")
    p.add_argument("-v", "--verbose", action="store_true", help="list the nodes")
    p.add_argument("--spin-time", type=float, default=0.5)


def main(args) -> int:
    import sys

    from disco_ros.cli._introspect import cli_node, resolve, topic_endpoints

    topic = resolve(args.topic)
    with cli_node("topic_info", args.spin_time) as node:
        me = node.get_fully_qualified_name()
        pubs, subs = topic_endpoints(node, topic)
    pubs = [p for p in pubs if p[0] != me]
    subs = [s for s in subs if s[0] != me]
    if not pubs and not subs:
        print(f"disco topic info: unknown topic {topic}", file=sys.stderr)
        return 1
    types = sorted({t for _, t in pubs + subs})
    print(f"Type: {', '.join(types)}")
    print(f"Publisher count: {len(pubs)}")
    if args.verbose:
        for n, t in pubs:
            print(f"  {n} [{t}]")
    print(f"Subscription count: {len(subs)}")
    if args.verbose:
        for n, t in subs:
            print(f"  {n} [{t}]")
    return 0
