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

Run as a script (`python test/test_multihost.py client VETH SEED`) it is the client the test
starts inside namespace A: it waits for the cell, resets the scene, sends the goal and prints one
JSON line (prefix MULTIHOST_RESULT).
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
SERVED_TAG = "MULTIHOST_SERVED "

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


@pytest.fixture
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


# ------------------------------------------------------------------------------------------ test
@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_language_goal_across_two_network_namespaces(netns_pair, tmp_path):
    from disco_ros.cli._cell import derived_cell

    ns_a, veth_a, addr_a, ns_b, veth_b, addr_b = netns_pair
    mode = os.environ.get("DISCO_MULTIHOST_DISCOVERY", "static")
    assert mode in ("static", "multicast"), mode
    if mode == "multicast":
        for ns, dev in ((ns_a, veth_a), (ns_b, veth_b)):
            _must(_ip("route", "add", "224.0.0.0/4", "dev", dev, ns=ns))
    domain = allocate_domain_id()
    env_a = _env(tmp_path, domain, addr_b if mode == "static" else None)
    env_b = _env(tmp_path, domain, addr_a if mode == "static" else None)
    procs = _Procs(tmp_path, env_a)
    t0 = time.time()
    try:
        # host B ("GPU host"): the sampler alone; started first, its model takes longest to load
        procs.start("sampler_b", ns_b, [PY, "-u", "-c", SAMPLER_BOOT, "--ros-args",
                                        "--params-file", str(ROOT / "config" / "grasp_sampler.yaml")],
                    env_b)
        # host A (robot workstation): the rest of the cell
        desc = derived_cell(tmp_path / "cell_a.yaml", parameters={"use_sim_time": True},
                            # frame ages tolerant of this loaded machine (camera frames over UDP only)
                            node_parameters={"orchestrator": {"sample_timeout": 60.0, "capture_max_age": 10.0},
                                             "capture": {"max_age": 10.0}},
                            drop_nodes=["grasp_sampler"], respawn=False)
        procs.start("up_a", ns_a, [PY, "-m", "disco_ros", "up", desc, "--no-color"], env_a)
        assert wait_for(lambda: "ready" in procs.log("sampler_b") or procs.procs["sampler_b"].poll() is not None,
                        150, 0.5) and procs.procs["sampler_b"].poll() is None, procs.log("sampler_b")[-3000:]
        assert "grasp_sampler" not in re.findall(r"^\[(\w+)\s*\]", procs.log("up_a"), re.M)

        client = procs.start("client_a", ns_a, [PY, "-u", __file__, "client", veth_a, "11"], env_a)
        try:
            client.wait(240)
        except subprocess.TimeoutExpired:
            client.kill()
            pytest.fail("client timed out\n--- client\n" + procs.log("client_a")[-3000:] +
                        "\n--- up (A)\n" + procs.log("up_a")[-4000:] + "\n--- sampler (B)\n" + procs.log("sampler_b")[-2000:])
        out = procs.log("client_a")
        lines = [ln[len(RESULT_TAG):] for ln in out.splitlines() if ln.startswith(RESULT_TAG)]
        assert lines, ("no result from the client\n--- client\n" + out[-3000:] + "\n--- up (A)\n" +
                       procs.log("up_a")[-4000:] + "\n--- sampler (B)\n" + procs.log("sampler_b")[-2000:])
        res = json.loads(lines[-1])
        assert res["success"], res
        assert res["candidates"] > 0, res
        assert "sample" in res["stages"], res
        # the request reached the sampler in namespace B ...
        served = re.findall(SERVED_TAG + r"cloud_bytes=(\d+) points=(\d+) grasps=(\d+) error_code=(-?\d+)",
                            procs.log("sampler_b"))
        assert served, procs.log("sampler_b")[-2000:]
        cloud_bytes = sum(int(s[0]) for s in served)   # every sampling round's cloud crossed A -> B
        print(f"multihost ({mode}): {res}, sampler served {served}  [{time.time() - t0:.0f} s]")
        assert cloud_bytes > 0 and any(int(s[2]) > 0 and int(s[3]) == 0 for s in served), served
        # ... over the veth: A sent at least the object cloud to B, B at least sent the grasps back
        assert res["veth_tx_bytes"] >= cloud_bytes, (res, cloud_bytes)
        assert res["veth_rx_bytes"] > 0, res
        tx_b, rx_b = _tx_rx(ns_b, veth_b)
        assert rx_b >= cloud_bytes, (rx_b, cloud_bytes)
    finally:
        procs.stop()


# ------------------------------------------------------------------------- client (in namespace A)
def _client_main(veth: str, seed: int) -> int:
    """Wait for the cell (the sampler's service in particular), one bottle, plan the goal."""
    from disco_ros.cli._cell import CellClient, describe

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


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "client":
        sys.exit(_client_main(sys.argv[2], int(sys.argv[3])))
    print(__doc__)
    sys.exit(2)
