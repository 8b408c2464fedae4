"""The cell split across two "hosts": the grasp sampler in one network namespace, the rest of the
cell (`disco up` without the sampler) in another, joined only by a veth pair, and a language goal
that succeeds across them (docs/deployment.md).

    .venv/bin/python -m pytest test/test_multihost.py -q

- two new network namespaces disco_a_<pid> / disco_b_<pid>, a veth pair with 10.231.N.1/24 (A) and
  10.231.N.2/24 (B), loopback up in each; nothing in the root namespace is touched and no packet
  leaves these namespaces. Needs root (`ip netns add`); skipped where that is not permitted.
- discovery over the link: ROS_STATIC_PEERS (each side names the other's veth address) with
  ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (so multicast is on too). DISCO_MULTIHOST_DISCOVERY=multicast
  runs the same test by multicast alone (no static peers, a 224.0.0.0/4 route on each veth).
- every process of the test uses a Fast DDS profile with UDPv4 only (no shared memory), so what
  reaches the sampler went through the veth; the test also checks the veth byte counters: the
  A side sent at least the requests' object clouds to B while the goal ran.
- the goal: one bottle in the sim scene, "pick up the bottle" planned (execute=False); it must
  succeed with candidates, and the sampler in B must have logged that it served the request.
- network fault (issue #12), same cell (one per module, `sample_timeout` 15 s): a goal with
  execute=True; once /disco/status says 'sample' the client cuts the link (`ip link set VETH down`
  in namespace A). The goal must end with TIMEOUT naming the 'sample' stage within sample_timeout
  (+5 s) of that status, with the arm still (/joint_states within 1e-3 rad). Then the link comes
  back up and the next goal (execute=False) must succeed; it is retried while it ends in
  TIMEOUT / SERVICE_UNAVAILABLE (at most 4 goals, 120 s), and the recovery time is printed.

Run as a script it is a client the tests start inside namespace A and prints one JSON line:
`python test/test_multihost.py client VETH SEED` waits for the cell, resets the scene, sends the
goal (prefix MULTIHOST_RESULT); `python test/test_multihost.py fault VETH SEED MODE SAMPLE_TIMEOUT`
runs the link-cut sequence (prefix MULTIHOST_FAULT).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from _cell_procs import PY, ROOT, allocate_domain_id, wait_for  # noqa: E402

pytestmark = pytest.mark.slow

HAS_MODEL = (ROOT / "models" / "grasp_diffusion").is_dir()
RESULT_TAG = "MULTIHOST_RESULT "
FAULT_TAG = "MULTIHOST_FAULT "
SERVED_TAG = "MULTIHOST_SERVED "
SAMPLE_TIMEOUT = 15.0         # the orchestrator's sample_timeout in this test's cell (s)
TIMEOUT_MARGIN = 5.0          # TIMEOUT must come within sample_timeout + this of the 'sample' status
RECOVERY_GOALS, RECOVERY_BUDGET = 4, 120.0   # goals after the link is back, and seconds for them

# Fast DDS profile for this test: UDPv4 only (socket buffers as in config/fastdds_profile.xml), so
# no process of the test can reach another through shared memory in /dev/shm.
UDP_ONLY_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>multihost_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="multihost_udp_only" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>multihost_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
"""

# The sampler node as `grasp_sampler` runs it, plus one log line per request served (cloud size,
# result), so the test can tell the request reached this process.
SAMPLER_BOOT = (
    "import sys\n"
    "from disco_ros.nodes import grasp_sampler as gs\n"
    "_orig = gs.GraspSamplerNode.on_sample\n"
    "def _on_sample(self, req, res):\n"
    "    out = _orig(self, req, res)\n"
    "    c = req.object_cloud\n"
    f"    print({SERVED_TAG!r} + f'cloud_bytes={{len(c.data)}} points={{c.width * c.height}} '\n"
    "          f'grasps={len(out.grasps.grasps)} error_code={out.error_code}', flush=True)\n"
    "    return out\n"
    "gs.GraspSamplerNode.on_sample = _on_sample\n"
    "sys.exit(gs.main())\n"
)


