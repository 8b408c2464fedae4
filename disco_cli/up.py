"""`disco up CELL`: start a cell (config/cells/CELL.yaml) as separate node processes."""
from __future__ import annotations

from disco_cli.command import Command


HELP = "start every node of a cell description as its own process (Ctrl-C stops all)"


def add_arguments(p) -> None:
    p.add_argument("cell", help="cell name (config/cells/<cell>.yaml, e.g. sim, real) or a path")
    p.add_argument("--only", default="", help="comma-separated node names to start (default: all)")
    p.add_argument("--skip", default="", help="comma-separated node names not to start")
    p.add_argument("--stop-timeout", type=float, default=5.0,
                   help="seconds between SIGINT and SIGTERM when stopping (default 5)")
    p.add_argument("--no-color", action="store_true", help="no colored log prefixes")
    p.add_argument("--dry-run", action="store_true",
                   help="validate the description and print each node's command line")


def main(args) -> int:
    import sys

    from disco_ros.cell import CellError, load_cell
    from disco_ros.launcher import Launcher, format_commands

    split = lambda s: [x.strip() for x in s.split(",") if x.strip()]  # noqa: E731
    try:
        cell = load_cell(args.cell)
        if args.dry_run:
            print(f"cell {cell.name!r} ({cell.path}): {len(cell.nodes)} node(s)")
            for w in cell.warnings:
                print(f"warning: {w}")
            for line in format_commands(cell):
                print(line)
            return 0
        launcher = Launcher(cell, stop_timeout=args.stop_timeout,
                            color=False if args.no_color else None,
                            only=split(args.only), skip=split(args.skip))
        return launcher.run()
    except CellError as e:
        print(f"disco up: error: {e}", file=sys.stderr)
        return 2


COMMANDS = (
    Command("up", HELP, add_arguments, main),
)
