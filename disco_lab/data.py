"""disco data generate: physics-labelled grasp dataset from the simulated cell (resumable).

Instances 0 .. --instances-1 are the train and validation set (disco_core.grasps.dataset.split_of);
--test-instances N adds N test instances (new objects: indices from TEST_IDX_BASE, scene seeds
from TEST_SEED_BASE) to the same set, recorded in the manifest's config["test"]."""
from __future__ import annotations


def partial_cloud(scene, obj_id: int, n_points: int, rng, cameras=("front", "left", "top")):
    """Back-project the noisy depth of the sim cameras, keep the pixels the segmentation render
    assigns to the object: (K, 3) base frame."""
    import numpy as np

    from sim_bridge.cameras import backproject

    pts = []
    for cam in cameras:
        f = scene.render_rgbd(cam, noise=True)
        seg = scene.render_segmentation(cam)
        d = np.where(seg == obj_id, f.depth_mm, 0).astype(np.uint16)
        if d.any():
            pts.append(backproject(d, f.K, f.T_base_optical))
    if not pts:
        return np.zeros((0, 3))
    P = np.concatenate(pts)
    P = P[P[:, 2] > scene.table_height + 0.002]
    if len(P) > n_points:
        P = P[rng.choice(len(P), n_points, replace=False)]
    return P


def part_label(touched: dict) -> str:
    """The part a successful grasp held: touched by both fingers if any, else the left finger's."""
    left, right = list(touched.get("left", [])), list(touched.get("right", []))
    both = [p for p in left if p in right]
    if both:
        return both[0]
    return (left or right or [""])[0]


def shard_object(z: dict):
    """The ObjectInstance a shard's grasps were labelled on, at the pose they were labelled at.

    Shards carry the object itself (`object_json`); older ones are rebuilt from their scene seed
    with the stored T_base_obj, because scene placement may have changed since they were written."""
    import copy

    import numpy as np

    from sim_bridge import SceneSpec, make_scene
    from sim_bridge.objects import ObjectInstance

    if "object_json" in z:
        return ObjectInstance.from_json(str(z["object_json"]))
    scene = make_scene(seed=int(z["seed"]), spec=SceneSpec(families=[str(z["family"])], num_objects=1))
    try:
        obj = copy.deepcopy(scene.objects[0])
    finally:
        scene.close()
    obj.pose = np.asarray(z["T_base_obj"], float)
    return obj


def generate_instance(idx: int, args, families) -> dict:
    import copy

    import numpy as np

    from disco_core.grasps.antipodal import antipodal_candidates
    from sim_bridge import SceneSpec, make_scene
    from sim_bridge.trial import GraspTrialRunner

    from disco_core.grasps.dataset import instance_seed

    fam = families[idx % len(families)]
    seed = instance_seed(idx, args.seed)
    scene = make_scene(seed=seed, spec=SceneSpec(families=[fam], num_objects=1))
    try:
        obj = copy.deepcopy(scene.objects[0])
        obj.pose = scene.object_pose(obj.id)
        rng = np.random.default_rng(seed)
        cloud = partial_cloud(scene, obj.id, args.points, rng)
        gt = scene.ground_truth()[0]
    finally:
        scene.close()
    free = bool(getattr(args, "free_space", False))
    runner = GraspTrialRunner(obj, free_space=free)
    # free space: no table to avoid, so approaches are drawn uniformly around the closing axis
    cand_kw = dict(table_z=None, top_bias=0.0) if free else {}
    Ts, ws, succ, parts, left, right = [], [], [], [], [], []
    n_ok = 0
    while n_ok < args.success_per_instance and len(Ts) < args.max_trials:
        T, w, _ = antipodal_candidates(obj.prims, obj.pose, min(args.batch, args.max_trials - len(Ts)), rng,
                                       **cand_kw)
        if len(T) == 0:
            break
        for k in range(len(T)):
            r = runner.run(T[k], float(w[k]), seed=int(rng.integers(1 << 30)))
            Ts.append(T[k])
            ws.append(w[k])
            succ.append(bool(r.success))
            parts.append(part_label(r.parts_touched) if r.success else "")
            left.append(",".join(r.parts_touched["left"]))
            right.append(",".join(r.parts_touched["right"]))
            n_ok += int(r.success)
            if n_ok >= args.success_per_instance:
                break
    names = list(gt.part_names)
    return dict(cloud=cloud.astype(np.float32), T_base_obj=obj.pose, object_json=np.array(obj.to_json()), grasps=np.array(Ts, np.float32).reshape(-1, 4, 4),
                widths=np.array(ws, np.float32), success=np.array(succ, bool), part=np.array(parts, dtype="U16"),
                touched_left=np.array(left, dtype="U48"), touched_right=np.array(right, dtype="U48"),
                free_space=np.array(free),
                family=np.array(fam), seed=np.array(seed), part_names=np.array(names, dtype="U16"),
                part_centroids=np.array([gt.part_centroids[n] for n in names], np.float64))


