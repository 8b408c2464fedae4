"""Clustered standard errors (disco_lab.stats) on hand-built cases."""
import math

import pytest

from disco_lab.stats import cluster_counts, clustered_rate


def test_instances_whose_trials_agree_widen_the_error_well_beyond_the_binomial_one():
    # 5 instances x 20 trials: 3 always succeed, 2 always fail -> p = 0.6 on 100 trials, but
    # really 5 draws: the error is that of 5 coin flips, not of 100
    counts = {i: (20 if i < 3 else 0, 20) for i in range(5)}
    r = clustered_rate(counts)
    assert r["success"] == pytest.approx(0.6) and r["n"] == 100 and r["clusters"] == 5
    assert r["se_binomial"] == pytest.approx(math.sqrt(0.24 / 100))
    # C/(C-1) * sum (ok - p n)^2 / N^2 = 5/4 * (3 * 8^2 + 2 * 12^2) / 100^2
    assert r["se"] == pytest.approx(math.sqrt(5 / 4 * (3 * 64 + 2 * 144)) / 100)
    assert r["se"] > 4 * r["se_binomial"]


def test_one_trial_per_instance_gives_the_binomial_error_with_the_small_sample_factor():
    counts = {i: (int(i % 4 == 0), 1) for i in range(40)}
    r = clustered_rate(counts)
    assert r["se"] == pytest.approx(r["se_binomial"] * math.sqrt(40 / 39))


def test_instances_alike_do_not_widen_it():
    counts = {i: (10, 20) for i in range(5)}      # every instance at the pooled rate
    assert clustered_rate(counts)["se"] == pytest.approx(0.0, abs=1e-12)


def test_counts_are_summed_per_instance_over_tasks_and_bad_input_is_refused():
    rows = [dict(idx=1, ok=2, n=5), dict(idx=2, ok=0, n=5), dict(idx=1, ok=5, n=5)]
    assert cluster_counts(rows) == {1: (7, 10), 2: (0, 5)}
    assert math.isnan(clustered_rate({1: (3, 5)})["se"])   # one cluster: not estimable
    with pytest.raises(ValueError, match="counts: no trials"):
        clustered_rate({})


def test_every_table_uses_the_clustered_error():
    from disco_lab.evals.cell import summarise as cell_summary
    from disco_lab.evals.paper import summarise as paper_summary
    from disco_lab.evals.sampler import clustered_se

    # two tasks of one family over the same 2 instances: instance 1 always succeeds, 2 never
    rows = [dict(method="disco", split="seen", family="mug", task=t, n=20, ok=10,
                 instances=[dict(idx=1, n=10, ok=10), dict(idx=2, n=10, ok=0)]) for t in ("a", "b")]
    d = paper_summary(rows, [], ["disco"])["disco/seen/mug"]
    assert d["se_kind"] == "clustered" and d["clusters"] == 2 and d["n"] == 40
    assert d["se"] == pytest.approx(math.sqrt(2 * (10 ** 2 + 10 ** 2)) / 40) and d["se"] > 3 * d["se_binomial"]
    old = [{k: v for k, v in r.items() if k != "instances"} for r in rows]     # a run before the counts
    assert paper_summary(old, [], ["disco"])["disco/seen/mug"]["se_kind"] == "binomial"
    cell_rows = [dict(scene="single", split="seen", method="disco", seed=s, ok=s % 2 == 0, lifted_right=True)
                 for s in range(10)]
    c = cell_summary(cell_rows, ["single"], ["seen"], ["disco"])["disco/single/seen"]
    assert c["success"] == 0.5 and c["se"] == pytest.approx(c["se_binomial"] * math.sqrt(10 / 9))
    ents = [dict(idx=i, success=1.0 if i < 2 else 0.0) for i in range(4)]
    assert clustered_se(ents, "success", 8) == pytest.approx(clustered_rate({i: (8 * (i < 2), 8) for i in range(4)})["se"])


def test_recorded_commands_leave_the_command_lines_own_attributes_out():
    import argparse

    from disco_lab.report import command_line

    args = argparse.Namespace(trials=5, split="test", flag=True, off=False, empty="", _command=object())
    assert command_line("disco eval paper", args) == "disco eval paper --trials 5 --split test --flag"
