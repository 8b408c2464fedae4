"""`disco replay BAG --instruction "..."`: capture, reasoning and sampling offline on a bag's frames.

The arguments and their help; the work is ``disco_ros.replay.run``.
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
