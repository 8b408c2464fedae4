"""Output shared by the commands that write reports: figures and text files."""
from __future__ import annotations


def save(fig, path: str, dpi: int = 110) -> str:
    """Lay out ``fig``, write it to ``path`` (creating its folder) and close it; returns path."""
    import os

    import matplotlib.pyplot as plt

    fig.tight_layout()
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def write_texts(files) -> None:
    """Write each (path, text) of ``files``, creating folders; empty paths are skipped."""
    import os

    for path, text in files:
        if path:
            os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
            with open(path, "w") as f:
                f.write(text)
            print(f"wrote {path}")


def command_line(prog: str, args, skip=()) -> str:
    """The command that reproduces a run, from its parsed ``args``: every option with its value,
    store_true flags bare, unset ones ("", None, False) and ``skip`` left out."""
    parts = [prog]
    for k, v in vars(args).items():
        # "_..." are the command line's own attributes (the verb's Command), not options
        if k.startswith("_") or k in ("command", "subcommand", *skip) or v is None or v is False or v == "":
            continue
        flag = "--" + k.replace("_", "-")
        parts.append(flag if v is True else f"{flag} {v}")
    return " ".join(parts)


def pick_by_name(items: list, only: str, name_of, what: str, source: str) -> tuple:
    """(the items named in the comma list ``only``, or all when it is empty; an error line naming
    the unknown ones, or "")."""
    want = {s.strip() for s in only.split(",") if s.strip()}
    if not want:
        return list(items), ""
    unknown = want - {name_of(i) for i in items}
    if unknown:
        return [], f"error: --only: unknown {what} {sorted(unknown)} in {source}"
    return [i for i in items if name_of(i) in want], ""
