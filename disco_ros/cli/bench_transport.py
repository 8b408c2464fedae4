"""`disco bench transport`: latency of the node transport between two processes.

Starts a private Zenoh router on a free port (so nobody else's nodes interfere) and a peer
process, then measures from this process:

- a 1 MiB ``sensor_msgs/msg/PointCloud2`` (65536 points x 16 bytes) sent to the peer, which
  publishes it back: one-way latency = round trip / 2, each way including serialisation,
  transport and deserialisation (target: median < 5 ms);
- a small service call (``std_srvs/srv/Trigger``) answered by the peer: round trip
  (target: median < 2 ms).

Prints median and p90 (``--json``: the same figures as JSON). With ``--use-running-router`` the
bench uses the router the environment points at instead (ZENOH_CONFIG_OVERRIDE / default).
"""
from __future__ import annotations

HELP = "median/p90 latency of a 1 MB PointCloud2 between two processes and of a service call"

PING = "/_disco_bench/ping"
PONG = "/_disco_bench/pong"
ECHO = "/_disco_bench/echo"
CLOUD_TARGET_MS = 5.0
SERVICE_TARGET_MS = 2.0


def add_arguments(p) -> None:
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    p.add_argument("--count", type=int, default=200, help="point clouds to time (default 200)")
    p.add_argument("--calls", type=int, default=500, help="service calls to time (default 500)")
    p.add_argument("--warmup", type=int, default=20, help="untimed rounds first (default 20)")
    p.add_argument("--points", type=int, default=65536,
                   help="points per cloud, 16 bytes each (default 65536 = 1 MiB)")
    p.add_argument("--use-running-router", action="store_true",
                   help="don't start a private router; use the one the environment points at")
    p.add_argument("--png", default=None, metavar="PATH",
                   help="also write a latency histogram (both measurements) to this PNG")


# ------------------------------------------------------------------------------------------------
# the peer process


def peer_main() -> int:
    """Echoes every ping cloud on the pong topic and answers Trigger calls; exits with its parent."""
    import os
    import sys

    from disco_ros import runtime as rt

    parent = os.getppid()
    rt.init(args=sys.argv)
    node = rt.Node("_disco_bench_peer")
    PointCloud2 = rt.get_interface("sensor_msgs/msg/PointCloud2")
    Trigger = rt.get_interface("std_srvs/srv/Trigger")
    qos = rt.QoSProfile(depth=10, reliability=rt.ReliabilityPolicy.RELIABLE)
    pong = node.create_publisher(PointCloud2, PONG, qos)
    node.create_subscription(PointCloud2, PING, pong.publish, qos)

    def on_echo(_req, res):
        res.success = True
        res.message = "pong"
        return res

    node.create_service(Trigger, ECHO, on_echo)

    def watchdog():
        if os.getppid() != parent:
            rt.try_shutdown() if hasattr(rt, "try_shutdown") else rt.shutdown()

    node.create_timer(0.5, watchdog)
    print("READY", flush=True)
    try:
        rt.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rt.try_shutdown()
    return 0


# ------------------------------------------------------------------------------------------------
# measuring


def percentiles(samples_s: list[float]) -> dict:
    import numpy as np

    a = np.asarray(samples_s) * 1e3
    return {"samples": int(a.size), "median_ms": float(np.median(a)),
            "p90_ms": float(np.percentile(a, 90)), "min_ms": float(a.min()), "max_ms": float(a.max())}


def _start_router(port: int):
    """`disco router --listen` when the runtime provides it, else an equivalent zenoh router."""
    import importlib.util
    import subprocess
    import sys

    endpoint = f"tcp/127.0.0.1:{port}"
    if importlib.util.find_spec("disco_ros.cli.router") is not None:
        cmd = [sys.executable, "-m", "disco_ros", "router", "--listen", endpoint]
    else:
        cmd = [sys.executable, "-c",
               "import sys, time, zenoh\n"
               "c = zenoh.Config()\n"
               "c.insert_json5('mode', '\"router\"')\n"
               "c.insert_json5('listen/endpoints', '[\"%s\"]' % sys.argv[1])\n"
               "c.insert_json5('scouting/multicast/enabled', 'false')\n"
               "s = zenoh.open(c)\n"
               "while True: time.sleep(1)\n", endpoint]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)


def _wait_port(port: int, proc, timeout: float) -> None:
    import socket
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"router exited: {proc.stderr.read().decode(errors='replace')}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            time.sleep(0.05)
    raise RuntimeError(f"router did not listen on port {port} within {timeout:g} s")


