"""disco figures: every README evaluation figure from one registry (config/figures.yaml).

Each entry names the exact command that writes a JSON and how the README row is rendered from
that JSON, so that no number in the README's figures table is typed by hand:

    load_registry(path) -> [Figure]                 the entries, checked
    quick_argv(fig, tmp) -> argv                    the reduced (CI-size) command, outputs in tmp
    render_row(fig, root) / render_table(figs, root) the README rows, from the committed JSONs
    replace_table(readme_text, table)               the README with the table between the markers
    run(args)                                       the verb: run the commands, rewrite the README
"""
from __future__ import annotations

import json
import os
import shlex
from dataclasses import dataclass, field

BEGIN, END = "<!-- figures:begin -->", "<!-- figures:end -->"
HEADER = "| what | figure | command |\n|---|---|---|"
RENDERERS = ("paper_table", "sampler_noise", "steps", "awaiting")
# the flags through which an evaluation writes files: --quick sends them into its temp dir
OUTPUT_FLAGS = ("--out-json", "--out-md", "--png", "--fig-dir", "--json", "--out")


class RegistryError(ValueError):
    """A registry entry is missing a field or has a bad one (the message names it)."""


@dataclass(frozen=True)
class Figure:
    id: str
    what: str
    command: str
    json: str
    render: str
    quick: dict = field(default_factory=dict)
    methods: tuple = ()
    reason: str = ""

    @property
    def awaiting(self) -> bool:
        return self.render == "awaiting"


def load_registry(path: str = "config/figures.yaml") -> list:
    """The registry's entries as Figures; RegistryError naming the entry and field when one is bad."""
    import yaml

    with open(path) as f:
        doc = yaml.safe_load(f) or {}
    out, seen = [], set()
    for k, e in enumerate(doc.get("figures") or []):
        where = f"{path}: figures[{k}]"
        for key in ("id", "what", "command", "json", "render"):
            if not isinstance(e.get(key), str) or not e[key].strip():
                raise RegistryError(f"{where}: field {key!r} is missing or not a string")
        if e["id"] in seen:
            raise RegistryError(f"{where}: id {e['id']!r} appears twice")
        if e["render"] not in RENDERERS:
            raise RegistryError(f"{where}: render {e['render']!r} is not one of {RENDERERS}")
        if e["render"] == "awaiting" and not e.get("reason"):
            raise RegistryError(f"{where}: an awaiting figure needs a 'reason'")
        if not e["command"].startswith("disco "):
            raise RegistryError(f"{where}: command must be a disco command line")
        seen.add(e["id"])
        out.append(Figure(e["id"], e["what"], e["command"], e["json"], e["render"], dict(e.get("quick") or {}),
                          tuple(e.get("methods") or ()), e.get("reason", "")))
    if not out:
        raise RegistryError(f"{path}: no figures")
    return out


def command_argv(command: str) -> list:
    """The command's arguments after ``disco``."""
    words = shlex.split(command)
    return words[1:]


def quick_argv(fig: Figure, tmp: str) -> list:
    """``fig``'s command with its ``quick`` overrides applied (a flag's value replaced, or the flag
    added; true: a bare flag; a list: several values) and every output flag pointed into ``tmp``."""
    argv = command_argv(fig.command)
    overrides = dict(fig.quick)
    for flag in OUTPUT_FLAGS:
        if flag in argv:
            base = os.path.basename(argv[argv.index(flag) + 1]) or flag.strip("-")
            overrides[flag] = os.path.join(tmp, f"{fig.id}_{base}")
    for flag, value in overrides.items():
        values = [] if value is True else [str(v) for v in value] if isinstance(value, list) else [str(value)]
        if flag in argv:
            i = argv.index(flag)
            j = i + 1
            while j < len(argv) and not argv[j].startswith("--"):
                j += 1
            argv[i + 1:j] = values
        else:
            argv += [flag, *values]
    return argv


# ------------------------------------------------------------------------------------ rendering
def _pct(x) -> str:
    return f"{100 * x:.0f} %"


def render_paper_table(res: dict, fig: Figure) -> str:
    """Per method: seen and unseen success per family (mug / bottle / hammer / fork) ± the
    clustered standard error, the paper's numbers in brackets (disco_lab.evals.paper)."""
    from disco_lab.evals.paper import FAMILIES, LABELS, PAPER

    parts = []
    for m in fig.methods or tuple(res["methods"]):
        cells = []
        for split in ("seen", "unseen"):
            vals = [res["summary"].get(f"{m}/{split}/{f}") for f in FAMILIES]
            if not any(vals):
                continue
            txt = " / ".join("–" if v is None else f"{v['success']:.2f} ± {v['se']:.2f}" for v in vals)
            paper = PAPER[split].get(m)
            cells.append(f"{split} {txt}" + (f" ({' / '.join(f'{p:.2f}' for p in paper)})" if paper else ""))
        parts.append(f"{LABELS[m]}: " + "; ".join(cells))
    n = sum(r["n"] for r in res["rows"])
    return ("<br>".join(parts) + f"<br>({len(res.get('instances', []))} {res.get('split', 'validation')} instances, "
            f"{n} trials, {res.get('protocol', 'strict')} protocol; mug / bottle / hammer / fork)")