# ------------------------------------------------------------------------------------ namespaces
def _ip(*args: str, ns: str | None = None) -> subprocess.CompletedProcess:
    cmd = ["ip", *(["-n", ns] if ns else []), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=30)


def _must(r: subprocess.CompletedProcess) -> None:
    assert r.returncode == 0, f"{' '.join(r.args)}: {r.stderr.strip()}"


def _ns_pids(ns: str) -> list[int]:
    r = _ip("netns", "pids", ns)
    return [int(x) for x in r.stdout.split()] if r.returncode == 0 else []


def _tx_rx(ns: str, dev: str) -> tuple[int, int]:
    r = _ip("-s", "-j", "link", "show", "dev", dev, ns=ns)
    _must(r)
    st = json.loads(r.stdout)[0]["stats64"]
    return int(st["tx"]["bytes"]), int(st["rx"]["bytes"])


@pytest.fixture(scope="module")
def netns_pair(request):
    """(ns_a, veth_a, addr_a, ns_b, veth_b, addr_b), deleted again (with anything left in them)."""
    pid = os.getpid()
    ns_a, ns_b = f"disco_a_{pid}", f"disco_b_{pid}"
    veth_a, veth_b = f"dva{pid}"[:15], f"dvb{pid}"[:15]
    net = 10 + pid % 240
    addr_a, addr_b = f"10.231.{net}.1", f"10.231.{net}.2"
    if shutil.which("ip") is None:
        pytest.skip("no `ip` (iproute2) to create network namespaces")
    r = _ip("netns", "add", ns_a)
    if r.returncode != 0:
        if "not permitted" in r.stderr.lower() or "permission denied" in r.stderr.lower():
            pytest.skip(f"cannot create network namespaces here (`ip netns add`: {r.stderr.strip()})")
        raise AssertionError(f"ip netns add {ns_a}: {r.stderr.strip()}")

    def cleanup():
        for ns in (ns_a, ns_b):
            for p in _ns_pids(ns):          # only processes this test started live there
                try:
                    os.kill(p, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        for ns in (ns_a, ns_b):
            if ns in _ip("netns", "list").stdout:
                _ip("netns", "del", ns)      # removes the veth end inside it, and so the pair

    request.addfinalizer(cleanup)
    _must(_ip("netns", "add", ns_b))
    # created in A, one end moved to B: the root namespace never holds either end
    _must(_ip("link", "add", veth_a, "type", "veth", "peer", "name", veth_b, "netns", ns_b, ns=ns_a))
    _must(_ip("addr", "add", f"{addr_a}/24", "dev", veth_a, ns=ns_a))
    _must(_ip("addr", "add", f"{addr_b}/24", "dev", veth_b, ns=ns_b))
    for ns, dev in ((ns_a, veth_a), (ns_b, veth_b)):
        _must(_ip("link", "set", "lo", "up", ns=ns))
        _must(_ip("link", "set", dev, "up", ns=ns))
    return ns_a, veth_a, addr_a, ns_b, veth_b, addr_b


class _Procs:
    """Processes started under `ip netns exec` (each its own session), stopped in reverse order."""

    def __init__(self, tmp: Path, env: dict):
        self.tmp, self.env, self.procs = tmp, env, {}

    def start(self, name: str, ns: str, cmd: list[str], env: dict) -> subprocess.Popen:
        log = open(self.tmp / f"{name}.log", "ab")
        p = subprocess.Popen(["ip", "netns", "exec", ns, *cmd], cwd=ROOT, env=env, stdout=log,
                             stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs[name] = p
        return p

    def log(self, name: str) -> str:
        f = self.tmp / f"{name}.log"
        return f.read_text(errors="replace") if f.exists() else ""

    def stop(self) -> None:
        for p in reversed(list(self.procs.values())):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)   # `disco up` stops its nodes on SIGINT
        for p in self.procs.values():
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)


