"""`disco eval paper` end to end on one task x 2 trials: every method samples, trials and scores."""
import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-c", "import sys; from disco_ros.cli import main; sys.exit(main())", "eval", "paper"]


def _run(args, timeout=600):
    return subprocess.run(CLI + args, capture_output=True, text=True, timeout=timeout)


def test_one_task_two_trials_every_method(tmp_path):
    out = tmp_path / "paper.json"
    r = _run(["--only", "hammer_use", "--trials", "2", "--out-json", str(out), "--out-md", str(tmp_path / "paper.md"),
              "--png", str(tmp_path / "paper.png")])
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    res = json.loads(out.read_text())
    methods = {row["method"]: row for row in res["rows"]}
    assert set(methods) == {"none", "langdiff", "goaldiff", "vanilla", "disco", "disco_gt"}
    for m, row in methods.items():
        assert row["task"] == "hammer_use" and row["split"] == "unseen" and row["n"] == 2, (m, row)
        assert 0 <= row["ok"] <= row["lifted"] <= 2, (m, row)     # satisfied implies lifted
    # the keyframes came from the reasoner reading "use the hammer" (its handle), not from ground truth
    assert res["per_task"][0]["reasoner_parts"] and set(res["per_task"][0]["reasoner_parts"]) == {"handle"}
    md = (tmp_path / "paper.md").read_text()
    assert "| unseen | DISCO |" in md and "(0.80)" in md            # ours beside the paper's hammer figure
    assert (tmp_path / "paper.png").stat().st_size > 5000


@pytest.mark.parametrize("args, needle", [
    (["--only", "mug_lid"], "unknown task"),
    (["--methods", "disco,magic"], "unknown"),
    (["--langdiff", "/nonexistent/model", "--methods", "langdiff"], "no checkpoint"),
    (["--tasks", "/nonexistent/tasks.yaml"], "cannot read"),
])
def test_bad_arguments_fail_with_a_message(args, needle):
    r = _run(args + ["--trials", "1"], timeout=120)
    assert r.returncode == 1 and needle in r.stdout, r.stdout + r.stderr
