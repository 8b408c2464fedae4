"""`disco replay BAG --instruction "..."`: capture, reasoning and sampling offline on a bag's frames.

No robot and no running cell: the capture, keyframe_reasoner and grasp_sampler nodes (plain rclpy
nodes) are built in this process with their params files, on an rclpy context with DDS discovery
switched off (``ROS_AUTOMATIC_DISCOVERY_RANGE=OFF``: nothing is sent to or received from another
process, even with a live cell on the same domain), and their service callbacks are called
directly, so replay runs exactly the code of the live cell. The bag's messages are deserialised
with ``rclpy.serialization`` into the generated classes; bags recorded before the move to rclpy
replay the same way.

Snapshots: the bag's camera streams go through the same approximate synchroniser as the capture
node (same slop); every complete synchronised set with a new stamp is one input snapshot. For each
one the output bag gets a ``disco_msgs/msg/LanguageGraspRecord`` on ``/disco/replay/result``
(keyframes, target, grasps, or the error code, message and failing stage) and a MarkerArray on
``/disco/markers``, both logged at the snapshot's own time. A damaged bag ends with an error record
(stage ``read``) whose message names the byte offset; camera frames left over without a complete
set at the end also get an error record. A PNG shows the front view with keyframes and grasps.
"""
from __future__ import annotations

from disco_cli.command import Command


HELP = "run capture + reasoning + sampling offline on a bag's camera frames; write results to a bag + PNG"


def add_arguments(p) -> None:
    p.add_argument("bag", help="input bag (rosbag2 directory or .mcap)")
    p.add_argument("--instruction", required=True)
    p.add_argument("--out", default="", help="output bag directory (default: <bag>_replay)")
    p.add_argument("--png", default="", help="output PNG (default: <out>.png)")
    p.add_argument("--seed", type=int, default=0, help="sampler seed (same seed as live -> same grasps)")
    p.add_argument("--mode", default="", help="none | vanilla | disco ('' = sampler default)")
    p.add_argument("--num-samples", type=int, default=0)
    p.add_argument("--gamma", type=float, default=0.0)
    p.add_argument("--max-snapshots", type=int, default=0, help="stop after this many snapshots (0: all)")
    p.add_argument("--no-sample", action="store_true", help="capture + reasoning only")
    p.add_argument("--config-dir", default="", help="directory with capture/keyframe_reasoner/grasp_sampler.yaml")
    p.add_argument("--overwrite", action="store_true")


COMMANDS = (
    Command("replay", HELP, add_arguments, "disco_ros.replay:run"),
)
