"""`disco play BAG`: publish a bag onto live topics with its original timing (like `ros2 bag play`).

An rclpy node publishes each message as the CDR bytes stored in the bag (rclpy's
``Publisher.publish(bytes)``: no deserialisation) through a publisher of the bag's type, at the
bag's log-time spacing scaled by --rate; /tf_static is published latched. Any rosbag2 MCAP bag
plays, including those recorded before the move to rclpy. A damaged bag plays up to the damage
and then reports where it is.
"""
from __future__ import annotations


def run(args) -> int:
    import time

    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from disco_ros import runtime as rt
    from disco_ros.bags import BagError, bag_topics, read_messages

    if args.rate <= 0:
        print("--rate must be > 0")
        return 2
    only = {t for t in args.topics.split(",") if t} or None
    try:
        topics = {t: ty for t, ty in bag_topics(args.bag).items() if only is None or t in only}
    except BagError as e:
        topics = {}  # play what comes before the damage; the loop below reports where it is
        print(f"warning: {e}")
    for t, ty in topics.items():
        try:
            rt.get_interface(ty)
        except LookupError as e:
            print(f"error: {t}: {e}")
            return 2
    rt.init(args=[])
    node = Node("disco_play")
    pubs = {}
    n = 0
    code = 0

    def publisher(topic: str, typename: str):
        if topic not in pubs:
            latched = topic == "/tf_static"
            qos = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE) if latched else 50
            pubs[topic] = node.create_publisher(rt.get_interface(typename), topic, qos)
        return pubs[topic]

    try:
        # advertise every topic first, so subscribers have discovered them when playback starts
        for topic, typename in topics.items():
            publisher(topic, typename)
        # DDS matches a publisher with each subscription some time after both exist (longer on a
        # loaded machine): playing before that drops the first messages for that subscriber
        time.sleep(args.start_delay)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and any(
                max(args.wait_for_subscribers, node.count_subscribers(t)) > pub.get_subscription_count()
                for t, pub in pubs.items()):
            time.sleep(0.02)
        while True:
            t_bag0 = t_wall0 = None
            try:
                for m in read_messages(args.bag, only):
                    publisher(m.topic, m.typename)
                    if t_bag0 is None:
                        t_bag0, t_wall0 = m.log_time, time.monotonic()
                    due = t_wall0 + (m.log_time - t_bag0) * 1e-9 / args.rate
                    delay = due - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                    pubs[m.topic].publish(bytes(m.data))
                    n += 1
            except (BagError, LookupError) as e:
                print(f"error: {e}")
                code = 1
                break
            if not args.loop:
                break
    except KeyboardInterrupt:
        pass
    finally:
        time.sleep(0.2)
        node.destroy_node()
        rt.shutdown()
    print(f"played {n} messages on {len(pubs)} topics")
    return code
