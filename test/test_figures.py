"""disco figures: the registry covers every README evaluation figure, each command parses, the
README's table is exactly what the committed JSONs give, and a quick run works."""
import json
import os
import subprocess
import sys

import pytest

from disco_cli import build_parser
from disco_lab import figures as F

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REGISTRY = os.path.join(ROOT, "config", "figures.yaml")
README = os.path.join(ROOT, "README.md")


def _readme():
    with open(README) as f:
        return f.read()


def test_every_evaluation_figure_of_the_readme_is_in_the_registry():
    text = _readme()
    figs = F.load_registry(REGISTRY)
    rows = [r for r in F.table_in(text).splitlines()[2:] if r.startswith("|")]
    assert [r.split(" | ")[0].lstrip("| ") for r in rows] == [f.what for f in figs]
    # no evaluation figure elsewhere in the figures section: every `disco eval` row is an entry
    section = text[text.index("## Measured figures"):text.index("## Commands")]
    outside = section.replace(F.table_in(text), "")
    assert not [ln for ln in outside.splitlines() if ln.startswith("| ") and "`disco eval " in ln]


def test_each_entrys_command_and_quick_command_parse_and_name_their_json():
    parser = build_parser()
    for fig in F.load_registry(REGISTRY):
        args = parser.parse_args(F.command_argv(fig.command))
        quick = parser.parse_args(F.quick_argv(fig, "/tmp/q"))
        for flag in F.OUTPUT_FLAGS:            # the quick run writes nothing outside its temp dir
            v = getattr(quick, flag.lstrip("-").replace("-", "_"), None)
            assert not v or str(v).startswith("/tmp/q/"), (fig.id, flag, v)
        outs = {getattr(args, a, None) for a in ("out_json", "json")}
        assert fig.json in outs, (fig.id, "the command must write the entry's JSON")


def test_the_readme_table_is_what_the_committed_jsons_give_and_their_commands_are_the_recorded_ones():
    figs = F.load_registry(REGISTRY)
    assert F.table_in(_readme()) == F.render_table(figs, ROOT)
    for fig in figs:
        path = os.path.join(ROOT, fig.json)
        if fig.awaiting or not os.path.exists(path):
            continue
        with open(path) as f:
            assert json.load(f)["command"] == fig.command, fig.id


def test_a_number_typed_into_the_table_is_caught():
    text = _readme()
    row = F.render_row(F.load_registry(REGISTRY)[0], ROOT)
    typed = text.replace(row, row.replace(" | ", " | 0.99 | ", 1))
    assert F.table_in(typed) != F.render_table(F.load_registry(REGISTRY), ROOT)


@pytest.mark.parametrize("bad, field", [({"id": "x"}, "what"), ({"id": "x", "what": "w", "command": "ls", "json": "j",
                                                                  "render": "steps"}, "disco command line"),
                                        ({"id": "x", "what": "w", "command": "disco a", "json": "j",
                                          "render": "awaiting"}, "reason"),
                                        ({"id": "x", "what": "w", "command": "disco a", "json": "j",
                                          "render": "typed"}, "render")])
def test_bad_entries_are_named(tmp_path, bad, field):
    import yaml

    p = tmp_path / "f.yaml"
    p.write_text(yaml.safe_dump({"figures": [bad]}))
    with pytest.raises(F.RegistryError, match=field):
        F.load_registry(str(p))


def test_replace_table_needs_one_pair_of_markers():
    assert F.replace_table(f"a\n{F.BEGIN}\nold\n{F.END}\nb", "new") == f"a\n{F.BEGIN}\nnew\n{F.END}\nb"
    with pytest.raises(ValueError, match="figures:begin"):
        F.replace_table("no markers", "new")


def test_disco_figures_quick_runs_one_cheap_figure(tmp_path):
    cmd = [sys.executable, "-m", "disco_cli", "figures", "--quick", "--only", "free_noise_curve_validation",
           "--readme", str(tmp_path / "untouched.md")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "free_noise_curve_validation: rc 0" in r.stdout
    assert not (tmp_path / "untouched.md").exists()
    r = subprocess.run([sys.executable, "-m", "disco_cli", "figures", "--only", "nope"], capture_output=True,
                       text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 1 and "unknown figure id(s) ['nope']" in r.stdout
