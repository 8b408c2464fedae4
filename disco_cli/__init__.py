"""The `disco` command line: argument parsing and printing, nothing else.

Each module of this package is one verb or one group of verbs:

- a verb module (``disco_cli/up.py`` -> ``disco up``) defines ``COMMANDS`` with one ``Command``;
- a group module (``disco_cli/eval.py`` -> ``disco eval paper|cell|...``) defines ``GROUP_HELP``
  and ``COMMANDS``, one ``Command`` per sub-verb.

A ``Command`` names the function that runs it: the lab's (``disco_lab``) for evaluations,
benchmarks, data and training, the cell's (``disco_ros``) for the ros2cli and rosbag2 stand-ins.
Adding a verb is adding a ``Command`` to the right module (docs/ARCHITECTURE.md).
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from disco_core.process_setup import configure_process


def _verb_modules() -> list:
    names = sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_") and m.name != "command")
    return [importlib.import_module(f"{__name__}.{name}") for name in names]


def _add_command(subparsers, command) -> None:
    parser = subparsers.add_parser(command.name, help=command.help)
    command.add_arguments(parser)
    parser.set_defaults(_command=command)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="disco", description="DISCO grasping cell")
    verbs = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in _verb_modules():
        if hasattr(module, "GROUP_HELP"):
            group = verbs.add_parser(module.__name__.rpartition(".")[2], help=module.GROUP_HELP)
            subverbs = group.add_subparsers(dest="subcommand", metavar="SUBCOMMAND", required=True)
            for command in module.COMMANDS:
                _add_command(subverbs, command)
        else:
            for command in module.COMMANDS:
                _add_command(verbs, command)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    configure_process()   # before any verb imports MuJoCo or a text model
    try:
        return int(args._command.runner()(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
