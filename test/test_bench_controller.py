"""`disco bench controller` (disco_lab.bench.controller): the figures it prints come from real
checks of executor plans, and the executor's plans pass the controller's whole-arm check."""
from disco_lab.bench.controller import format_report, measure


def test_the_benchmark_times_both_checks_on_accepted_executor_plans():
    fig = measure(repeats=1)
    assert fig["trajectories"] == 10     # approach + lift of five grasps, none refused (measure raises)
    for name in ("without_sweep", "with_sweep"):
        assert fig[name]["cpu_ms_median"] > 0
    assert fig["with_sweep"]["clearance_calls_median"] >= 1
    assert 0 < fig["vel_ratio_max"] < 1 and 0 < fig["acc_ratio_max"] < 1   # within the Panda's limits
    assert "whole-arm sweep" in format_report(fig)
