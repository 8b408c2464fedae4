"""`disco bench transport`: rclpy + Fast DDS latency between two processes, per Fast DDS profile.

For each profile (default: Fast DDS / rmw_fastrtps defaults, then ours, config/fastdds_profile.xml)
two fresh processes are started with that profile's environment (Fast DDS reads its XML once, when
a process creates its participant), on one ROS domain:

- a *peer* that echoes every sample it receives on ``.../pong`` and answers Trigger calls;
- a *pinger* that publishes a sample, spins its executor until the echo arrives and records the
  round trip (``time.perf_counter`` around ``publish()`` ... echo callback).

Rows: a 1 MiB ``sensor_msgs/PointCloud2`` (65536 x 16 B points), a 640x480 ``16UC1`` depth
``Image`` (600 KiB), a 640x480 ``rgb8`` ``Image`` (900 KiB), all RELIABLE / VOLATILE / KEEP_LAST 10
set in code, and a ``std_srvs/srv/Trigger`` call.

What the figures mean:

- message rows: **one-way = round trip / 2**. Each way is one ``publish()`` in Python
  (serialisation), the Fast DDS transport, and deserialisation + executor wake-up + callback in the
  other process, so a leg is what a node sees from ``publish()`` to its subscriber's callback.
  The pinger drives a SingleThreadedExecutor with ``spin_once()``; the peer spins a
  SingleThreadedExecutor too, or with ``--peer-executor multi`` the MultiThreadedExecutor the
  cell's nodes use (which costs several ms per 1 MiB echo on this machine).
  The peer also stamps ``header.stamp`` with CLOCK_MONOTONIC (one clock for all processes of a
  Linux host) right before re-publishing; ``return_leg_*`` is that leg measured directly, a check
  on the halving.
- service row: the client's round trip (request + response), ``call_async`` to future done.
- ``serialize_ms`` / ``deserialize_ms``: ``rclpy.serialization`` of the same message in the pinger
  (median of 20), i.e. the Python <-> CDR share of one leg, independent of the profile.

The domain is ``ROS_DOMAIN_ID`` when set, else a random one in 100..200 with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` so runs next to other work on the machine don't meet.
"""
from __future__ import annotations


NS = "/_disco_bench"
ROWS = ("pointcloud2", "depth_image", "color_image", "service_call")
LABELS = {"pointcloud2": "PointCloud2 1 MiB", "depth_image": "Image 640x480 16UC1",
          "color_image": "Image 640x480 rgb8", "service_call": "Trigger service"}
TARGETS_MS = {"pointcloud2": 5.0, "service_call": 2.0}
EXECUTORS = ("single", "multi")


# ------------------------------------------------------------------------------------------------
# the two worker processes (`python -m disco_lab.bench.transport peer|ping CONFIG_JSON`)


def _make_executor(kind: str):
    import rclpy.executors

    if kind == "multi":
        return rclpy.executors.MultiThreadedExecutor(num_threads=2)
    return rclpy.executors.SingleThreadedExecutor()


def _qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def _messages(points: int) -> dict:
    import numpy as np
    from sensor_msgs.msg import Image, PointCloud2, PointField

    rng = np.random.default_rng(0)
    data = rng.standard_normal((points, 4)).astype(np.float32).view(np.uint8).reshape(-1)
    fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
              for i, n in enumerate("xyz") ] + [PointField(name="rgb", offset=12, datatype=7, count=1)]
    cloud = PointCloud2(height=1, width=points, fields=fields, point_step=16, row_step=16 * points,
                        data=data.tobytes(), is_dense=True)
    w, h = 640, 480
    depth = Image(height=h, width=w, encoding="16UC1", is_bigendian=0, step=2 * w,
                  data=rng.integers(300, 3000, (h, w), dtype=np.uint16).tobytes())
    color = Image(height=h, width=w, encoding="rgb8", is_bigendian=0, step=3 * w,
                  data=rng.integers(0, 256, (h, w, 3), dtype=np.uint8).tobytes())
    return {"pointcloud2": cloud, "depth_image": depth, "color_image": color}


def _types():
    from sensor_msgs.msg import Image, PointCloud2

    return {"pointcloud2": PointCloud2, "depth_image": Image, "color_image": Image}


