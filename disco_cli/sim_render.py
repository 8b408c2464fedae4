"""`disco sim-render`: PNGs of the simulated cell (families in the three views, grasp outlines).

The arguments and their help; the work is ``disco_lab.gallery.run``.
"""
from __future__ import annotations

from disco_cli.command import Command


HELP = "render the sim_bridge gallery: each family in front/left/top (+ part labels), grasp outlines"


def add_arguments(p):
    p.add_argument("--out", default="docs/img", help="output directory")
    p.add_argument("--seed", type=int, default=1)


COMMANDS = (
    Command("sim-render", HELP, add_arguments, "disco_lab.gallery:run"),
)
