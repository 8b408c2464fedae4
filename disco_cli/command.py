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
        if callable(self.run):
            return self.run
        module, _, function = self.run.partition(":")
        return getattr(importlib.import_module(module), function)
