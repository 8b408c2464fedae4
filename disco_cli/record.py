"""`disco record OUT`: write the cell's camera, joint and TF topics to a rosbag2 (MCAP) with rosbags.

The arguments and their help; the work is ``disco_ros.record.run``.
"""
from __future__ import annotations

from disco_cli.command import Command


HELP = "record camera, joint and TF topics to a rosbag2 MCAP bag"


def add_arguments(p) -> None:
    p.add_argument("out", help="output bag directory (rosbag2, MCAP storage)")
    p.add_argument("--cameras", default="front,left,top", help="comma-separated camera names")
    p.add_argument("--topic", action="append", default=[], metavar="TOPIC:TYPE",
                   help="extra topic, e.g. /disco/markers:visualization_msgs/msg/MarkerArray")
    p.add_argument("--duration", type=float, default=0.0, help="seconds to record (0: until Ctrl-C)")
    p.add_argument("--max-messages", type=int, default=0, help="stop after this many messages (0: no limit)")
    p.add_argument("--overwrite", action="store_true")


COMMANDS = (
    Command("record", HELP, add_arguments, "disco_ros.record:run"),
)
