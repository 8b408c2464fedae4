"""The whole simulated cell, every node its own rclpy process on a private ROS domain (Fast DDS), started by
`disco up` from the sim cell description: language goals end to end.

- "pick up the bottle" lifts the bottle >= 5 cm (simulator ground truth);
- "grasp the mug by the handle" ends with the fingers on the handle (the executed grasp is nearest
  the handle of all the mug's parts) and the mug held;
- "grasp the banana" (no banana) -> NO_SUCH_OBJECT and no motion;
- an object beyond the arm's reach -> an execution-stage error and no motion;
- the sampler killed mid-goal -> TIMEOUT naming the stage, a second goal meanwhile -> BUSY, and the
  cell answers again once `disco up` has respawned the sampler;
- the action interface streams per-stage feedback; /disco/markers carries the chosen grasp.
"""
import os
import signal
import sys
import time

import numpy as np
import pytest
import rclpy.action

sys.path.insert(0, os.path.dirname(__file__))
from _cell_procs import PY, start_sim_cell, stop_sim_cell, wait_for  # noqa: E402

pytestmark = pytest.mark.slow

HAS_MODEL = os.path.isdir(os.path.join(os.path.dirname(__file__), "..", "models", "grasp_diffusion"))


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    c = start_sim_cell(tmp_path_factory.mktemp("cell"), "test_cell_e2e", {"sample_timeout": 25.0})
    yield c
    stop_sim_cell(c)


def E(cell):
    return cell.client.E


def scene(cell, family, seed, **spec):
    cell.client.reset_scene(seed=seed, families=[family], spec=spec or None)
    gt = cell.client.ground_truth()
    obj = gt.objects[0]
    return obj


def still(cell, q0, tol=1e-3):
    q1 = wait_for(lambda: cell.client.arm_q(), 10)
    return q0 is not None and q1 is not None and float(np.max(np.abs(q1 - q0))) < tol


def part_centroid(obj, name):
    return np.array([[p.x, p.y, p.z] for n, p in zip(obj.part_names, obj.part_centroids) if n == name][0])


@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_pick_up_the_bottle_lifts_it(cell):
    obj = scene(cell, "bottle", 11)
    z0 = obj.pose.position.z
    res = cell.client.language_grasp("pick up the bottle", execute=True, seed=0)
    from disco_ros.client import describe

    print(describe(res))
    assert res.success, res.message
    assert res.target.label in ("bottle", "")
    after = cell.client.ground_truth().objects[0]
    assert after.pose.position.z - z0 >= 0.05, (z0, after.pose.position.z)
    assert list(dict.fromkeys(s.stage for s in res.stage_times)) == ["capture", "reason", "sample", "select", "execute"]


@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_grasp_the_mug_by_the_handle(cell):
    obj = scene(cell, "mug", 5)
    parts = {n: np.array([p.x, p.y, p.z]) for n, p in zip(obj.part_names, obj.part_centroids)}
    res = cell.client.language_grasp("grasp the mug by the handle", execute=True, seed=0)
    from disco_ros.client import describe

    print(describe(res))
    assert res.success, res.message
    assert res.keyframes and res.keyframes[0].part == "handle"
    p = res.chosen.pose.pose.position
    tcp = np.array([p.x, p.y, p.z])
    d = {n: float(np.linalg.norm(tcp - c)) for n, c in parts.items()}
    assert min(d, key=d.get) == "handle", d
    assert d["handle"] < 0.04, d


def test_no_banana_is_a_clear_error_and_no_motion(cell):
    obj = scene(cell, "mug", 2)
    q0 = wait_for(lambda: cell.client.arm_q(), 20)
    res = cell.client.language_grasp("grasp the banana", execute=True, seed=0)
    assert not res.success and res.error_code == E(cell).NO_SUCH_OBJECT, res.message
    assert "banana" in res.message
    assert not res.candidates.grasps and res.chosen.width == 0.0
    time.sleep(1.0)
    assert still(cell, q0)
    after = cell.client.ground_truth().objects[0]
    assert abs(after.pose.position.x - obj.pose.position.x) < 1e-3


