"""`disco sim render`: PNGs of the simulated cell (families in the three views, grasp outlines)."""


def run(args) -> int:
    import os

    import numpy as np

    from sim_bridge import SceneSpec, make_scene
    from sim_bridge.objects import ALL_FAMILIES
    from sim_bridge.render import crop_around, part_label_image, render_grasps, save_png
    from sim_bridge.trial import GraspTrialRunner, handle_grasp, top_grasp

    for fam in ALL_FAMILIES:
        s = make_scene(args.seed, SceneSpec(families=[fam]))
        o = s.objects[0]
        c = o.pose[:3, 3] + np.array([0, 0, 0.04])
        rows = [[], []]
        for cam in ("front", "left", "top"):
            f = s.render_rgbd(cam, noise=False)
            rows[0].append(crop_around(f.rgb, f.K, f.T_base_optical, c))
            rows[1].append(crop_around(part_label_image(s, cam), f.K, f.T_base_optical, c))
        img = np.concatenate([np.concatenate(r, 1) for r in rows], 0)
        path = os.path.join(args.out, f"sim_{fam}.png")
        save_png(path, img)
        print(path, img.shape)
        s.close()
    # clutter scene with scripted grasps, outlines coloured by the trial outcome
    s = make_scene(args.seed + 3, SceneSpec(families=["mug", "bottle", "hammer", "fork"], num_objects=4))
    grasps, colors = [], []
    for o in s.objects:
        cands = [top_grasp(o)] + ([handle_grasp(o, True)] if o.family == "mug" else [])
        runner = GraspTrialRunner(s.objects, target_id=o.id)
        for T, w in cands:
            r = runner.run(T, w, 0)
            grasps.append((T, w))
            colors.append((0.1, 0.9, 0.2, 1) if r.success else (0.95, 0.1, 0.1, 1))
            print(f"{o.name} {o.color}: success={r.success} parts={r.parts_touched} "
                  f"collided={r.collided_with} {1e3 * r.wall_time:.0f} ms")
    c = np.mean([o.pose[:3, 3] for o in s.objects], 0) + np.array([0, 0, 0.05])
    views = []
    for cam in ("front", "left", "top"):
        v = render_grasps(s, cam, grasps, colors)
        views.append(crop_around(v, s.cameras[cam].K, s.camera_pose(cam), c, size=(300, 400)))
    img = np.concatenate(views, 1)
    path = os.path.join(args.out, "sim_grasps.png")
    save_png(path, img)
    print(path, img.shape)
    return 0