def test_config(args) -> dict:
    """The manifest's record of how the test instances were made (config["test"])."""
    from disco_core.grasps import dataset as ds

    return dict(instances=args.test_instances, idx_base=ds.TEST_IDX_BASE, seed_base=ds.TEST_SEED_BASE,
                max_trials=args.max_trials, success_per_instance=args.success_per_instance,
                note="new objects for reporting only: scene seeds from seed_base on, a range no command had "
                     "drawn a scene from before; labelled with max_trials physics trials each (the evaluations "
                     "use only an instance's object and cloud and run their own trials)")


def instance_indices(args) -> list:
    """The instance indices this run is asked for: the train/validation set (0 .. --instances-1) or,
    with --test-instances N, the test instances TEST_IDX_BASE .. TEST_IDX_BASE + N - 1."""
    from disco_core.grasps import dataset as ds

    if args.test_instances:
        return [ds.TEST_IDX_BASE + j for j in range(args.test_instances)]
    return list(range(args.instances))


def run(args) -> int:
    import os
    import time

    from tqdm import tqdm

    from disco_core.grasps import dataset as ds

    families = [f.strip() for f in args.families.split(",") if f.strip()]
    only = [f.strip() for f in args.only_families.split(",") if f.strip()] or families
    if set(only) - set(families):
        print(f"error: --only-families: {sorted(set(only) - set(families))} not in --families {families}")
        return 1
    if args.test_instances < 0 or args.max_trials < 0:
        print("error: --test-instances / --max-trials: must be >= 0")
        return 1
    k, n = (int(x) for x in args.shard.split("/"))
    man = ds.load_manifest(args.out)
    cfg = dict(instances=args.instances, families=families, success_per_instance=args.success_per_instance,
               max_trials=args.max_trials, seed=args.seed, points=args.points, heldout_every=args.heldout_every)
    if args.free_space:
        cfg["free_space"] = True
    same = ("families", "seed", "free_space")
    if man["config"] and {kk: man["config"].get(kk) for kk in same} != {kk: cfg.get(kk) for kk in same}:
        print(f"error: {args.out} was generated with a different --families/--seed/--free-space ({man['config']}); "
              "use another --out")
        return 1
    if args.test_instances:
        if not man["config"]:
            print(f"error: --test-instances: {args.out} has no train/validation set yet; generate it first")
            return 1
        # the test instances are added to the set; its train/validation config stays as it was
        cfg = dict(man["config"], test=test_config(args))
    done = {r["idx"] for r in man["instances"]}
    os.makedirs(args.out, exist_ok=True)
    todo = [i for i in instance_indices(args)
            if i % n == k and i not in done and families[i % len(families)] in only]
    # shards written by an interrupted run but not yet in the manifest are re-read
    t0 = time.time()
    trials = 0
    bar = tqdm(todo, desc="instances", unit="inst")
    for idx in bar:
        path = ds.shard_path(args.out, idx)
        if os.path.exists(path):
            z = ds.read_shard(path)
        else:
            z = generate_instance(idx, args, families)
            ds.write_shard(args.out, idx, **z)
        trials += len(z["success"])
        record_instance(args, cfg, idx, path, z, len(families))
        bar.set_postfix(trials=trials, rate=f"{trials / max(time.time() - t0, 1e-9):.1f}/s")
    man = ds.load_manifest(args.out)
    tot = sum(r["n_trials"] for r in man["instances"])
    ok = sum(r["n_success"] for r in man["instances"])
    print(f"{len(man['instances'])} instances, {tot} trials, {ok} successful grasps "
          f"({ok / max(tot, 1):.1%}) in {args.out}; this run {time.time() - t0:.0f} s")
    return 0


def record_instance(args, cfg: dict, idx: int, path: str, z: dict, n_families: int) -> None:
    """Add instance ``idx`` to the manifest under a file lock (other --shard processes update it too)."""
    import fcntl
    import os

    from disco_core.grasps import dataset as ds

    with open(os.path.join(args.out, ".manifest.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        man = ds.load_manifest(args.out)
        man["config"] = cfg
        man["instances"] = [r for r in man["instances"] if r["idx"] != idx] + [dict(
            idx=idx, seed=int(z["seed"]), family=str(z["family"]), file=os.path.relpath(path, args.out),
            n_trials=int(len(z["success"])), n_success=int(z["success"].sum()), n_points=int(len(z["cloud"])),
            # per instance: a family can be regenerated with other limits than the rest of the set
            max_trials=args.max_trials, success_per_instance=args.success_per_instance,
            split=ds.split_of(idx, args.heldout_every, n_families))]
        man["instances"].sort(key=lambda r: r["idx"])
        ds.save_manifest(args.out, man)
        fcntl.flock(lock, fcntl.LOCK_UN)