@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_unreachable_object_is_an_error_and_no_motion(cell):
    # a fork lying at the far corner of the table, ~0.85 m from the base axis: beyond the reach of
    # the (top-down) grasps a flat object allows
    obj = scene(cell, "fork", 3, region=[0.78, 0.82, 0.25, 0.32])
    print("fork at", obj.pose.position)
    q0 = wait_for(lambda: cell.client.arm_q(), 20)
    res = cell.client.language_grasp("pick up the fork", execute=True, seed=0)
    print(res.error_code, res.message)
    assert not res.success, res.message
    assert res.error_code in (E(cell).UNREACHABLE, E(cell).IN_COLLISION, E(cell).NO_VALID_GRASP), res.message
    assert res.keyframes, "the fork must be found: the failure has to come from reachability"
    time.sleep(1.0)
    assert still(cell, q0)


def _sampler_pid(cell):
    from disco_ros.client import node_pid

    return node_pid(cell.log("up"), "grasp_sampler")


def test_action_feedback_per_stage_and_markers(cell):
    rt = cell.client.rt
    Act = rt.get_interface("disco_msgs/action/LanguageGrasp")
    client = rclpy.action.ActionClient(cell.client.node, Act, "/disco/language_grasp")
    scene(cell, "mug", 9)
    stages = []
    goal = Act.Goal(instruction="grasp the mug rim", execute=False, seed=0)
    n0 = len(cell.client.markers)
    status, result = rt.run_action(client, goal, feedback_callback=lambda m: stages.append(m.feedback.stage),
                                   timeout_sec=300)

    def seen():
        return [s for i, s in enumerate(stages) if i == 0 or stages[i - 1] != s]

    assert seen()[:3] == ["capture", "reason", "sample"], stages
    assert wait_for(lambda: len(cell.client.markers) > n0, 10)
    if HAS_MODEL:
        assert status == 4 and result.success, result.message
        # feedback is a topic and the result a service: the last feedback may arrive after the result
        assert wait_for(lambda: "select" in seen(), 10), stages
        # the result and the last MarkerArray travel on different entities: wait for the final one
        final = lambda: {m.ns for m in cell.client.markers[-1].markers} >= {"keyframes", "candidates", "chosen"}  # noqa: E731
        assert wait_for(final, 10), {m.ns for m in cell.client.markers[-1].markers}
    else:
        assert status == 6 and result.error_code == E(cell).MODEL_FAILURE
        assert "keyframes" in {m.ns for m in cell.client.markers[-1].markers}


def test_ros2_param_style_access_to_the_cell_nodes(cell):
    """The cell's parameters come from config/*.yaml and are reachable like `ros2 param`: the
    sampler's gamma can be changed for the next request; the executor's limits are read-only."""
    import subprocess

    def disco(*args):
        return subprocess.run([PY, "-m", "disco_ros", "param", *args], env=cell.env, capture_output=True,
                              text=True, timeout=60)

    r = disco("get", "/grasp_sampler", "gamma_position")
    assert (r.returncode, r.stdout.strip()) == (0, "Double value is: 0.1"), r.stdout + r.stderr
    r = disco("set", "/executor", "velocity_scale", "0.9")
    assert r.returncode == 1 and "read-only" in r.stderr, r.stdout + r.stderr
    r = disco("set", "/grasp_sampler", "gamma_position", "0.2")
    assert r.returncode == 0, r.stderr
    assert disco("get", "/grasp_sampler", "gamma_position").stdout.strip() == "Double value is: 0.2"
    assert disco("set", "/grasp_sampler", "gamma_position", "0.1").returncode == 0