def _env(tmp: Path, domain: int, peer: str | None) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                        "DISCO_FASTDDS_PROFILE_APPLIED", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY")}
    profile = tmp / "udp_only_profile.xml"
    profile.write_text(UDP_ONLY_PROFILE)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
               DISCO_FASTDDS_PROFILE=str(profile), PYTHONUNBUFFERED="1", OMP_NUM_THREADS="1",
               MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), HF_HUB_OFFLINE="1")
    if peer:
        env["ROS_STATIC_PEERS"] = peer
    return env


# ------------------------------------------------------------------------------------------ cell
class _SplitCell:
    """The module's cell: sampler in B, `disco up` without it in A (one for both tests)."""

    def __init__(self, netns_pair, tmp: Path):
        self.ns_a, self.veth_a, self.addr_a, self.ns_b, self.veth_b, self.addr_b = netns_pair
        self.tmp = tmp
        self.mode = os.environ.get("DISCO_MULTIHOST_DISCOVERY", "static")
        assert self.mode in ("static", "multicast"), self.mode
        self.env_a = self.procs = None

    def start(self) -> None:
        from disco_ros.client import derived_cell

        if self.mode == "multicast":
            for ns, dev in ((self.ns_a, self.veth_a), (self.ns_b, self.veth_b)):
                _must(_ip("route", "add", "224.0.0.0/4", "dev", dev, ns=ns))
        domain = allocate_domain_id()
        static = self.mode == "static"
        self.env_a = _env(self.tmp, domain, self.addr_b if static else None)
        env_b = _env(self.tmp, domain, self.addr_a if static else None)
        self.procs = procs = _Procs(self.tmp, self.env_a)
        # host B ("GPU host"): the sampler alone; started first, its model takes longest to load
        procs.start("sampler_b", self.ns_b, [PY, "-u", "-c", SAMPLER_BOOT, "--ros-args",
                                             "--params-file", str(ROOT / "config" / "grasp_sampler.yaml")], env_b)
        # host A (robot workstation): the rest of the cell
        desc = derived_cell(self.tmp / "cell_a.yaml", parameters={"use_sim_time": True},
                            # frame ages tolerant of this loaded machine (camera frames over UDP only);
                            # a short sample_timeout keeps the link-cut test quick (a round takes ~1-2 s)
                            node_parameters={"orchestrator": {"sample_timeout": SAMPLE_TIMEOUT,
                                                              "capture_max_age": 10.0},
                                             "capture": {"max_age": 10.0}},
                            drop_nodes=["grasp_sampler", "console"], respawn=False)
        procs.start("up_a", self.ns_a, [PY, "-m", "disco_ros", "up", desc, "--no-color"], self.env_a)
        sampler = procs.procs["sampler_b"]
        assert wait_for(lambda: "ready" in procs.log("sampler_b") or sampler.poll() is not None, 150, 0.5) \
            and sampler.poll() is None, procs.log("sampler_b")[-3000:]
        assert "grasp_sampler" not in re.findall(r"^\[(\w+)\s*\]", procs.log("up_a"), re.M)

    def logs(self, client: str) -> str:
        p = self.procs
        return ("\n--- client\n" + p.log(client)[-3000:] + "\n--- up (A)\n" + p.log("up_a")[-4000:] +
                "\n--- sampler (B)\n" + p.log("sampler_b")[-2000:])

    def run_client(self, name: str, args: list[str], tag: str, timeout: float) -> dict:
        """Start this file as a client in namespace A, wait for it, return its JSON line."""
        client = self.procs.start(name, self.ns_a, [PY, "-u", __file__, *args], self.env_a)
        try:
            client.wait(timeout)
        except subprocess.TimeoutExpired:
            client.kill()
            pytest.fail(f"client {name} timed out" + self.logs(name))
        lines = [ln[len(tag):] for ln in self.procs.log(name).splitlines() if ln.startswith(tag)]
        assert lines, f"no result from the client {name}" + self.logs(name)
        return json.loads(lines[-1])

    def served(self) -> list:
        return re.findall(SERVED_TAG + r"cloud_bytes=(\d+) points=(\d+) grasps=(\d+) error_code=(-?\d+)",
                          self.procs.log("sampler_b"))