def peer_main(cfg: dict) -> int:
    """Echo every ping sample on its pong topic (stamped) and answer Trigger calls."""
    import os
    import time

    import rclpy
    from std_srvs.srv import Trigger

    parent = os.getppid()
    rclpy.init(args=[])
    node = rclpy.create_node(f"_disco_bench_peer_{os.getpid()}")
    qos = _qos()
    for row, typ in _types().items():
        pong = node.create_publisher(typ, f"{NS}/{row}/pong", qos)

        def echo(msg, pong=pong):
            ns = time.monotonic_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            pong.publish(msg)

        node.create_subscription(typ, f"{NS}/{row}/ping", echo, qos)

    def on_trigger(_req, res):
        res.success = True
        res.message = "pong"
        return res

    node.create_service(Trigger, f"{NS}/trigger", on_trigger)

    def watchdog():  # exit with the parent
        if os.getppid() != parent:
            raise SystemExit(0)

    node.create_timer(0.5, watchdog)
    executor = _make_executor(cfg["peer_executor"])
    executor.add_node(node)
    print("READY", flush=True)
    try:
        executor.spin()
    except (KeyboardInterrupt, SystemExit):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _stats(samples_ms: list[float]) -> dict:
    import numpy as np

    a = np.asarray(samples_ms, dtype=float)
    return {"samples": int(a.size), "median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)),
            "min_ms": float(a.min()), "max_ms": float(a.max())}


def _spin_until(executor, done, timeout: float) -> bool:
    import time

    deadline = time.perf_counter() + timeout
    while not done():
        left = deadline - time.perf_counter()
        if left <= 0:
            return False
        executor.spin_once(timeout_sec=min(left, 0.1))
    return True