@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_a_foreign_rclpy_peer_drives_the_cell(cell):
    """A plain rclpy script that imports only ROS packages and the generated disco_msgs
    (test/fixtures/foreign_peer.py) sees the camera, sets a sampler parameter through rclpy's
    parameter client and gets the bottle lifted through /disco/language_grasp."""
    import json
    import subprocess

    obj = scene(cell, "bottle", 5)
    z0 = obj.pose.position.z
    script = os.path.join(os.path.dirname(__file__), "fixtures", "foreign_peer.py")
    # run it from /tmp with PYTHONPATH cleared: nothing of this repository is importable by path
    env = {k: v for k, v in cell.env.items() if k != "PYTHONPATH"}
    r = subprocess.run([PY, script, "pick up the bottle", "0.15"], env=env, cwd="/tmp",
                       capture_output=True, text=True, timeout=420)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert r.returncode == 0 and line, r.stdout[-2000:] + r.stderr[-3000:]
    out = json.loads(line[0][len("RESULT "):])
    assert out["imported_ours"] == [], out
    assert out["image"] == [640, 480, "rgb8"], out
    assert out["set_ok"] == [True] and out["gamma_read_back"] == pytest.approx(0.15), out
    assert out["success"], out["message"]
    assert max(out["object_z"]) - z0 >= 0.05, (z0, out["object_z"])


def test_soak_reports_success_latency_and_rss_of_every_node(cell, tmp_path):
    """`disco soak` on the running cell: two goals on random scenes, every node's RSS sampled."""
    import json
    import subprocess

    r = subprocess.run([PY, "-m", "disco_ros", "soak", "--use-running", "--goals", "2", "--rss-every", "1",
                        "--warmup", "0", "--max-rss-growth-mb", "500", "--out", str(tmp_path), "--json"],
                       env=cell.env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    rep = json.loads((tmp_path / "soak.json").read_text())
    assert rep["goals"] == 2 and 0.0 <= rep["success_rate"] <= 1.0
    assert len(rep["rss_samples"]) == 3
    assert set(rep["rss_samples"][-1]["rss"]) == {"sim_bridge", "capture", "keyframe_reasoner", "grasp_sampler",
                                                  "executor", "orchestrator", "console"}
    assert all(v > 10 for v in rep["rss_samples"][-1]["rss"].values())   # MB: real processes, not zeros
    assert rep["latency_first_decile_s"] > 0 and (tmp_path / "soak.png").stat().st_size > 1000


# Last in the module: after a kill -9, Fast DDS 2.14 can leave a *new* participant unable to open a peer's
# shared-memory port (eProsima/Fast-DDS#5053, docs/cell.md). disco up restarts its own nodes when that
# happens, but the CLI processes the tests above start (disco soak, the foreign peer) would be cut off:
# one CI run's soak never reached /sim_bridge/reset_scene after this kill.
def test_sampler_killed_mid_goal_ends_it_busy_meanwhile_and_recovers(cell):
    import threading

    scene(cell, "bottle", 7)
    pid = _sampler_pid(cell)
    assert pid
    os.kill(pid, signal.SIGSTOP)          # frozen: the goal will wait in the sample stage
    out = {}
    th = threading.Thread(target=lambda: out.update(r=cell.client.language_grasp("lift the bottle", execute=False, seed=0)))
    t0 = time.time()
    th.start()
    assert wait_for(lambda: any(s[1] == "sample" and s[0] > t0 for s in cell.client.status), 120)
    busy = cell.client.language_grasp("lift the bottle", execute=False, seed=1, timeout=30)
    assert busy.error_code == E(cell).BUSY and not busy.success
    os.kill(pid, signal.SIGKILL)          # killed mid-goal
    th.join(120)
    r = out["r"]
    # the sampler's process is gone: the goal ends ~1 s later, not after sample_timeout (issue #25)
    assert r.error_code == E(cell).SERVICE_UNAVAILABLE and "stage 'sample'" in r.message and "went away" in r.message, \
        r.message
    # disco up respawns the sampler; the cell answers again
    assert wait_for(lambda: (_sampler_pid(cell) or pid) != pid, 60)
    ok = wait_for(lambda: (lambda x: x if x.error_code != E(cell).SERVICE_UNAVAILABLE and
                           x.error_code != E(cell).TIMEOUT else None)(
        cell.client.language_grasp("lift the bottle", execute=False, seed=0, timeout=200)), 240, 2.0)
    assert ok, "no answer after respawn"
    if HAS_MODEL:
        assert ok.success, ok.message
    else:
        assert ok.error_code == E(cell).MODEL_FAILURE     # the sampler answered again