@pytest.fixture(scope="module")
def split_cell(netns_pair, tmp_path_factory):
    if not HAS_MODEL:
        pytest.skip("models/grasp_diffusion checkpoint not committed yet")
    cell = _SplitCell(netns_pair, tmp_path_factory.mktemp("multihost"))
    try:
        cell.start()
        yield cell
    finally:
        if cell.procs is not None:
            cell.procs.stop()


# ------------------------------------------------------------------------------------------ tests
def test_language_goal_across_two_network_namespaces(split_cell):
    cell = split_cell
    t0 = time.time()
    res = cell.run_client("client_a", ["client", cell.veth_a, "11"], RESULT_TAG, 240)
    assert res["success"], res
    assert res["candidates"] > 0, res
    assert "sample" in res["stages"], res
    # the request reached the sampler in namespace B ...
    served = cell.served()
    assert served, cell.procs.log("sampler_b")[-2000:]
    cloud_bytes = sum(int(s[0]) for s in served)   # every sampling round's cloud crossed A -> B
    print(f"multihost ({cell.mode}): {res}, sampler served {served}  [{time.time() - t0:.0f} s]")
    assert cloud_bytes > 0 and any(int(s[2]) > 0 and int(s[3]) == 0 for s in served), served
    # ... over the veth: A sent at least the object cloud to B, B at least sent the grasps back
    assert res["veth_tx_bytes"] >= cloud_bytes, (res, cloud_bytes)
    assert res["veth_rx_bytes"] > 0, res
    tx_b, rx_b = _tx_rx(cell.ns_b, cell.veth_b)
    assert rx_b >= cloud_bytes, (rx_b, cloud_bytes)


def test_link_cut_mid_goal_times_out_without_motion_then_recovers(split_cell):
    """Issue #12: the veth cut while the goal samples -> TIMEOUT in 'sample' within sample_timeout,
    the arm does not move; the link back up -> the next goal succeeds."""
    cell = split_cell
    t0 = time.time()
    n_served = len(cell.served())
    r = cell.run_client("fault_a", ["fault", cell.veth_a, "11", cell.mode, str(SAMPLE_TIMEOUT)], FAULT_TAG,
                        60 + SAMPLE_TIMEOUT + RECOVERY_BUDGET + 60)
    served_after = cell.served()[n_served:]
    print(f"multihost link cut ({cell.mode}): {json.dumps(r)}\n  sampler served since: {served_after}  "
          f"[{time.time() - t0:.0f} s]")
    assert "error" not in r, r
    f = r["fault_goal"]
    assert r["t_cut"] is not None, f"/disco/status never said 'sample': {r}"
    # TIMEOUT with a code, naming the sample stage, in the first sampling round (the cut came
    # before that round's answer: no 'sample' stage completed)
    assert f["error_code"] == 2 and not f["success"], f          # ErrorCode.TIMEOUT
    assert "stage 'sample'" in f["message"], f
    assert "sample" not in f["stages"] and "execute" not in r["states"], r
    # ... within the stage timeout (counted from the 'sample' status the client saw)
    assert SAMPLE_TIMEOUT - 1.0 <= r["end_after_sample_s"] <= SAMPLE_TIMEOUT + TIMEOUT_MARGIN, r
    assert r["states"][-1] == ["error", 2], r                   # what an operator's status view shows
    # no motion: the arm's joints from /joint_states, from before the goal to 1 s after its end
    assert r["joint_msgs"] >= 5, r
    assert r["max_joint_dev"] <= 1e-3, r
    # link back up: the next goal succeeds, within a bounded number of goals and time
    a = r["recovery"]
    assert a and a[-1]["success"], r
    assert all(x["error_code"] in (2, 4) or x.get("exception") for x in a[:-1]), a   # TIMEOUT / SERVICE_UNAVAILABLE
    assert r["recovery_s"] <= RECOVERY_BUDGET, r
    assert r["max_joint_dev_total"] <= 1e-3, r                  # execute=False: still no motion
    assert any(int(s[2]) > 0 and int(s[3]) == 0 for s in served_after), served_after


