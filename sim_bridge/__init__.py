"""sim_bridge: the simulated DISCO cell (MuJoCo Franka Panda, objects, RealSense-like cameras).

ROS-free API (all arrays numpy; frames: panda_link0 base, table top z = 0):

    from sim_bridge import SceneSpec, make_scene
    scene = make_scene(seed=3, spec=SceneSpec(families=None | ["mug", ...], num_objects=1..4))
    scene.objects            # list[ObjectInstance]: .id (1..N), .family, .color, .mass, .friction,
                             #   .part_names, .pose (4,4) T_base_obj at rest, .params (sizes, m)
    f = scene.render_rgbd("front" | "left" | "top", noise=True)
    f.rgb (480,640,3) uint8; f.depth_mm (480,640) uint16 (0 = no data, aligned to colour);
    f.K (3,3); f.T_base_optical (4,4) of <cam>_color_optical_frame; f.frame_id
    scene.render_segmentation(cam) -> (480,640) int32 object id, -1 = not an object
    scene.ground_truth() -> list[GroundTruth]: .id .family .color .mass .T_base_obj (4,4)
        .part_points {part: (256,3) base-frame surface samples} .part_centroids {part: (3,)}
    scene.table_height (0.0); scene.model / scene.data (MuJoCo); scene.reset_robot(q7, width)
    scene.tcp_pose() (4,4); scene.arm_q() (7,); scene.warnings() -> list of mjtWarning names

Object families, their parts and the colour palette are disco_core.vocabulary's (BENCHMARK_FAMILIES
mug, bottle, hammer, fork; DISTRACTOR_FAMILIES box, can; FAMILY_PARTS; PALETTE), re-exported here as
FAMILIES, ALL_FAMILIES, PARTS and PALETTE (the same objects). Geoms are named
"obj<id>:<family>:<part>:<k>"; how each family is built: sim_bridge.objects.

Grasp trials (sim_bridge.trial; free-floating Franka Hand, 70 N, ~40 ms CPU per trial):

    runner = GraspTrialRunner(obj | [objs], target_id=None)   # compile once, reuse
    runner = GraspTrialRunner.from_scene(scene, target_id)    # current poses, others = obstacles
    r = runner.run(T_base_tcp (4,4), width (m), seed=0) -> TrialResult
        .success .held .lift_height .final_height (m) .parts_touched {"left": [..], "right": [..]}
        .approach_collision .collided_with ["table", "obj2:box"] .warnings [mjtWarning names]
    runner.run_many(T (N,4,4), widths (N,) | float, seeds=None, progress=False) -> list
    top_grasp(obj), handle_grasp(obj, from_side=True) -> (T_base_tcp, width) scripted grasps
    run_grasp_trial(obj, T, width, seed) / run_grasp_trials(obj, Ts, widths): one-off helpers

Pictures (sim_bridge.render): render_grasps(scene, cam, [(T, width), ...], colors) -> (H,W,3);
`disco sim-render`. Node: sim_bridge.node (docs/sim_bridge.md). Benchmark: `disco bench trial`.
"""
from .objects import ALL_FAMILIES, FAMILIES, PALETTE, PARTS, ObjectInstance, make_object  # noqa: F401
from .scene import GroundTruth, RGBDFrame, SceneSpec, SimScene, draw_objects, make_scene  # noqa: F401
