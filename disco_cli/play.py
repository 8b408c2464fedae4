"""`disco play BAG`: publish a bag onto live topics with its original timing (like `ros2 bag play`).

The arguments and their help; the work is ``disco_ros.play.run``.
"""
from __future__ import annotations

from disco_cli.command import Command


HELP = "publish a rosbag2 MCAP bag onto live topics with its original timing"


def add_arguments(p) -> None:
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--topics", default="", help="comma-separated topics to play (default: all)")
    p.add_argument("--start-delay", type=float, default=1.0,
                   help="seconds to let subscribers discover the publishers before playing (default "
                        "1); then up to 10 s more until each subscriber seen in the graph is matched")
    p.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="also wait (within those 10 s) until every played topic has at least N matched "
                        "subscribers: on a loaded machine a subscriber may not be in the graph yet after "
                        "the start delay (default 0)")


COMMANDS = (
    Command("play", HELP, add_arguments, "disco_ros.play:run"),
)