# ------------------------------------------------------------------------- client (in namespace A)
def _client_main(veth: str, seed: int) -> int:
    """Wait for the cell (the sampler's service in particular), one bottle, plan the goal."""
    from disco_ros.client import CellClient, describe

    stat = Path("/sys/class/net") / veth / "statistics"

    def counters():
        return int((stat / "tx_bytes").read_text()), int((stat / "rx_bytes").read_text())

    c = CellClient("multihost_client")
    try:
        if not c.wait_ready(200):
            print(RESULT_TAG + json.dumps({"success": False, "message": "cell services not up"}), flush=True)
            return 1
        SG = c.rt.get_interface("disco_msgs/srv/SampleGrasps")
        sg = c.node.create_client(SG, "/grasp_sampler/sample_grasps")
        if not sg.wait_for_service(timeout_sec=120):
            print(RESULT_TAG + json.dumps({"success": False, "message": "sampler service not seen"}), flush=True)
            return 1
        c.reset_scene(seed=seed, families=["bottle"])
        tx0, rx0 = counters()
        t0 = time.time()
        res = c.language_grasp("pick up the bottle", execute=False, seed=0, timeout=180)
        dt = time.time() - t0
        tx1, rx1 = counters()
        print(describe(res), flush=True)
        out = {"success": bool(res.success), "error_code": int(res.error_code), "message": res.message,
               "candidates": len(res.candidates.grasps), "stages": [s.stage for s in res.stage_times],
               "seconds": round(dt, 2), "veth_tx_bytes": tx1 - tx0, "veth_rx_bytes": rx1 - rx0,
               "nodes": sorted(c.node.get_node_names())}
        print(RESULT_TAG + json.dumps(out), flush=True)
        return 0
    finally:
        c.close()


