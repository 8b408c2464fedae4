"""`disco replay BAG --instruction "..."`: capture, reasoning and sampling offline on a bag's frames.

No robot and no running cell: the capture, keyframe_reasoner and grasp_sampler nodes (plain rclpy
nodes) are built in this process with their params files, on an rclpy context with DDS discovery
switched off (``ROS_AUTOMATIC_DISCOVERY_RANGE=OFF``: nothing is sent to or received from another
process, even with a live cell on the same domain), and their service callbacks are called
directly, so replay runs exactly the code of the live cell. The bag's messages are deserialised
with ``rclpy.serialization`` into the generated classes; bags recorded before the move to rclpy
replay the same way.

Snapshots: the bag's camera streams go through the same approximate synchroniser as the capture
node (same slop); every complete synchronised set with a new stamp is one input snapshot. For each
one the output bag gets a ``disco_msgs/msg/LanguageGraspRecord`` on ``/disco/replay/result``
(keyframes, target, grasps, or the error code, message and failing stage) and a MarkerArray on
``/disco/markers``, both logged at the snapshot's own time. A damaged bag ends with an error record
(stage ``read``) whose message names the byte offset; camera frames left over without a complete
set at the end also get an error record. A PNG shows the front view with keyframes and grasps.
"""
from __future__ import annotations


STREAM_KINDS = ("color", "depth", "info")


class Replayer:
    """The three nodes in one process, fed directly (see module docstring)."""

    def __init__(self, config_dir, sample: bool = True):
        import os
        from pathlib import Path

        # isolated: no discovery, so the nodes neither see nor are seen by any other process
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
        os.environ.pop("ROS_STATIC_PEERS", None)
        from disco_ros import runtime as rt

        cfg = Path(config_dir)
        files = ["capture.yaml", "keyframe_reasoner.yaml"] + (["grasp_sampler.yaml"] if sample else [])
        ros_args = ["--ros-args"]
        for f in files:
            ros_args += ["--params-file", str(cfg / f)]
        rt.init(args=ros_args)
        self.rt = rt
        from disco_ros.nodes.capture import CaptureNode
        from disco_ros.nodes.keyframe_reasoner import KeyframeReasonerNode

        self.capture = CaptureNode()
        self.reasoner = KeyframeReasonerNode()
        self.sampler = None
        if sample:
            from disco_ros.nodes.grasp_sampler import GraspSamplerNode

            self.sampler = GraspSamplerNode()
        g = lambda n: self.capture.get_parameter(n).value  # noqa: E731
        self.topic_stream = {}
        for c in self.capture.cameras:
            for kind, param in zip(STREAM_KINDS, ("color_topic", "depth_topic", "info_topic")):
                self.topic_stream[str(g(param)).format(camera=c)] = f"{c}/{kind}"
        self.slop = float(g("sync_slop"))
        self.Capture = rt.get_interface("disco_msgs/srv/Capture")
        self.Reason = rt.get_interface("disco_msgs/srv/ReasonKeyframes")
        self.Sample = rt.get_interface("disco_msgs/srv/SampleGrasps")
        self.Record = rt.get_interface("disco_msgs/msg/LanguageGraspRecord")
        self.E = rt.get_interface("disco_msgs/msg/ErrorCode")

    def close(self):
        for n in (self.capture, self.reasoner, self.sampler):
            if n is not None:
                n.destroy_node()
        self.rt.shutdown()

    def process(self, synced, instruction, seed, mode, n, gamma):
        """One synchronised set -> (LanguageGraspRecord, capture snapshot or None)."""
        rec = self.Record(instruction=instruction)
        node = self.capture
        with node._lock:          # exactly this set in the node's synchroniser, through its own callbacks
            for q in node.sync.queues.values():
                q.clear()
        for stream, msg in synced.items.items():
            node._on_stream(stream)(msg)
        cap = node.on_capture(self.Capture.Request(max_age=1e12, include_images=True), self.Capture.Response())
        if cap.error_code != self.E.SUCCESS:
            rec.error_code, rec.message, rec.stage = cap.error_code, f"capture: {cap.message}", "capture"
            return rec, None
        snap = cap.snapshot
        rea = self.reasoner.on_reason(self.Reason.Request(instruction=instruction, snapshot=snap, object_hint=""),
                                      self.Reason.Response())
        rec.reasoning = rea.reasoning
        if rea.error_code != self.E.SUCCESS:
            rec.error_code, rec.message, rec.stage = rea.error_code, f"reason: {rea.message}", "reason"
            return rec, snap
        rec.target = rea.target
        for k in rea.keyframes:       # stamped with the input snapshot's time, not the replay's clock
            k.header.stamp = snap.header.stamp
        rec.keyframes = list(rea.keyframes)
        if self.sampler is not None:
            smp = self.sampler.on_sample(self.Sample.Request(object_cloud=rea.target.cloud, keyframes=list(rea.keyframes),
                                                             mode=mode, gamma=gamma, num_samples=n, seed=seed),
                                         self.Sample.Response())
            if smp.error_code != self.E.SUCCESS:
                rec.error_code, rec.message, rec.stage = smp.error_code, f"sample: {smp.message}", "sample"
                return rec, snap
            smp.grasps.header.stamp = snap.header.stamp
            rec.grasps = smp.grasps
            rec.message = f"{rea.message}; {smp.message}"
        else:
            rec.message = rea.message
        rec.error_code = self.E.SUCCESS
        return rec, snap


