"""Interop with pyzeros, an rmw_zenoh wire-format implementation nobody here wrote.

The pyzeros side runs in its own process (this file is its program, ``python
test/test_runtime_pyzeros.py``): it subscribes to our String, publishes its own, and calls our
std_srvs/Trigger service. Type hashes are computed independently on both sides (ros2_pyterfaces
vs rosbags), so matching key expressions already prove the RIHS01 hashes agree.
"""
from __future__ import annotations

import os
import sys
import threading

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from _polling import wait_until  # noqa: E402

HERE = os.path.abspath(__file__)

pytest.importorskip("pyzeros")


def test_hashes_agree_with_ros2_pyterfaces():
    from ros2_pyterfaces.cyclone.std_msgs.msg import String
    from ros2_pyterfaces.cyclone.std_srvs.srv import Trigger

    from disco_ros.runtime import _types

    assert _types.type_hash("std_msgs/msg/String") == String.hash_rihs01() == \
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    assert _types.type_hash("std_srvs/srv/Trigger") == Trigger.hash_rihs01()


def test_pyzeros_pub_sub_and_service(zenoh_router, start_node):
    from disco_ros import runtime as rt

    String = rt.get_interface("std_msgs/msg/String")
    Trigger = rt.get_interface("std_srvs/srv/Trigger")
    if rt.ok():  # a context another test left open (bound to its router): start clean
        rt.shutdown()
    rt.init(args=["test"])
    node = rt.Node("pz_test")
    try:
        threading.Thread(target=rt.spin, args=(node,), daemon=True).start()
        got: list[str] = []
        node.create_subscription(String, "/pz/from_pz", lambda m: got.append(m.data), 10)
        calls: list[int] = []

        def trigger(req, res):
            calls.append(1)
            res.success, res.message = True, "served by disco runtime"
            return res

        node.create_service(Trigger, "~/trigger", trigger)  # -> /pz_test/trigger
        pub = node.create_publisher(String, "/pz/from_us", 10)
        # pyzeros compiles its Cython attachment codec at first use (~30 s, once per machine):
        # keep the cache in the gitignored out/ folder
        cache = os.path.join(os.path.dirname(os.path.dirname(HERE)), "out", "cydr_cache")
        peer = start_node(HERE, name="pyzeros_peer", env={"CYDR_CACHE_DIR": cache})
        assert peer.wait_for_output("READY", 240), peer.output()
        # same attachment bytes (sequence number, timestamp, GID) from both implementations
        from disco_ros.runtime._zenoh import pack_attachment

        assert f"PZ_ATT {pack_attachment(5, bytes(range(16)), 7).hex()}" in peer.output()

        # pyzeros subscriber receives our String
        assert wait_until(lambda: pub.publish(String(data="hello from disco")) or "PZ_GOT hello from disco" in peer.output(),
                          20), peer.output()
        # our subscriber receives pyzeros' String
        assert wait_until(lambda: "hello from pyzeros" in got, 20), peer.output()
        # a pyzeros client calls our service
        assert peer.wait_for_output("PZ_RESPONSE True served by disco runtime", 20), peer.output()
        assert calls
        # the graph sees the pyzeros node through its liveliness tokens
        assert wait_until(lambda: "pz_peer" in node.get_node_names(), 10)
    finally:
        node.destroy_node()
        rt.shutdown()


def _peer() -> int:
    import asyncio

    import pyzeros
    import zenoh
    from ros2_pyterfaces.cyclone.std_msgs.msg import String
    from ros2_pyterfaces.cyclone.std_srvs.srv import Trigger

    from disco_ros.runtime._zenoh import make_config

    import numpy as np
    from pyzeros.builtin_msgs import Attachment
    from ros2_pyterfaces.cydr.idl import types

    att = Attachment(sequence_number=types.int64(5), source_timestamp=types.int64(7),
                     source_gid=np.arange(16, dtype=np.uint8)).serialize()  # compiles/loads the codec
    print("PZ_ATT", bytes(att)[4:].hex(), flush=True)  # pyzeros publishes it without the CDR header

    async def main() -> None:
        sub = pyzeros.Sub(String, "/pz/from_us")
        pub = pyzeros.Pub(String, "/pz/from_pz")
        cli = pyzeros.Client(Trigger, "/pz_test/trigger")
        print("READY", flush=True)

        async def listen() -> None:
            async for m in sub.listen_reliable():
                print("PZ_GOT", m.data, flush=True)

        async def talk() -> None:
            while True:
                pub.publish(String(data="hello from pyzeros"))
                await asyncio.sleep(0.1)

        async def call() -> None:
            await cli.wait_for_service()
            res = await asyncio.wait_for(cli.call_async(Trigger.Request()), 10)
            print("PZ_RESPONSE", res.success, res.message, flush=True)

        await asyncio.gather(listen(), talk(), call())

    import signal

    signal.signal(signal.SIGINT, lambda *_: os._exit(0))  # test peer: stop at once
    session = zenoh.open(make_config("session"))
    with pyzeros.auto_context(node="pz_peer", zenoh_session=session):
        try:
            asyncio.run(main())
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(_peer())
