"""`disco bench cell` (disco_lab.bench.cell): the figures it reports from a cell's goals, and the
console comparison's refusal of a running cell (a real two-cell run is `disco bench cell
--compare-console`, docs/console.md)."""
from types import SimpleNamespace

from disco_cli import main
from disco_lab.bench.cell import format_report, goal_plan, make_report, stage_seconds


def _result(times):
    return SimpleNamespace(stage_times=[SimpleNamespace(stage=s, seconds=t) for s, t in times])


def test_stage_seconds_sum_the_rounds_and_time_the_first_motion():
    st = stage_seconds(_result([("capture", 0.5), ("reason", 0.25), ("sample", 0.5), ("select", 0.25),
                                ("sample", 0.25), ("select", 0.25)]))
    assert st["rounds"] == 2 and st["sample"] == 0.75 and st["select"] == 0.5
    assert st["to_first_motion"] == 0.5 + 0.25 + 0.75 + 0.5


def test_the_report_has_medians_per_stage_and_family_and_names_each_failed_goal():
    args = SimpleNamespace(instruction="pick up the {family}", runs=3, max_objects=1, execute=False,
                           families=["mug", "bottle"])
    rows = [dict(stage_seconds(_result([("capture", c), ("sample", 0.5)])), wall=1.0, family=f, objects=1,
                 seed=k, ok=k != 2) for k, (c, f) in enumerate(((0.2, "mug"), (0.4, "bottle"), (0.6, "mug")))]
    report = make_report(args, rows, ["goal 2 (mug, seed 2): [TIMEOUT] stage 'sample'"], {})
    assert report["stages"]["capture"] == {"median_s": 0.4, "p90_s": 0.56, "n": 3}
    assert report["per_family"]["mug"]["capture"]["median_s"] == 0.4
    assert report["succeeded"] == 2 and report["rounds_histogram"] == {"1": 3}
    text = format_report(args, report)
    assert "succeeded 2/3" in text and "[TIMEOUT]" in text


def test_every_goal_names_one_object_of_its_scene():
    for seed, fam, scene in goal_plan(12, ["mug", "bottle", "hammer", "fork"], 3, seed=5):
        assert scene[0] == fam and scene.count(fam) == 1 and len(scene) <= 3


def test_the_console_comparison_refuses_a_running_cell(capsys):
    assert main(["bench", "cell", "--compare-console", "--use-running"]) == 2
    assert "--compare-console" in capsys.readouterr().out