def iter_snapshots(bag, topic_stream: dict, slop: float, tf_cb, errors: list):
    """Yield (index, synced set) for each complete set with a new stamp; append BagError text to errors.

    Uses the capture node's ApproximateSync with the same slop; after a set is used its messages are
    consumed (a new set needs a newer stamp on every stream).
    """
    from disco_core.perception.sync import ApproximateSync
    from disco_ros import convert
    from disco_ros.bags import BagError, deserialize, read_messages

    streams = sorted(set(topic_stream.values()))
    sync = ApproximateSync(streams, slop=slop, queue_size=5)
    last = -1.0
    k = 0
    leftovers = {}
    try:
        for m in read_messages(bag):
            if m.topic in ("/tf", "/tf_static"):
                tf_cb(deserialize(m))
                continue
            stream = topic_stream.get(m.topic)
            if stream is None:
                continue
            msg = deserialize(m)
            stamp = convert.ns_from_stamp(msg.header.stamp) * 1e-9
            sync.push(stream, stamp, msg)
            leftovers[stream] = stamp
            s = sync.latest()
            if s is not None and min(s.stamps.values()) > last:
                last = max(s.stamps.values())
                yield k, s
                k += 1
                leftovers = {}
    except BagError as e:
        errors.append(("read", str(e), last))
        return
    newer = {st: t for st, t in leftovers.items() if t > last}
    if newer:
        missing = [s for s in streams if s not in newer]
        errors.append(("incomplete", f"camera frames after the last complete snapshot never formed a set "
                                     f"(streams without a newer frame: {missing})", last))


