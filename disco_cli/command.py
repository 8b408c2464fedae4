"""One `disco` verb: its name, one line of help, the function that adds its arguments, and what runs it."""
from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass
from typing import Callable, Union

# A verb runs either a function of the CLI module itself (a ros2cli stand-in that prints what it
# queries) or "package.module:function" of the lab or the cell, imported only when that verb runs,
# so that `disco --help` and `disco topic list` never import torch, MuJoCo or open3d.
Runner = Union[Callable[[argparse.Namespace], int], str]


@dataclass(frozen=True)
class Command:
    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Runner

    def runner(self) -> Callable[[argparse.Namespace], int]:
        return self.run if callable(self.run) else import_runner(self.run)


def import_runner(ref: str) -> Callable[[argparse.Namespace], int]:
    """The function named by "package.module:function", imported now."""
    module, _, function = ref.partition(":")
    return getattr(importlib.import_module(module), function)


def by_env(runners: dict[str, str], defaults: dict[str, dict]) -> Callable[[argparse.Namespace], int]:
    """A verb whose ``--env`` picks the lab function that runs it (``runners``: env ->
    "module:function") and the defaults of its options left unset (``defaults``: env -> {dest:
    value}, for options whose default is None), e.g. `disco train --env pusht`."""
    def run(args: argparse.Namespace) -> int:
        for dest, value in defaults.get(args.env, {}).items():
            if getattr(args, dest, None) is None:
                setattr(args, dest, value)
        return import_runner(runners[args.env])(args)
    return run


def add_env_argument(parser: argparse.ArgumentParser, runners: dict[str, str], help: str) -> None:
    """``--env`` of a ``by_env`` verb: its choices are the runners' envs, the first the default."""
    parser.add_argument("--env", default=next(iter(runners)), choices=tuple(runners), help=help)
