"""`disco record OUT`: write the cell's camera, joint and TF topics to a rosbag2 (MCAP) with rosbags.

An rclpy node subscribes raw (``raw=True``: no deserialisation, the CDR bytes go into the bag as
they came), stamps each message with its receive time, and keeps /tf_static latched (transient
local) in the bag's QoS. Subscriptions are best effort (depth 100) so that they match both reliable
and best-effort (camera, sensor-data QoS) publishers; /tf_static is reliable + transient local.
Each topic's connection carries the RIHS01 type hash rosidl generated for its type (the installed
type description, the hash the publishers announce) and the message definition from the installed
.msg files; a publisher announcing a different hash is reported.
"""
from __future__ import annotations


CAMERA_TOPICS = {
    "/{cam}/color/image_raw": "sensor_msgs/msg/Image",
    "/{cam}/aligned_depth_to_color/image_raw": "sensor_msgs/msg/Image",
    "/{cam}/color/camera_info": "sensor_msgs/msg/CameraInfo",
}
CELL_TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/clock": "rosgraph_msgs/msg/Clock",
}


def default_topics(cameras) -> dict:
    out = {t.format(cam=c): typ for c in cameras for t, typ in CAMERA_TOPICS.items()}
    out.update(CELL_TOPICS)
    return out


def run(args) -> int:
    import signal
    import threading
    import time

    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from disco_ros import runtime as rt
    from disco_ros.bags import BagError, BagWriter, type_hash

    topics = default_topics([c for c in args.cameras.split(",") if c])
    for spec in args.topic:
        name, _, typ = spec.partition(":")
        if not typ:
            print(f"--topic {spec!r}: expected TOPIC:TYPE")
            return 2
        topics[name] = typ
    try:
        classes = {t: rt.get_interface(typ) for t, typ in topics.items()}
        hashes = {t: type_hash(typ) for t, typ in topics.items()}
    except (LookupError, BagError) as e:
        print(f"error: {e}")
        return 2
    try:
        writer = BagWriter(args.out, overwrite=args.overwrite)
    except BagError as e:
        print(f"error: {e}")
        return 2
    rt.init(args=[])
    node = Node("disco_record")
    lock = threading.Lock()
    counts = {t: 0 for t in topics}
    stop = threading.Event()
    total = [0]
    errors: list = []
    with writer:
        def make_cb(topic, typ, latched):
            def cb(data):
                t = time.time_ns()
                with lock:
                    if stop.is_set():
                        return
                    try:
                        writer.write(topic, typ, t, data, latched=latched)
                    except Exception as e:  # noqa: BLE001 - say so, never drop silently
                        errors.append(f"{topic}: {e!r}")
                        return
                    counts[topic] += 1
                    total[0] += 1
                    if args.max_messages and total[0] >= args.max_messages:
                        stop.set()
            return cb

        for topic, typ in topics.items():
            latched = topic == "/tf_static"
            writer.add_topic(topic, typ, latched)      # every topic in the bag, even without messages
            # /tf_static: reliable + transient local (gets what was latched before we started);
            # the rest best effort, which matches reliable and best-effort (sensor data: the
            # cameras) publishers alike, where a reliable subscription would get nothing from the latter
            qos = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE) if latched else \
                QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
            node.create_subscription(classes[topic], topic, make_cb(topic, typ, latched), qos, raw=True)
        rt.background_spin(node)
        signal.signal(signal.SIGINT, lambda *_: stop.set())
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        print(f"recording {len(topics)} topics to {args.out} " +
              (f"for {args.duration:.1f} s" if args.duration else "until Ctrl-C"), flush=True)
        t0 = time.time()
        while not stop.is_set() and (not args.duration or time.time() - t0 < args.duration):
            stop.wait(0.1)
        with lock:
            stop.set()
        warnings = _hash_mismatches(node, hashes)
    try:
        node.destroy_node()
        rt.shutdown()
    except Exception:  # noqa: BLE001
        pass
    for t, n in counts.items():
        print(f"  {t}: {n}")
    print(f"wrote {sum(counts.values())} messages to {args.out}")
    for w in warnings:
        print(f"warning: {w}")
    for e in errors[:10]:
        print(f"error: not written: {e}")
    return 1 if errors else 0


def _hash_mismatches(node, hashes: dict) -> list:
    """Publishers whose announced type hash is not the installed one the bag carries."""
    out = []
    for topic, h in hashes.items():
        try:
            infos = node.get_publishers_info_by_topic(topic)
        except Exception:  # noqa: BLE001 - the graph query is advisory
            continue
        for info in infos:
            got = str(info.topic_type_hash)
            if got not in ("INVALID", h):
                out.append(f"{topic}: publisher {info.node_namespace.rstrip('/')}/{info.node_name} announces "
                           f"type hash {got}, the bag records the installed {h}")
    return out
