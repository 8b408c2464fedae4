"""kill -9 of every node of the running sim cell, once between goals and once during a goal;
after each, `disco up` respawns the node and the next language goal succeeds.

The cell runs under `disco up` (respawn on) on a private ROS domain. A goal killed in flight must
end with an error code (TIMEOUT / SERVICE_UNAVAILABLE / EXECUTION_FAILED) or, when the
orchestrator itself dies, with the client's call failing; never with a hang. The simulator's
restart (sim_bridge killed) resets its clock and scene: capture must recover on the new frames
without being restarted (the freshness rules in docs/faults.md).
"""
import os
import signal
import sys
import threading
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from _cell_procs import start_sim_cell, stop_sim_cell, wait_for  # noqa: E402

pytestmark = pytest.mark.slow

HAS_MODEL = os.path.isdir(os.path.join(os.path.dirname(__file__), "..", "models", "grasp_diffusion"))
NODES = ("grasp_sampler", "keyframe_reasoner", "capture", "executor", "orchestrator", "sim_bridge")
# the status stage at which each node is busy with the goal (the moment to kill it in flight)
BUSY_STAGE = {"capture": "capture", "keyframe_reasoner": "reason", "grasp_sampler": "sample",
              "executor": "execute", "orchestrator": "sample", "sim_bridge": "execute"}


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    if not HAS_MODEL:
        pytest.skip("models/grasp_diffusion checkpoint not committed")
    c = start_sim_cell(tmp_path_factory.mktemp("faults"), "test_faults_kill",
                       {"sample_timeout": 25.0, "execute_timeout": 60.0, "capture_timeout": 15.0,
                        "reason_timeout": 30.0})
    yield c
    stop_sim_cell(c)


def _pid(cell, node):
    from disco_ros.client import node_pid

    return node_pid(cell.log("up"), node)


def _kill_and_wait_respawn(cell, node):
    old = _pid(cell, node)
    assert old, f"no pid for {node} in the disco up log"
    os.kill(old, signal.SIGKILL)
    assert wait_for(lambda: (_pid(cell, node) or old) != old, 90), cell.log("up")[-2000:]
    return old


# a goal whose stage server is one of these, killed mid-call, gets SERVICE_UNAVAILABLE within seconds
KILLED_SERVER_NOTICED = ("keyframe_reasoner", "executor")
# nodes whose restart can break motion itself: the goal after their kill is executed and checked
# by the lift; after the others a planned goal (capture -> reason -> sample -> select) suffices
EXECUTE_AFTER = {"executor", "sim_bridge"}


def _goal_succeeds(cell, seed, execute=True):
    """Reset to one bottle and plan (or lift) it; retried while the respawned node is starting."""
    E = cell.client.E
    deadline = time.monotonic() + 240
    last = None
    while time.monotonic() < deadline:
        try:
            cell.client.reset_scene(seed=seed, families=["bottle"])
            last = cell.client.language_grasp("pick up the bottle", execute=execute, seed=seed, timeout=200)
        except Exception as e:  # noqa: BLE001 - a node still coming back (service missing, old frames)
            last = e
            time.sleep(2.0)
            continue
        if last.success:
            return last
        if last.error_code not in (E.SERVICE_UNAVAILABLE, E.TIMEOUT, E.STALE_CAMERA_DATA, E.NO_CAMERA_DATA):
            break
        time.sleep(2.0)
    raise AssertionError(f"no successful goal after the respawn: {getattr(last, 'message', last)!r}")


@pytest.mark.parametrize("node", NODES)
def test_kill_between_goals_then_a_goal_succeeds(cell, node):
    _kill_and_wait_respawn(cell, node)
    _goal_succeeds(cell, seed=3, execute=node in EXECUTE_AFTER)


@pytest.mark.parametrize("node", NODES)
def test_kill_during_a_goal_ends_it_with_a_code_then_a_goal_succeeds(cell, node):
    E = cell.client.E
    cell.client.reset_scene(seed=4, families=["bottle"])
    out = {}

    def goal():
        try:
            out["res"] = cell.client.language_grasp("pick up the bottle", execute=True, seed=4, timeout=200)
        except Exception as e:  # noqa: BLE001 - the orchestrator killed under the call
            out["err"] = e
        out["t"] = time.time()

    t0 = time.time()
    th = threading.Thread(target=goal)
    th.start()
    stage = BUSY_STAGE[node]
    assert wait_for(lambda: any(s[1] == stage and s[0] > t0 for s in cell.client.status), 120), \
        f"the goal never reached stage {stage}"
    if stage == "execute":
        time.sleep(1.5)   # the arm is moving
    t_kill = time.time()
    _kill_and_wait_respawn(cell, node)
    th.join(240)
    assert not th.is_alive(), "the goal hung after the kill"
    if "res" in out:
        r = out["res"]
        # killing a node a stage no longer needs may still let the goal finish
        assert r.success or r.error_code in (E.TIMEOUT, E.SERVICE_UNAVAILABLE, E.EXECUTION_FAILED,
                                             E.INTERNAL_ERROR), r.message
        if node in KILLED_SERVER_NOTICED and not r.success:   # issue #25: before, the stage's whole timeout
            took = out["t"] - t_kill
            print(f"{node} killed in stage {stage}: coded answer {took:.2f} s after the kill")
            assert r.error_code == E.SERVICE_UNAVAILABLE and took < 10.0, (took, r.message)
    else:
        assert node == "orchestrator", f"the call raised {out.get('err')!r}"
    _goal_succeeds(cell, seed=5, execute=node in EXECUTE_AFTER)