def _fault_main(veth: str, seed: int, mode: str, sample_timeout: float) -> int:
    """Issue #12 in namespace A: a goal with execute=True, the veth cut (this namespace's end) as
    soon as /disco/status says 'sample', the goal's end and the arm's joints watched; then the
    link back up and goals (execute=False) until one succeeds. Prints one JSON line (FAULT_TAG)."""
    import numpy as np

    from disco_ros.client import CellClient, describe

    def link(state: str) -> None:
        r = subprocess.run(["ip", "link", "set", "dev", veth, state], capture_output=True, text=True, timeout=10)
        assert r.returncode == 0, r.stderr
        if state == "up" and mode == "multicast":   # link down removed the veth's routes, this one too
            subprocess.run(["ip", "route", "replace", "224.0.0.0/4", "dev", veth], capture_output=True, timeout=10)

    out: dict = {"t_cut": None}
    c = CellClient("multihost_fault_client")
    E = c.E
    try:
        if not c.wait_ready(200) or not c.node.create_client(
                c.rt.get_interface("disco_msgs/srv/SampleGrasps"),
                "/grasp_sampler/sample_grasps").wait_for_service(timeout_sec=120):
            out["error"] = "cell or sampler service not up"
            return 1
        if [o.family for o in c.ground_truth().objects] != ["bottle"]:   # run alone: set the scene
            c.reset_scene(seed=seed, families=["bottle"])
        q0 = wait_for(lambda: c.arm_q(fresh=1.0), 30, 0.05)
        if q0 is None:
            out["error"] = "no /joint_states"
            return 1
        dev = {"goal": 0.0, "total": 0.0, "msgs": 0}
        seen = [c.joints]

        def watch(during_goal: bool) -> None:
            j = c.joints
            if j is not seen[0] and j is not None:
                seen[0] = j
                q = c.arm_q(fresh=5.0)
                d = float(np.max(np.abs(q - q0)))
                dev["total"] = max(dev["total"], d)
                if during_goal:
                    dev["goal"] = max(dev["goal"], d)
                    dev["msgs"] += 1

        n0 = len(c.status)
        t_send = time.time()
        fut = c.lg.call_async(c.LG.Request(instruction="pick up the bottle", execute=True, seed=0))
        t_sample = None
        while not fut.done() and time.time() - t_send < 60 + 2 * sample_timeout:
            if t_sample is None:
                hit = [s for s in c.status[n0:] if s[1] == "sample"]
                if hit:
                    link("down")
                    out["t_cut"] = time.time() - t_send
                    t_sample = hit[0][0]
            watch(True)
            time.sleep(0.01)
        t_end = time.time()
        if not fut.done():
            out["error"] = "the goal did not end"
            return 1
        while time.time() - t_end < 1.0:      # a motion the goal had started would show here
            watch(True)
            time.sleep(0.01)
        res = fut.result()
        print(describe(res), flush=True)
        out["fault_goal"] = {"success": bool(res.success), "error_code": int(res.error_code), "message": res.message,
                             "stages": [s.stage for s in res.stage_times]}
        out["goal_s"] = round(t_end - t_send, 2)
        out["end_after_sample_s"] = round(t_end - t_sample, 2) if t_sample else None
        out["cut_after_sample_s"] = round(out["t_cut"] - (t_sample - t_send), 3) if t_sample else None
        out["states"] = [[s[1], int(s[2])] for s in c.status[n0:]]
        out["max_joint_dev"], out["joint_msgs"] = dev["goal"], dev["msgs"]

        link("up")
        t_up = time.time()
        out["recovery"] = attempts = []
        while len(attempts) < RECOVERY_GOALS and time.time() - t_up < RECOVERY_BUDGET:
            t1 = time.time()
            try:
                r = c.language_grasp("pick up the bottle", execute=False, seed=0,
                                     timeout=max(5.0, RECOVERY_BUDGET - (t1 - t_up)))
            except c.rt.RuntimeCallError as e:
                attempts.append({"success": False, "error_code": -1, "exception": repr(e)[:200],
                                 "at_s": round(t1 - t_up, 2), "seconds": round(time.time() - t1, 2)})
                continue
            attempts.append({"success": bool(r.success), "error_code": int(r.error_code), "message": r.message[:200],
                             "at_s": round(t1 - t_up, 2), "seconds": round(time.time() - t1, 2),
                             "stages": [[s.stage, round(s.seconds, 2)] for s in r.stage_times]})
            if r.success or r.error_code not in (E.TIMEOUT, E.SERVICE_UNAVAILABLE):
                break
        out["recovery_s"] = round(time.time() - t_up, 2)
        watch(False)
        out["max_joint_dev_total"] = dev["total"]
        return 0
    except Exception as e:  # noqa: BLE001 - reported in the JSON line
        out["error"] = repr(e)
        return 1
    finally:
        try:
            link("up")                         # never leave the cell cut off
        except Exception:  # noqa: BLE001
            pass
        print(FAULT_TAG + json.dumps(out), flush=True)
        c.close()


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "client":
        sys.exit(_client_main(sys.argv[2], int(sys.argv[3])))
    if len(sys.argv) >= 6 and sys.argv[1] == "fault":
        sys.exit(_fault_main(sys.argv[2], int(sys.argv[3]), sys.argv[4], float(sys.argv[5])))
    print(__doc__)
    sys.exit(2)
