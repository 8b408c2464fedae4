"""The `disco` command line.

Subcommands are discovered from the modules of this package, so each feature adds its own file
without touching a central table:

- ``disco_ros/cli/<cmd>.py``            -> ``disco <cmd> ...``
- ``disco_ros/cli/<group>_<sub>.py``    -> ``disco <group> <sub> ...`` for the groups in GROUPS

A command module defines ``HELP`` (one line), ``add_arguments(parser)`` and ``main(args) -> int``.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

# Command groups whose subcommands live in <group>_<sub>.py modules.
GROUPS = {
    "bench": "print latency/throughput figures",
    "eval": "run an evaluation and print its table",
    "data": "build training data",
    "topic": "inspect topics of a running cell",
    "service": "inspect and call services of a running cell",
    "node": "inspect nodes of a running cell",
    "param": "list, get, set and dump the parameters of a running node",
    "security": "SROS2 keystore for the cell's enclaves, and whether Fast DDS can enforce it",
}


def _command_modules() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="disco", description="DISCO grasping cell")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    groups: dict[str, argparse._SubParsersAction] = {}
    for name in _command_modules():
        group, _, sub = name.partition("_")
        if group in GROUPS and sub:
            if group not in groups:
                gp = commands.add_parser(group, help=GROUPS[group])
                groups[group] = gp.add_subparsers(dest="subcommand", metavar="SUBCOMMAND", required=True)
            parent, cmd_name = groups[group], sub.replace("_", "-")
        else:
            parent, cmd_name = commands, name.replace("_", "-")
        module = importlib.import_module(f"{__name__}.{name}")
        sp = parent.add_parser(cmd_name, help=getattr(module, "HELP", ""))
        module.add_arguments(sp)
        sp.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._module.main(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
