"""`disco demo` (what `make demo` runs).

Placeholder until the cell demo of issue 5 replaces this module: it runs `disco bench transport`,
i.e. two processes over a private Zenoh router exchanging 1 MB point clouds and service calls,
and prints the latency figures.
"""
from __future__ import annotations

HELP = "run the demo (for now: disco bench transport)"


def add_arguments(p) -> None:
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


def main(args) -> int:
    import argparse

    from disco_ros.cli import bench_transport

    print("disco demo: the cell demo is not there yet; running `disco bench transport`", flush=True)
    bench_args = argparse.Namespace(json=args.json, count=200, calls=500, warmup=20, points=65536,
                                    use_running_router=False)
    return bench_transport.main(bench_args)
