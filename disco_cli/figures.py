"""`disco figures`: run every README evaluation figure's recorded command and write the README's
figures table from the JSONs they wrote; the work is ``disco_lab.figures.run``."""
from __future__ import annotations

from disco_cli.command import Command


HELP = "regenerate the README's evaluation figures (config/figures.yaml) and write its table from their JSON"


def add_arguments(p):
    p.add_argument("--registry", default="config/figures.yaml", help="the figures list")
    p.add_argument("--readme", default="README.md", help="the file whose figures table is rewritten")
    p.add_argument("--only", default="", help="comma list of figure ids (default: all)")
    p.add_argument("--quick", action="store_true",
                   help="run a reduced (CI-size) version of each command, outputs into a temp dir; the README "
                        "is left as it is")
    p.add_argument("--no-run", action="store_true", help="run nothing: only rewrite the table from the JSONs")


COMMANDS = (
    Command("figures", HELP, add_arguments, "disco_lab.figures:run"),
)
