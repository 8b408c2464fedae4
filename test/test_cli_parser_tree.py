"""Every `disco` verb's command line is fixed: the parser tree (each verb's path, its arguments and
its --help text) equals the snapshot taken before the command line moved into its own package, so
a restructuring cannot change a verb, a flag, a default or a help line unnoticed.

Regenerate the snapshot only for a deliberate change of the command line:
    .venv/bin/python test/test_cli_parser_tree.py > test/fixtures/cli_parser_tree.json
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

SNAPSHOT = Path(__file__).parent / "fixtures" / "cli_parser_tree.json"
HELP_COLUMNS = "100"  # argparse wraps --help to $COLUMNS: fix it so the text compares exactly


def _action_record(action: argparse.Action) -> dict:
    return {
        "options": list(action.option_strings) or [action.dest],
        "nargs": None if action.nargs is None else str(action.nargs),
        "default": repr(action.default),
        "choices": None if action.choices is None or isinstance(action, argparse._SubParsersAction)
        else [str(c) for c in action.choices],
        "required": bool(action.required),
        "help": action.help,
    }


def parser_tree(parser: argparse.ArgumentParser, path: str = "disco") -> dict[str, dict]:
    """{command path: {"help": its --help text, "arguments": [...]}} for every parser in the tree."""
    tree = {path: {"help": parser.format_help(),
                   "arguments": [_action_record(a) for a in parser._actions
                                 if not isinstance(a, argparse._HelpAction)]}}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                tree.update(parser_tree(sub, f"{path} {name}"))
    return tree


def current_tree() -> dict[str, dict]:
    os.environ["COLUMNS"] = HELP_COLUMNS
    from disco_cli import build_parser

    return parser_tree(build_parser())


def test_every_verb_flag_and_help_text_is_unchanged():
    expected = json.loads(SNAPSHOT.read_text())
    tree = current_tree()
    assert sorted(tree) == sorted(expected), "verbs added or removed"
    changed = [path for path in expected if tree[path] != expected[path]]
    assert not changed, f"command lines changed: {changed}"


def test_the_comparison_notices_a_changed_flag():
    tree = current_tree()
    some_verb = next(p for p, rec in tree.items() if len(rec["arguments"]) > 1)
    tree[some_verb]["arguments"][-1]["default"] = "'something else'"
    assert tree[some_verb] != json.loads(SNAPSHOT.read_text())[some_verb]


if __name__ == "__main__":
    json.dump(current_tree(), sys.stdout, indent=1, sort_keys=True)
    print()
