"""`disco eval paper` end to end on one task x 2 trials: every method samples, trials and scores."""
import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-c", "import sys; from disco_cli import main; sys.exit(main())", "eval", "paper"]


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
        # every trial is a success or has exactly one failure kind
        assert row["ok"] + sum(row[f] for f in ("pushed", "dropped", "wrong_part", "other")) == row["n"], (m, row)
        assert 0 <= row["unclear"] <= row["n"], (m, row)    # trials that had to take a grasp the screen rejected
    assert res["screen"] == "hand" and res["oversample"] == 4    # the default: every method screened alike
    # the keyframes came from the reasoner reading "use the hammer" (its handle), not from ground truth
    assert res["per_task"][0]["reasoner_parts"] and set(res["per_task"][0]["reasoner_parts"]) == {"handle"}
    md = (tmp_path / "paper.md").read_text()
    assert "| unseen | DISCO |" in md and "(0.80)" in md            # ours beside the paper's hammer figure
    assert "Why trials failed" in md
    assert (tmp_path / "paper.png").stat().st_size > 5000


@pytest.mark.parametrize("args, needle", [
    (["--only", "mug_lid"], "unknown task"),
    (["--methods", "disco,magic"], "unknown"),
    (["--langdiff", "/nonexistent/model", "--methods", "langdiff"], "no checkpoint"),
    (["--tasks", "/nonexistent/tasks.yaml"], "cannot read"),
    (["--keyframe-noise-cm", "-1"], "--keyframe-noise-cm"),
    (["--keyframe-noise-cm", "nan"], "--keyframe-noise-cm"),
    (["--oversample", "0"], "--oversample"),
])
def test_bad_arguments_fail_with_a_message(args, needle):
    r = _run(args + ["--trials", "1"], timeout=120)
    assert r.returncode == 1 and needle in r.stdout, r.stdout + r.stderr


def test_keyframe_noise_gives_every_trial_its_own_keyframes_the_same_for_every_method():
    import numpy as np

    from disco_core import inpainting as ip
    from disco_core.grasps.sampler import KeyframeSpec
    from disco_lab.evals.paper import noisy_case

    kfs = [KeyframeSpec(np.array([0.5, 0.0, 0.1])),
           KeyframeSpec(np.array([0.5, 0.0, 0.1]), type=ip.TYPE_APPROACH, direction=(0.0, 0.0, -1.0))]
    case = dict(keyframes=kfs, gt_keyframes=kfs[:1])
    a, b, again = noisy_case(case, 0.02, 7, 0), noisy_case(case, 0.02, 7, 1), noisy_case(case, 0.02, 7, 0)
    moved = [np.linalg.norm(c["keyframes"][0].position - kfs[0].position) for c in (a, b)]
    assert all(0.0 < d < 0.2 for d in moved)
    assert not np.allclose(a["keyframes"][0].position, b["keyframes"][0].position)   # per trial
    np.testing.assert_array_equal(a["keyframes"][0].position, again["keyframes"][0].position)  # per method
    assert a["keyframes"][1] is kfs[1]                                               # approach kept
    np.testing.assert_array_equal(kfs[0].position, [0.5, 0.0, 0.1])                   # input untouched


def test_each_failed_trial_has_one_reason():
    from types import SimpleNamespace as T

    from disco_lab.evals.paper import failure_kind

    assert failure_kind(T(success=True, held=True, pushed_held_object=False), True) is None
    assert failure_kind(T(success=True, held=True, pushed_held_object=False), False) == "wrong_part"
    assert failure_kind(T(success=False, held=True, pushed_held_object=True), False) == "pushed"
    assert failure_kind(T(success=False, held=False, pushed_held_object=True), False) == "pushed"
    assert failure_kind(T(success=False, held=False, pushed_held_object=False), False) == "dropped"
    assert failure_kind(T(success=False, held=True, pushed_held_object=False), False) == "other"
