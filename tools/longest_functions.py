"""Print the longest functions of some packages: `python tools/longest_functions.py [-n 10] DIR...`.

A review aid (issue #22 asks for no function over 80 lines in nodes and CLI modules): counts the
lines from a function's `def` to its last line, nested functions included in their parent.
"""
from __future__ import annotations

import argparse
import ast
from pathlib import Path


def function_lengths(roots: list[str]) -> list[tuple[int, str]]:
    """[(lines, "path:line name")] for every function and method under the roots, longest first."""
    rows = []
    for root in roots:
        for path in sorted(Path(root).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    rows.append((node.end_lineno - node.lineno + 1, f"{path}:{node.lineno} {node.name}"))
    return sorted(rows, reverse=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="+")
    parser.add_argument("-n", type=int, default=10)
    args = parser.parse_args()
    for lines, where in function_lengths(args.roots)[:args.n]:
        print(f"{lines:5d}  {where}")


if __name__ == "__main__":
    main()
