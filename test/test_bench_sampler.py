"""`disco bench sampler` on a small request: every figure it prints is there, the hand screen's too."""
import json
import subprocess
import sys


def test_bench_sampler_reports_latency_solver_and_screen_cost():
    r = subprocess.run([sys.executable, "-c", "import sys; from disco_cli import main; sys.exit(main())", "bench",
                        "sampler", "-n", "8", "--repeats", "1", "--cvxpy-steps", "1", "--steps", "10", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(r.stdout[r.stdout.index("{"):])
    assert res["num_samples"] == 8 and set(res["latency_median_s"]) == {"none", "vanilla", "disco"}
    assert res["max_abs_diff_vs_cvxpy"] < 1e-4             # our batched solve agrees with the reference
    assert res["hand_screen_s"] > 0 and 0 <= res["hand_screen_clear"] <= 8