def _stop(proc, timeout: float = 3.0) -> None:
    import signal
    import subprocess

    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def run_bench(count: int, calls: int, warmup: int, points: int, private_router: bool,
              progress: bool = True) -> dict:
    import os
    import socket
    import subprocess
    import sys
    import threading
    import time

    import numpy as np

    router = peer = None
    endpoint = None
    saved_override = os.environ.get("ZENOH_CONFIG_OVERRIDE")
    try:
        if private_router:
            with socket.socket() as s:
                s.bind(("127.0.0.1", 0))
                port = s.getsockname()[1]
            router = _start_router(port)
            _wait_port(port, router, 20.0)
            endpoint = f"tcp/127.0.0.1:{port}"
            os.environ["ZENOH_CONFIG_OVERRIDE"] = (f'connect/endpoints=["{endpoint}"];'
                                                   f'listen/endpoints=["tcp/127.0.0.1:0"]')
        peer = subprocess.Popen(
            [sys.executable, "-c", "import sys; from disco_ros.cli.bench_transport import peer_main; "
                                   "sys.exit(peer_main())"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=dict(os.environ),
            start_new_session=True)
        peer_lines: list[str] = []
        ready = threading.Event()

        def pump():  # keep the peer's pipe drained; note READY and anything else it says
            for raw in iter(peer.stdout.readline, b""):
                line = raw.decode(errors="replace").rstrip()
                if line == "READY":
                    ready.set()
                else:
                    peer_lines.append(line)

        threading.Thread(target=pump, daemon=True).start()
        deadline = time.monotonic() + 60.0
        while not ready.wait(0.1):
            if peer.poll() is not None or time.monotonic() > deadline:
                time.sleep(0.2)
                raise RuntimeError("bench peer did not start:\n" + "\n".join(peer_lines[-30:]))

        from disco_ros import runtime as rt

        rt.init(args=[])
        node = rt.Node(f"_disco_bench_{os.getpid()}")
        PointCloud2 = rt.get_interface("sensor_msgs/msg/PointCloud2")
        PointField = rt.get_interface("sensor_msgs/msg/PointField")
        Trigger = rt.get_interface("std_srvs/srv/Trigger")
        qos = rt.QoSProfile(depth=10, reliability=rt.ReliabilityPolicy.RELIABLE)
        got: dict[str, float] = {}
        cv = threading.Condition()

        def on_pong(msg):
            t = time.perf_counter()
            with cv:
                got[msg.header.frame_id] = t
                cv.notify_all()

        ping = node.create_publisher(PointCloud2, PING, qos)
        node.create_subscription(PointCloud2, PONG, on_pong, qos)
        client = node.create_client(Trigger, ECHO)
        spinner = threading.Thread(target=rt.spin, args=(node,), daemon=True)
        spinner.start()

        deadline = time.monotonic() + 20.0
        while not (ping.get_subscription_count() > 0 and node.count_publishers(PONG) > 0):
            if time.monotonic() > deadline:
                raise RuntimeError("the bench peer's subscription/publisher never appeared in the graph")
            time.sleep(0.02)
        if not client.wait_for_service(timeout_sec=20.0):
            raise RuntimeError(f"service {ECHO} never became available")

        rng = np.random.default_rng(0)
        data = rng.standard_normal((points, 4)).astype(np.float32).view(np.uint8).reshape(-1)
        fields = [PointField(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyzr")]
        cloud = PointCloud2(height=1, width=points, fields=fields, point_step=16,
                            row_step=16 * points, data=data, is_dense=True)
        cloud.header.frame_id = "panda_link0"

        try:
            from tqdm import tqdm
        except ImportError:  # pragma: no cover
            tqdm = None
        bar = (lambda it, desc: tqdm(it, desc=desc, leave=False, file=sys.stderr)) \
            if (progress and tqdm is not None) else (lambda it, desc: it)

        # Prime the route: the graph can show the peer's subscription a moment before samples
        # reach it (a message published right then is lost); wait for one echo first.
        primed = False
        for k in range(40):
            key = f"prime-{k}"
            cloud.header.frame_id = key
            ping.publish(cloud)
            with cv:
                primed = cv.wait_for(lambda: key in got, timeout=0.5)
                got.clear()
            if primed:
                break
        if not primed:
            raise RuntimeError("the bench peer never echoed a cloud (20 s)")

        rtts, lost, lost_at = [], 0, []
        for i in bar(range(warmup + count), "PointCloud2 ping-pong"):
            key = f"bench-{i}"
            cloud.header.frame_id = key
            t0 = time.perf_counter()
            ping.publish(cloud)
            with cv:
                ok = cv.wait_for(lambda: key in got, timeout=5.0)
                t1 = got.pop(key, None)
            if not ok or t1 is None:
                lost += 1
                lost_at.append(i)
                continue
            if i >= warmup:
                rtts.append(t1 - t0)

        calls_s, failed = [], 0
        req = Trigger.Request()
        for j in bar(range(warmup + calls), "service calls"):
            t0 = time.perf_counter()
            try:
                res = rt.call_service(client, req, timeout_sec=5.0)
            except rt.RuntimeCallError:
                failed += 1
                continue
            t1 = time.perf_counter()
            if not res.success:
                failed += 1
            elif j >= warmup:
                calls_s.append(t1 - t0)

        node.destroy_node()
        rt.try_shutdown()
        if peer_lines and progress:
            print("bench peer said:\n  " + "\n  ".join(peer_lines[-10:]), file=sys.stderr)
        if not rtts or not calls_s:
            raise RuntimeError(f"no samples: {lost} clouds lost, {failed} calls failed")
        one_way = percentiles([r / 2 for r in rtts])
        rtt = percentiles(rtts)
        svc = percentiles(calls_s)
        return {
            "_samples_ms": {"pointcloud2_one_way": [r / 2 * 1e3 for r in rtts],
                            "service_call": [c * 1e3 for c in calls_s]},
            "backend": rt.BACKEND,
            "cpus": os.cpu_count(),
            "load_avg_1min": round(os.getloadavg()[0], 2),  # figures swing with other load
            "router": endpoint or "from environment",
            "pointcloud2": {"bytes": int(data.nbytes), "points": points, **one_way,
                            "round_trip_median_ms": rtt["median_ms"], "round_trip_p90_ms": rtt["p90_ms"],
                            "lost": lost, "lost_rounds": lost_at[:20],
                            "target_median_ms": CLOUD_TARGET_MS,
                            "meets_target": one_way["median_ms"] < CLOUD_TARGET_MS},
            "service_call": {"type": "std_srvs/srv/Trigger", **svc, "failed": failed,
                             "target_median_ms": SERVICE_TARGET_MS,
                             "meets_target": svc["median_ms"] < SERVICE_TARGET_MS},
        }
    finally:
        _stop(peer)
        _stop(router)
        if private_router:  # leave the caller's environment as it was
            if saved_override is None:
                os.environ.pop("ZENOH_CONFIG_OVERRIDE", None)
            else:
                os.environ["ZENOH_CONFIG_OVERRIDE"] = saved_override


def format_report(r: dict) -> str:
    c, s = r["pointcloud2"], r["service_call"]
    ok = lambda b: "OK" if b else "MISSED"  # noqa: E731
    return "\n".join([
        f"disco bench transport - backend {r['backend']}, two processes, router {r['router']} "
        f"({r['cpus']} CPUs, load average {r['load_avg_1min']:g})",
        f"  PointCloud2 {c['bytes'] / 1e6:.2f} MB one-way (round trip / 2), {c['samples']} samples: "
        f"median {c['median_ms']:.2f} ms, p90 {c['p90_ms']:.2f} ms "
        f"[target median < {c['target_median_ms']:g} ms: {ok(c['meets_target'])}]",
        f"      round trip median {c['round_trip_median_ms']:.2f} ms, p90 {c['round_trip_p90_ms']:.2f} ms;"
        f" lost {c['lost']}",
        f"  service call ({s['type']}) round trip, {s['samples']} samples: "
        f"median {s['median_ms']:.2f} ms, p90 {s['p90_ms']:.2f} ms "
        f"[target median < {s['target_median_ms']:g} ms: {ok(s['meets_target'])}]; failed {s['failed']}",
    ])


def write_png(r: dict, path: str) -> None:
    """Histograms of the two latency distributions with median, p90 and target lines."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, key, name, title in (
            (axes[0], "pointcloud2_one_way", "pointcloud2",
             f"PointCloud2 {r['pointcloud2']['bytes'] / 1e6:.2f} MB one-way"),
            (axes[1], "service_call", "service_call", "service call round trip")):
        d = r[name]
        ax.hist(r["_samples_ms"][key], bins=40, color="#4c72b0")
        for x, style, label in ((d["median_ms"], "-", "median"), (d["p90_ms"], "--", "p90"),
                                (d["target_median_ms"], ":", "target (median)")):
            ax.axvline(x, color="k" if label != "target (median)" else "r", ls=style,
                       label=f"{label} {x:.2f} ms")
        ax.set_title(title)
        ax.set_xlabel("ms")
        ax.legend(fontsize=8)
    fig.suptitle(f"disco bench transport ({r['backend']}, {r['cpus']} CPUs, load {r['load_avg_1min']:g})")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(args) -> int:
    import json
    import sys

    try:
        r = run_bench(args.count, args.calls, args.warmup, args.points,
                      private_router=not args.use_running_router, progress=not args.json)
    except RuntimeError as e:
        print(f"disco bench transport: {e}", file=sys.stderr)
        return 1
    if getattr(args, "png", None):
        write_png(r, args.png)
    samples = r.pop("_samples_ms")
    print(json.dumps(r, indent=2) if args.json else format_report(r))
    if getattr(args, "png", None):
        print(f"histogram: {args.png} ({len(samples['pointcloud2_one_way'])} + "
              f"{len(samples['service_call'])} samples)", file=sys.stderr if args.json else sys.stdout)
    return 0
