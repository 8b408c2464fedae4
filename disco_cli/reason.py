"""`disco reason "<instruction>" --scene <seed>`: reason keyframes on a simulated scene, print them,

The arguments and their help; the work is ``disco_lab.reason.run``.
"""
from __future__ import annotations

from disco_cli.command import Command


HELP = "reason keyframes for an instruction on a sim scene; prints steps + keyframes, writes a PNG"


def add_arguments(p):
    p.add_argument("instruction")
    p.add_argument("--scene", type=int, default=0, help="scene seed")
    p.add_argument("--objects", type=int, default=None, help="number of objects (default: 1 + seed %% 3)")
    p.add_argument("--families", nargs="*", default=None, help="object families, one per object or a pool")
    p.add_argument("--colors", nargs="*", default=None, help="one colour per object (sim palette names)")
    p.add_argument("--backend", choices=("offline", "openai"), default="offline")
    p.add_argument("--base-url", default="http://127.0.0.1:8000/v1", help="openai backend endpoint")
    p.add_argument("--model", default="gpt-4o", help="openai backend model")
    p.add_argument("--no-noise", action="store_true")
    p.add_argument("--png", default="", help="output PNG (default out/reason_<seed>.png)")


COMMANDS = (
    Command("reason", HELP, add_arguments, "disco_lab.reason:run"),
)
