"""How the simulator's heap behaves when scenes are rebuilt: builds, renders and closes N random
scenes (1-3 objects of the four families), each built in a thread of a pool (as the sim bridge's
reset service runs on a MultiThreadedExecutor) and rendered in the main thread (its camera
thread), and prints this process's RssAnon every 20.

    python tools/sim_scene_memory.py --scenes 160 --threads 8 [--trim] [--no-render]

--trim calls disco_ros.runtime.release_freed_memory() (glibc malloc_trim) after each scene, as
the sim bridge does. docs/cell.md ("Soak") has the figures.
"""
from __future__ import annotations

import argparse
import os
from concurrent.futures import ThreadPoolExecutor

from disco_core.process_setup import configure_process


def main() -> None:
    configure_process()   # before mujoco is imported
    import numpy as np

    from disco_ros import runtime as rt
    from disco_lab.soak import rss_mb
    from sim_bridge.scene import SceneSpec, make_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=160)
    ap.add_argument("--threads", type=int, default=8)
    ap.add_argument("--trim", action="store_true")
    ap.add_argument("--no-render", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    families = ["mug", "bottle", "hammer", "fork"]
    scene = None

    def build(seed: int, fams: list):
        return make_scene(seed, SceneSpec(families=fams, num_objects=len(fams)))

    with ThreadPoolExecutor(a.threads) as pool:
        for i in range(a.scenes):
            n = int(rng.integers(1, 4))
            fams = [str(f) for f in rng.choice(families, n, replace=False)]
            new = pool.submit(build, int(rng.integers(0, 10**6)), fams).result()   # the reset service
            if scene is not None:          # the camera thread: closes the old scene, renders the new
                scene.close()
            scene = new
            if not a.no_render:
                for cam in scene.cameras:
                    scene.render_rgbd(cam)
            if a.trim:
                rt.release_freed_memory()
            if i % 20 == 0 or i == a.scenes - 1:
                print(f"scene {i:4d}  RssAnon {rss_mb(os.getpid(), 'RssAnon'):7.1f} MB", flush=True)

if __name__ == "__main__":
    main()
