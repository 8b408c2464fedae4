"""Stop: cancelling the language goal (action cancel) or the operator's /disco/stop ends the goal
at the next safe point with CANCELLED, and a trajectory being executed is cancelled on the
controller: from /joint_states (ground truth of the simulated arm) the arm stops moving.

One simulated cell for the module (`disco up` of a derived sim cell, as test_cell_e2e):
- cancel while the sampler is frozen (SIGSTOP) in the sample stage -> CANCELLED at once;
- cancel while the arm moves in the execute stage -> CANCELLED, the arm still within STOP_BOUND_S;
- /disco/stop during a service-started execute -> the same; /disco/stop with no goal -> success.
"""
import os
import signal
import sys
import threading
import time

import numpy as np
import pytest
import rclpy.action

sys.path.insert(0, os.path.dirname(__file__))
from _cell_procs import start_sim_cell, stop_sim_cell, wait_for  # noqa: E402

pytestmark = pytest.mark.slow

HAS_MODEL = os.path.isdir(os.path.join(os.path.dirname(__file__), "..", "models", "grasp_diffusion"))
STOP_BOUND_S = 1.0        # s from the cancel request until every arm joint is below STILL_RAD_S
STILL_RAD_S = 0.01        # rad/s
MOVING_RAD_S = 0.05


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    # keyframe_tolerance 0.5: the first feasible round is taken (a shorter goal before execute)
    c = start_sim_cell(tmp_path_factory.mktemp("stop"), "test_stop",
                       {"sample_timeout": 60.0, "keyframe_tolerance": 0.5})
    rt = c.client.rt
    c.Act = rt.get_interface("disco_msgs/action/LanguageGrasp")
    c.action = rclpy.action.ActionClient(c.client.node, c.Act, "/disco/language_grasp")
    c.Trigger = rt.get_interface("std_srvs/srv/Trigger")
    c.stop_cli = c.client.node.create_client(c.Trigger, "/disco/stop")
    c.js = []                 # (wall time, q (7,), qd (7,), stamp s) of every /joint_states

    def on_js(m):
        if len(m.name) >= 7:
            c.js.append((time.monotonic(), np.asarray(m.position[:7], float), np.asarray(m.velocity[:7], float),
                         m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec))

    c.client.node.create_subscription(rt.get_interface("sensor_msgs/msg/JointState"), "/joint_states", on_js, 100)
    assert c.action.wait_for_server(timeout_sec=60)
    yield c
    stop_sim_cell(c)


def E(cell):
    return cell.client.E


def speed_now(cell):
    return float(np.max(np.abs(cell.js[-1][2]))) if cell.js else 0.0


SPEED_WINDOW_S = 0.1


def joint_speeds(js, t_from):
    """(wall time, max joint speed) of each /joint_states received after t_from, the speed from
    the positions SPEED_WINDOW_S of sim time (header stamps) apart.

    From positions, not the reported velocity: a wrist servo held at its torque limit (the hand
    stopped against the bottle) chatters at the integrator's step, and MuJoCo then reports
    +-0.09 rad/s for a joint whose position stays within 5e-5 rad; the sim freezes a state at
    rest with whatever velocity it had at that instant. From stamps, not receive times: on a
    loaded machine the messages arrive in bursts."""
    wall = np.array([r[0] for r in js])
    q = np.array([r[1] for r in js])
    stamp = np.array([r[3] for r in js])
    out = []
    for i in np.flatnonzero(wall >= t_from):
        j = int(np.searchsorted(stamp, stamp[i] - SPEED_WINDOW_S))
        if j < i and stamp[i] - stamp[j] > 0.5 * SPEED_WINDOW_S:
            out.append((float(wall[i]), float(np.max(np.abs(q[i] - q[j])) / (stamp[i] - stamp[j]))))
    return out


def stop_time(cell, t_cancel, hold=1.0):
    """Seconds from t_cancel until the arm's max joint speed stays below STILL_RAD_S for `hold` s
    (None if it never does), and the peak speed after t_cancel."""
    s = joint_speeds(list(cell.js), t_cancel)
    peak = max((v for _, v in s), default=0.0)
    for i, (t, v) in enumerate(s):
        rest = [w for u, w in s[i:] if u <= t + hold]
        if v < STILL_RAD_S and all(w < STILL_RAD_S for w in rest) and s[-1][0] >= t + hold:
            return t - t_cancel, peak
    return None, peak


def wait_still(cell, t_cancel, hold=1.0):
    """Wait until the arm has been still for `hold` s, or until it could no longer meet
    STOP_BOUND_S; then stop_time. (A fixed sleep would cut the record short on a loaded machine
    and report a slow stop as no stop at all.)"""
    wait_for(lambda: stop_time(cell, t_cancel, hold)[0] is not None, STOP_BOUND_S + hold + 1.0, 0.05)
    return stop_time(cell, t_cancel, hold)


def speed_trace(cell, t_cancel):
    """The max joint speed, the fastest joint and how far it has moved since the cancel, every
    ~0.1 s after t_cancel, for a failure message (a speed without travel is MuJoCo's, not the arm's)."""
    out, last, q0 = [], -1.0, None
    for t, q, qd, _ in list(cell.js):
        if t >= t_cancel and t - last >= 0.1:
            last, q0 = t, q if q0 is None else q0
            j = int(np.argmax(np.abs(qd)))
            out.append(f"{t - t_cancel:.2f}s:{abs(qd[j]):.3f}(j{j + 1},{q[j] - q0[j]:+.3f})")
    return " ".join(out)