def draw_png(path, items, title: str) -> None:
    """items: list of (snapshot msg, record); draws the front view with keyframes + grasp outlines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from disco_core.markers import gripper_outline
    from disco_core.perception.camera import project
    from disco_ros import convert

    items = items[:4] or []
    n = max(1, len(items))
    fig, axes = plt.subplots(1, n, figsize=(5 * n, 4.2), squeeze=False)
    for ax, (snap, rec) in zip(axes[0], items):
        view = next((v for v in snap.views if v.name == "front"), snap.views[0] if snap.views else None)
        ax.set_axis_off()
        if view is None or view.image.width == 0:
            ax.text(0.5, 0.5, "no image", ha="center")
            continue
        img = convert.msg_to_image(view.image)
        K = convert.msg_to_intrinsics(view.camera_info)
        T = convert.pose_to_matrix(view.camera_pose.pose)
        ax.imshow(img)
        for g in list(rec.grasps.grasps)[:12][::-1]:
            segs = gripper_outline(convert.pose_to_matrix(g.pose.pose), g.width)
            uv = project(segs.reshape(-1, 3), K, T)[0].reshape(-1, 2, 2)
            for s in uv:
                ax.plot(s[:, 0], s[:, 1], "-", color="deepskyblue", lw=1)
        for kf in rec.keyframes:
            uv = project(np.array([[kf.position.x, kf.position.y, kf.position.z]]), K, T)[0]
            ax.plot(uv[:, 0], uv[:, 1], "o", ms=9, mfc="none", mec="magenta", mew=2)
            ax.annotate(kf.part, uv[0], color="magenta", xytext=(6, -6), textcoords="offset points")
        t = convert.ns_from_stamp(snap.header.stamp) * 1e-9
        status = "ok" if rec.error_code == 0 else f"error {rec.error_code} ({rec.stage})"
        ax.set_title(f"snapshot {rec.snapshot_index} t={t:.2f} s: {status}", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def run(args) -> int:
    import time
    from pathlib import Path

    from disco_ros.bags import BagError, BagWriter, mcap_path
    from disco_ros.cell import SOURCE_ROOT

    try:
        mcap_path(args.bag)
    except BagError as e:
        print(f"error: {e}")
        return 2
    out = Path(args.out or (str(Path(args.bag)).rstrip("/") + "_replay"))
    png = Path(args.png or (str(out) + ".png"))
    cfg = Path(args.config_dir) if args.config_dir else SOURCE_ROOT / "config"
    try:
        writer = BagWriter(out, overwrite=args.overwrite)
    except BagError as e:
        print(f"error: {e}")
        return 2
    rp = Replayer(cfg, sample=not args.no_sample)
    from tqdm import tqdm

    from disco_ros import convert
    from disco_ros.nodes.orchestrator import build_markers, marker_keyframes

    errors: list = []
    n_ok = n_err = 0
    shown = []
    last_stamp_ns = 0
    t0 = time.time()
    with writer:
        snaps = iter_snapshots(args.bag, rp.topic_stream, rp.slop, rp.capture.tf.add, errors)
        for k, synced in tqdm(snaps, desc="replay", unit="snapshot"):
            if args.max_snapshots and k >= args.max_snapshots:
                break
            stamp_ns = int(round(synced.stamp * 1e9))
            last_stamp_ns = stamp_ns
            try:
                rec, snap = rp.process(synced, args.instruction, args.seed, args.mode, args.num_samples, args.gamma)
            except Exception as e:  # noqa: BLE001 - one bad snapshot must not end the replay
                rec, snap = rp.Record(instruction=args.instruction, error_code=rp.E.INTERNAL_ERROR,
                                      message=f"replay failed: {e!r}", stage="internal"), None
            rec.snapshot_index = k
            rec.header = convert.make_header("panda_link0", stamp_ns)
            writer.write_msg("/disco/replay/result", rec, stamp_ns)
            kf = marker_keyframes(rec.keyframes)
            grasps = [(convert.pose_to_matrix(g.pose.pose), g.width) for g in rec.grasps.grasps]
            writer.write_msg("/disco/markers", build_markers(kf, grasps, None, 0.0, rec.target if rec.keyframes else None,
                                                             stamp=convert.stamp_from_ns(stamp_ns)), stamp_ns)
            if rec.error_code == 0:
                n_ok += 1
            else:
                n_err += 1
            kfs = "; ".join(f"{x.part} ({x.position.x:.3f}, {x.position.y:.3f}, {x.position.z:.3f})" for x in rec.keyframes)
            print(f"snapshot {k} t={stamp_ns * 1e-9:.3f}: " +
                  (f"ok: keyframes {kfs}; {len(rec.grasps.grasps)} grasps" if rec.error_code == 0 else
                   f"error {rec.error_code} [{rec.stage}] {rec.message}"), flush=True)
            if snap is not None and len(shown) < 4:
                shown.append((snap, rec))
        for stage, text, _last in errors:
            n_err += 1
            stamp_ns = last_stamp_ns + 1
            rec = rp.Record(instruction=args.instruction, error_code=rp.E.INVALID_ARGUMENT, message=text, stage=stage,
                            snapshot_index=n_ok + n_err - 1)
            rec.header = convert.make_header("panda_link0", stamp_ns)
            writer.write_msg("/disco/replay/result", rec, stamp_ns)
            print(f"error [{stage}] {text}", flush=True)
    rp.close()
    if shown:
        draw_png(png, shown, f"replay of {Path(args.bag).name}: '{args.instruction}'")
        print(f"wrote {png}")
    print(f"{n_ok + n_err} records ({n_ok} ok, {n_err} errors) in {time.time() - t0:.1f} s -> {out}")
    if n_ok + n_err == 0:
        print("error: the bag holds no complete camera snapshot")
        return 1
    return 1 if any(stage == "read" for stage, _t, _l in errors) else 0
