"""The arithmetic of `disco soak`: RSS growth after warm-up, per node, across a respawn."""
from disco_lab.soak import growth_after_warmup, node_pids, rss_mb


def test_growth_is_measured_from_the_first_sample_after_warmup():
    s = [{"goal": g, "pid": {"capture": 10}, "rss": {"capture": mb}} for g, mb in ((0, 100), (20, 150), (40, 160))]
    assert growth_after_warmup(s, 20) == {"capture": 10}


def test_anonymous_memory_is_measured_apart_from_the_whole_rss():
    s = [{"goal": g, "pid": {"capture": 10}, "rss": {"capture": mb}, "anon": {"capture": an}}
         for g, mb, an in ((0, 100, 50), (20, 150, 90), (40, 130, 92))]
    assert growth_after_warmup(s, 20) == {"capture": -20}
    assert growth_after_warmup(s, 20, "anon") == {"capture": 2}


def test_a_respawned_node_is_measured_under_its_new_pid_only():
    s = [{"goal": 0, "pid": {"executor": 1}, "rss": {"executor": 300}},
         {"goal": 20, "pid": {"executor": 1}, "rss": {"executor": 400}},
         {"goal": 30, "pid": {"executor": 2}, "rss": {"executor": 120}},
         {"goal": 40, "pid": {"executor": 2}, "rss": {"executor": 125}}]
    assert growth_after_warmup(s, 20) == {"executor": 5}


def test_rss_of_this_process_and_no_cell_nodes_here():
    import os

    assert rss_mb(os.getpid()) > 1
    assert 1 < rss_mb(os.getpid(), "RssAnon") < rss_mb(os.getpid())
    assert rss_mb(10 ** 9) is None
    assert isinstance(node_pids(), dict)


def test_only_the_nodes_of_this_cells_domain_are_measured():
    import os
    import subprocess
    import sys

    env = dict(os.environ, ROS_DOMAIN_ID="197")
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", "--ros-args", "-r", "__node:=capture"],
                         env=env)
    try:
        import time

        time.sleep(0.5)
        assert node_pids("197").get("capture") == p.pid
        assert "capture" not in node_pids("198") or node_pids("198")["capture"] != p.pid
    finally:
        p.kill()
        p.wait()