def ping_main(cfg: dict) -> int:
    """Time the round trips against the peer; print one JSON line with the figures."""
    import json
    import os
    import time

    import rclpy
    from rclpy.serialization import deserialize_message, serialize_message
    from std_srvs.srv import Trigger

    rows = cfg["rows"]
    rclpy.init(args=[])
    node = rclpy.create_node(f"_disco_bench_ping_{os.getpid()}")
    qos = _qos()
    executor = _make_executor(cfg["executor"])
    executor.add_node(node)
    got: dict[str, tuple[int, int]] = {}
    pubs = {}
    for row, typ in _types().items():
        if row not in rows:
            continue
        pubs[row] = node.create_publisher(typ, f"{NS}/{row}/ping", qos)

        def on_pong(msg):
            t = time.monotonic_ns()
            got[msg.header.frame_id] = (t, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)

        node.create_subscription(typ, f"{NS}/{row}/pong", on_pong, qos)
    client = node.create_client(Trigger, f"{NS}/trigger")
    t_start = time.monotonic()
    deadline = t_start + cfg["discovery_timeout"]
    for row, pub in pubs.items():
        while not (pub.get_subscription_count() > 0 and node.count_publishers(f"{NS}/{row}/pong") > 0):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the peer's {row} endpoints never appeared")
            executor.spin_once(timeout_sec=0.05)
    if "service_call" in rows and not client.wait_for_service(
            timeout_sec=max(1.0, deadline - time.monotonic())):
        raise RuntimeError("the peer's service never appeared")
    out: dict = {"discovery_s": round(time.monotonic() - t_start, 3)}

    msgs = _messages(cfg["points"])
    types = _types()
    for row, pub in pubs.items():
        msg = msgs[row]
        ser = []
        for _ in range(20):
            t0 = time.perf_counter()
            raw = serialize_message(msg)
            ser.append(time.perf_counter() - t0)
        des = []
        for _ in range(20):
            t0 = time.perf_counter()
            deserialize_message(raw, types[row])
            des.append(time.perf_counter() - t0)
        # prime the route: a match can show in the graph a moment before samples get through
        for k in range(100):
            key = msg.header.frame_id = f"prime-{k}"
            pub.publish(msg)
            if _spin_until(executor, lambda: key in got, 0.3):
                break
        else:
            raise RuntimeError(f"the peer never echoed a {row}")
        got.clear()
        rtts, legs, lost = [], [], 0
        for i in range(cfg["warmup"] + cfg["count"]):
            key = msg.header.frame_id = f"b{i}"
            t0 = time.perf_counter()
            pub.publish(msg)
            ok = _spin_until(executor, lambda: key in got, 5.0)
            t1 = time.perf_counter()
            if not ok:
                lost += 1
                continue
            t_recv, t_sent = got.pop(key)
            if i >= cfg["warmup"]:
                rtts.append(t1 - t0)
                legs.append((t_recv - t_sent) / 1e6)
        if not rtts:
            raise RuntimeError(f"no {row} came back")
        st = _stats([r / 2 * 1e3 for r in rtts])
        rt = _stats([r * 1e3 for r in rtts])
        lg = _stats(legs)
        import numpy as np

        out[row] = {"bytes": len(raw), **st, "round_trip_median_ms": rt["median_ms"],
                    "round_trip_p90_ms": rt["p90_ms"], "return_leg_median_ms": lg["median_ms"],
                    "return_leg_p90_ms": lg["p90_ms"], "lost": lost,
                    "serialize_ms": float(np.median(ser) * 1e3),
                    "deserialize_ms": float(np.median(des) * 1e3)}
    if "service_call" in rows:
        req = Trigger.Request()
        calls, failed = [], 0
        for j in range(cfg["warmup"] + cfg["calls"]):
            t0 = time.perf_counter()
            fut = client.call_async(req)
            ok = _spin_until(executor, fut.done, 5.0)
            t1 = time.perf_counter()
            if not ok or fut.result() is None or not fut.result().success:
                failed += 1
                continue
            if j >= cfg["warmup"]:
                calls.append((t1 - t0) * 1e3)
        if not calls:
            raise RuntimeError("no service call succeeded")
        out["service_call"] = {"type": "std_srvs/srv/Trigger", **_stats(calls), "failed": failed}
    print("RESULT " + json.dumps(out), flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


# ------------------------------------------------------------------------------------------------
# the driver (this process never initialises rclpy)


def profile_env(profile: str, base: dict) -> tuple[dict, str]:
    """(environment, XML path or 'Fast DDS defaults') for one profile name."""
    from disco_ros.runtime import fastdds

    env = dict(base)
    for v in (*fastdds.PROFILE_VARS, fastdds.APPLIED_ENV, "RMW_FASTRTPS_USE_QOS_FROM_XML"):
        env.pop(v, None)  # each profile from scratch, whatever the caller's shell has
    if profile == "default":
        env[fastdds.PROFILE_ENV] = "default"
        env[fastdds.SKIP_CWD_VAR] = "1"
    else:
        env[fastdds.PROFILE_ENV] = str(fastdds.PROFILE_PATH) if profile == "ours" else profile
    fastdds.apply_profile(env)
    return env, fastdds.active_profile(env) or "Fast DDS defaults"


def _run_profile(profile: str, cfg: dict, base_env: dict, timeout: float) -> dict:
    import json
    import subprocess
    import sys
    import threading
    import time

    env, xml = profile_env(profile, base_env)
    arg = json.dumps(cfg)
    cmd = [sys.executable, "-m", "disco_lab.bench.transport"]
    peer = subprocess.Popen(cmd + ["peer", arg], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    peer_lines: list[str] = []
    ready = threading.Event()

    def pump():
        for raw in iter(peer.stdout.readline, b""):
            line = raw.decode(errors="replace").rstrip()
            if line == "READY":
                ready.set()
            else:
                peer_lines.append(line)

    threading.Thread(target=pump, daemon=True).start()
    try:
        t_end = time.monotonic() + 60.0
        while not ready.wait(0.1):
            if peer.poll() is not None or time.monotonic() > t_end:
                raise RuntimeError(f"[{profile}] bench peer did not start:\n" + "\n".join(peer_lines[-30:]))
        try:
            ping = subprocess.run(cmd + ["ping", arg], env=env, capture_output=True, timeout=timeout)
        except subprocess.TimeoutExpired as e:
            raise RuntimeError(f"[{profile}] bench pinger took over {timeout:g} s") from e
        text = ping.stdout.decode(errors="replace")
        result = next((json.loads(ln[7:]) for ln in text.splitlines() if ln.startswith("RESULT ")), None)
        errors = [ln for ln in (ping.stderr.decode(errors="replace").splitlines() + peer_lines)
                  if ln.strip()]
        if result is None:
            raise RuntimeError(f"[{profile}] bench pinger failed (exit {ping.returncode}):\n"
                               + "\n".join((text.splitlines() + errors)[-30:]))
        result["profile_file"] = xml
        result["stderr"] = errors[-20:]  # Fast DDS prints XML / transport errors here
        return result
    finally:
        _stop(peer)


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


def run_bench(count: int = 150, calls: int | None = None, warmup: int = 15, points: int = 65536,
              profiles: tuple[str, ...] = ("default", "ours"), peer_executor: str = "single",
              rows: tuple[str, ...] = ROWS, timeout: float = 120.0) -> dict:
    import os
    import random

    base = dict(os.environ)
    domain = base.get("ROS_DOMAIN_ID")
    if not domain:
        domain = str(random.randint(100, 200))
        base["ROS_DOMAIN_ID"] = domain
        base["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    cfg = {"count": count, "calls": calls if calls is not None else 3 * count, "warmup": warmup,
           "points": points, "executor": "single", "peer_executor": peer_executor, "rows": list(rows),
           "discovery_timeout": 30.0}
    load0 = os.getloadavg()[0]
    results = {p: _run_profile(p, cfg, base, timeout) for p in profiles}
    report: dict = {
        "what": "message rows: one-way = round trip / 2 (publish -> echo callback, halved); "
                "service_call: client round trip",
        "rmw": base.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"),
        "executor": "single", "peer_executor": peer_executor, "ros_domain_id": int(domain),
        "discovery_range": base.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
        "publication_mode_env": base.get("RMW_FASTRTPS_PUBLICATION_MODE"),
        "cpus": os.cpu_count(),
        "load_avg_1min": [round(load0, 2), round(os.getloadavg()[0], 2)],  # before / after
        "profiles": results,
        "rows": {},
    }
    if len(profiles) >= 2:
        a, b = profiles[0], profiles[1]
        for row in rows:
            ra, rb = results[a].get(row), results[b].get(row)
            if ra and rb:
                report["rows"][row] = {
                    a: {"median_ms": ra["median_ms"], "p90_ms": ra["p90_ms"]},
                    b: {"median_ms": rb["median_ms"], "p90_ms": rb["p90_ms"]},
                    "ratio_median": ra["median_ms"] / rb["median_ms"],
                    "ratio_p90": ra["p90_ms"] / rb["p90_ms"],
                    "target_median_ms": TARGETS_MS.get(row),
                    "meets_target": (rb["median_ms"] < TARGETS_MS[row]) if row in TARGETS_MS else None}
    return report


def format_report(r: dict) -> str:
    names = list(r["profiles"])
    lines = [f"disco bench transport - {r['rmw']}, {r['executor']} executor (peer: {r['peer_executor']}), "
             f"domain {r['ros_domain_id']} "
             f"({r['discovery_range']}), {r['cpus']} CPUs, load average {r['load_avg_1min'][0]:g} -> "
             f"{r['load_avg_1min'][1]:g}"]
    for n in names:
        lines.append(f"  {n}: {r['profiles'][n]['profile_file']}")
    lines.append("  messages: one-way = round trip / 2; service: round trip. ms, median / p90")
    head = f"  {'':22s}" + "".join(f"{n[-23:]:>24s}" for n in names)
    head += "      ratio (med/p90)" if len(names) >= 2 else ""
    lines.append(head)
    for row in ROWS:
        cells = [r["profiles"][n].get(row) for n in names]
        if not any(cells):
            continue
        s = f"  {LABELS[row]:22s}"
        for c in cells:
            cell = f"{c['median_ms']:.2f} / {c['p90_ms']:.2f}" if c else "-"
            s += f"{cell:>24s}"
        if row in r["rows"]:
            x = r["rows"][row]
            s += f"   {x['ratio_median']:.2f}x / {x['ratio_p90']:.2f}x"
            if x["target_median_ms"]:
                s += f"  [target < {x['target_median_ms']:g}: {'OK' if x['meets_target'] else 'MISSED'}]"
        lines.append(s)
    last = r["profiles"][names[-1]]
    parts = [f"{LABELS[k]} ser {last[k]['serialize_ms']:.2f} / deser {last[k]['deserialize_ms']:.2f}"
             for k in ROWS if k in last and "serialize_ms" in last[k]]
    if parts:
        lines.append("  Python CDR cost per leg (ms): " + "; ".join(parts))
    for n in names:
        if r["profiles"][n].get("stderr"):
            lines.append(f"  [{n}] stderr: " + " | ".join(r["profiles"][n]["stderr"][-5:]))
    return "\n".join(lines)


def run(args) -> int:
    import json
    import sys

    rows = tuple(x.strip() for x in args.rows.split(",") if x.strip())
    bad = [x for x in rows if x not in ROWS]
    if bad:
        print(f"disco bench transport: unknown rows {bad}; choose from {ROWS}", file=sys.stderr)
        return 2
    try:
        r = run_bench(args.count, args.calls, args.warmup, args.points,
                      tuple(dict.fromkeys(p.strip() for p in args.profiles.split(",") if p.strip())),
                      args.peer_executor, rows, args.timeout)
    except RuntimeError as e:
        print(f"disco bench transport: {e}", file=sys.stderr)
        return 1
    print(json.dumps(r, indent=2) if args.json else format_report(r))
    return 0


def _worker(argv: list[str]) -> int:
    import json

    role, cfg = argv[0], json.loads(argv[1])
    try:
        return peer_main(cfg) if role == "peer" else ping_main(cfg)
    except RuntimeError as e:
        import sys

        print(f"bench {role}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    import sys

    sys.exit(_worker(sys.argv[1:]))
