"""The orchestrator killed (kill -9) while the simulated arm executes its grasp: the executor, whose
supervisor it was, stops the arm: from /joint_states (the simulator's ground truth) every joint is
still within test_stop's STOP_BOUND_S (1 s) of the kill, and stays still. Before (issue #25) the
executor finished the grasp and the lift with no supervisor.

One simulated cell under `disco up` (respawn on), as test_stop; its speed helpers are reused.
"""
import os
import signal
import sys
import threading
import time

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from _cell_procs import start_sim_cell, stop_sim_cell, wait_for  # noqa: E402
import test_stop as stop  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    if not stop.HAS_MODEL:
        pytest.skip("models/grasp_diffusion checkpoint not committed")
    c = start_sim_cell(tmp_path_factory.mktemp("orch_kill"), "test_orchestrator_kill_sim",
                       {"sample_timeout": 60.0, "keyframe_tolerance": 0.5})
    rt = c.client.rt
    c.js = []                 # (wall time, q (7,), qd (7,), stamp s) of every /joint_states, as test_stop

    def on_js(m):
        if len(m.name) >= 7:
            c.js.append((time.monotonic(), np.asarray(m.position[:7], float), np.asarray(m.velocity[:7], float),
                         m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec))

    c.client.node.create_subscription(rt.get_interface("sensor_msgs/msg/JointState"), "/joint_states", on_js, 100)
    yield c
    stop_sim_cell(c)


def test_orchestrator_killed_mid_execute_the_arm_is_still_within_a_second(cell):
    from disco_ros.client import node_pid

    stop.scene(cell, "bottle", 11)
    t0 = time.time()
    th = threading.Thread(target=lambda: _goal(cell), daemon=True)
    th.start()
    assert wait_for(lambda: any(s[1] == "execute" and s[0] > t0 for s in cell.client.status), 200, 0.02), \
        cell.client.status[-5:]
    assert stop.wait_moving(cell), "the arm never moved"
    time.sleep(0.3)
    pid = node_pid(cell.log("up"), "orchestrator")
    assert pid
    t_kill = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    dt, peak = stop.wait_still(cell, t_kill)
    print(f"orchestrator killed mid-execute: arm still after {dt} s (peak {peak:.3f} rad/s after the kill)")
    assert dt is not None and dt < stop.STOP_BOUND_S, (dt, peak, stop.speed_trace(cell, t_kill))
    q_end = cell.js[-1][1]
    assert wait_for(lambda: cell.js[-1][0] > time.monotonic() - 0.2 and time.monotonic() - t_kill > dt + 2.0, 10)
    assert np.max(np.abs(cell.js[-1][1] - q_end)) < 1e-3     # and holds: the grasp and lift never resumed
    assert "is gone mid-execution: stopping the arm" in cell.log("up"), cell.log("up")[-3000:]


def _goal(cell):
    try:
        cell.client.language_grasp("pick up the bottle", execute=True, seed=11, timeout=200)
    except Exception:  # noqa: BLE001 - the orchestrator is killed under the call
        pass