def wait_moving(cell, timeout=60.0):
    return wait_for(lambda: speed_now(cell) > MOVING_RAD_S, timeout, 0.01)


def scene(cell, family, seed):
    cell.client.reset_scene(seed=seed, families=[family])
    return cell.client.ground_truth().objects[0]


def _sampler_pid(cell):
    from disco_ros.client import node_pid

    return node_pid(cell.log("up"), "grasp_sampler")


def send(cell, instruction, execute, seed=0):
    stages = []
    goal = cell.Act.Goal(instruction=instruction, execute=execute, seed=seed)
    fut = cell.action.send_goal_async(goal, feedback_callback=lambda m: stages.append(m.feedback.stage))
    assert wait_for(lambda: fut.done(), 30, 0.02)
    handle = fut.result()
    assert handle.accepted
    return handle, stages


def result_of(handle, timeout=60):
    rf = handle.get_result_async()
    assert wait_for(lambda: rf.done(), timeout, 0.01), "no result"
    return int(rf.result().status), rf.result().result


def test_cancel_in_the_sample_stage(cell):
    scene(cell, "bottle", 7)
    pid = _sampler_pid(cell)
    assert pid
    os.kill(pid, signal.SIGSTOP)        # frozen: the goal waits in the sample stage
    try:
        handle, stages = send(cell, "lift the bottle", execute=False)
        assert wait_for(lambda: "sample" in stages, 120, 0.02), stages
        time.sleep(0.5)
        t0 = time.monotonic()
        handle.cancel_goal_async()
        status, res = result_of(handle, 30)
        dt = time.monotonic() - t0
    finally:
        os.kill(pid, signal.SIGCONT)
    print(f"cancel in sample: result after {dt:.2f} s: [{res.error_code}] {res.message}")
    assert status == 5 and res.error_code == E(cell).CANCELLED and not res.success, (status, res.message)
    assert "sample" in res.message and dt < 2.0
    # the cell takes the next goal (the sampler's late answer to the abandoned call is dropped)
    r = cell.client.language_grasp("lift the bottle", execute=False, seed=0, timeout=200)
    assert r.error_code != E(cell).BUSY, r.message


@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_cancel_while_the_arm_moves_stops_it(cell):
    scene(cell, "bottle", 11)
    handle, stages = send(cell, "pick up the bottle", execute=True)
    assert wait_for(lambda: "execute" in stages, 200, 0.02), stages
    assert wait_moving(cell), f"the arm never moved: {stages}"
    time.sleep(0.3)
    t0 = time.monotonic()
    q_cancel = cell.js[-1][1]
    handle.cancel_goal_async()
    status, res = result_of(handle, 30)
    t_res = time.monotonic() - t0
    dt, peak = wait_still(cell, t0)
    print(f"action cancel in execute: result after {t_res:.2f} s, arm still after {dt} s "
          f"(peak {peak:.3f} rad/s after the cancel): [{res.error_code}] {res.message}")
    assert status == 5 and res.error_code == E(cell).CANCELLED, (status, res.message)
    assert "execute" in res.message
    assert dt is not None and dt < STOP_BOUND_S, (dt, peak, speed_trace(cell, t0))
    q_end = cell.js[-1][1]
    # stopped near where it was cancelled: braking from the goal's peak speed (0.75-0.85 rad/s) at
    # half the datasheet accelerations travels < 0.05 rad; 0.4 rad leaves room for q_cancel being the
    # last /joint_states this process had taken, which lags on a loaded machine
    travel = float(np.max(np.abs(q_end - q_cancel)))
    print(f"travel after the cancel: {travel:.3f} rad")
    assert travel < 0.4, travel
    time.sleep(1.0)
    assert np.max(np.abs(cell.js[-1][1] - q_end)) < 1e-3    # and holds


@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_disco_stop_during_a_service_goal_stops_the_arm(cell):
    scene(cell, "bottle", 5)
    out = {}
    th = threading.Thread(target=lambda: out.update(r=cell.client.language_grasp("pick up the bottle", execute=True,
                                                                                 seed=0, timeout=300)))
    t_start = time.time()
    th.start()
    assert wait_for(lambda: any(s[1] == "execute" and s[0] > t_start for s in cell.client.status), 200, 0.02)
    assert wait_moving(cell), "the arm never moved"
    time.sleep(0.3)
    t0 = time.monotonic()
    stop = cell.client.rt.call_service(cell.stop_cli, cell.Trigger.Request(), timeout_sec=20)
    t_ans = time.monotonic() - t0
    th.join(30)
    dt, peak = wait_still(cell, t0)
    r = out["r"]
    print(f"/disco/stop in execute: answered after {t_ans:.2f} s ({stop.message}); arm still after {dt} s "
          f"(peak {peak:.3f} rad/s); goal: [{r.error_code}] {r.message}")
    assert stop.success and "execute" in stop.message, stop.message
    assert r.error_code == E(cell).CANCELLED and not r.success, r.message
    assert dt is not None and dt < STOP_BOUND_S, (dt, peak, speed_trace(cell, t0))


def test_disco_stop_with_no_goal_running(cell):
    r = cell.client.rt.call_service(cell.stop_cli, cell.Trigger.Request(), timeout_sec=20)
    assert r.success and "no goal running" in r.message, r.message