def render_sampler_noise(res: dict, fig: Figure) -> str:
    """Lifted by the keyframe's part, per mode against keyframe noise, and the sweep's gamma."""
    rows = res["summary"]
    modes = list(dict.fromkeys(r["mode"] for r in rows))
    noises = list(dict.fromkeys(r["noise_cm"] for r in rows))
    by = {(r["mode"], r["noise_cm"]): r for r in rows}
    txt = "; ".join(f"{m} " + " / ".join(f"{100 * by[(m, z)]['part_match']:.0f}" for z in noises) + " %" for m in modes)
    out = f"noise {' / '.join(f'{z:g}' for z in noises)} cm: {txt}"
    if res.get("best_gamma"):
        b = res["best_gamma"]
        out += f"; gamma chosen: {b['gamma']:g} (bound {b['bound']}, part match {_pct(b['part_match'])})"
    return out + f" ({res.get('heldout_instances')} instances)"


def render_steps(res: dict, fig: Figure) -> str:
    """Unconditional success at 32 samples per request, against reverse steps."""
    rows = [r for r in res["rows"] if r["samples"] == 32] or res["rows"]
    return ("steps " + " / ".join(str(r["steps"]) for r in rows) + ": unconditional "
            + " / ".join(f"{100 * r['uncond_success']:.0f}" for r in rows) + " %, by the keyframe's part "
            + " / ".join(f"{100 * r['part_match']:.0f}" for r in rows) + f" % ({rows[0]['samples']} samples)")


def render_figure(fig: Figure, root: str = ".") -> str:
    """The figure column of ``fig``'s README row, from its JSON (or why it is awaiting a re-run)."""
    if fig.awaiting:
        return f"awaiting a re-run: {fig.reason}"
    path = os.path.join(root, fig.json)
    if not os.path.exists(path):
        return f"awaiting a run: {fig.json} is not there yet"
    with open(path) as f:
        res = json.load(f)
    return {"paper_table": render_paper_table, "sampler_noise": render_sampler_noise,
            "steps": render_steps}[fig.render](res, fig)


def render_row(fig: Figure, root: str = ".") -> str:
    return f"| {fig.what} | {render_figure(fig, root)} | `{fig.command}` |"


def render_table(figs: list, root: str = ".") -> str:
    return "\n".join([HEADER] + [render_row(f, root) for f in figs])


def replace_table(text: str, table: str) -> str:
    """``text`` with everything between the BEGIN and END markers replaced by ``table``."""
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise ValueError(f"README: needs exactly one {BEGIN} ... {END} pair")
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    return f"{head}{BEGIN}\n{table}\n{END}{tail}"


def table_in(text: str) -> str:
    """The table between the markers of ``text``."""
    return text.split(BEGIN)[1].split(END)[0].strip("\n")


# ------------------------------------------------------------------------------------ the verb
def run_one(argv: list) -> int:
    """Run one disco command line in a child process (each evaluation sets up its own process)."""
    import subprocess
    import sys

    return subprocess.call([sys.executable, "-m", "disco_cli", *argv])


def run(args) -> int:
    import tempfile
    import time

    from disco_lab.report import pick_by_name

    try:
        figs = load_registry(args.registry)
    except (RegistryError, OSError) as e:
        print(f"error: {e}")
        return 1
    figs, err = pick_by_name(figs, args.only, lambda f: f.id, "figure id(s)", args.registry)
    if err:
        print(err)
        return 1
    tmp = tempfile.mkdtemp(prefix="disco_figures_") if args.quick else ""
    failed = []
    for fig in figs if not args.no_run else []:
        if fig.awaiting and not args.quick:
            print(f"{fig.id}: awaiting a re-run ({fig.reason}); not run")
            continue
        argv = quick_argv(fig, tmp) if args.quick else command_argv(fig.command)
        print(f"{fig.id}: disco {shlex.join(argv)}", flush=True)
        t0 = time.time()
        rc = run_one(argv)
        print(f"{fig.id}: rc {rc}, {time.time() - t0:.0f} s", flush=True)
        if rc:
            failed.append(fig.id)
    if not args.quick and not failed:
        with open(args.readme) as f:
            text = f.read()
        with open(args.readme, "w") as f:
            f.write(replace_table(text, render_table(load_registry(args.registry))))
        print(f"wrote the figures table of {args.readme}")
    if failed:
        print(f"error: failed: {failed}")
    return 1 if failed else 0
