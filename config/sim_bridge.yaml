# sim_bridge: the MuJoCo Franka cell (sim_bridge/node.py). ROS 2 params-file layout.
sim_bridge:
  ros__parameters:
    seed: 0                     # scene seed (objects, poses, colours, depth-noise stream)
    scene_spec: ""              # JSON/YAML SceneSpec, e.g. '{"families": ["mug"], "num_objects": 3}'; "" = 1 random object
    cameras: [front, left, top]
    camera_rate: 2.0            # Hz of sim time (each frame renders rgb + depth (+ seg for noise) of every camera)
    depth_noise: true           # RealSense D435-like depth artefacts
    joint_state_rate: 50.0      # Hz of sim time for /joint_states, /tf
    clock_rate: 10.0            # Hz of sim time for /clock: every use_sim_time rclpy node wakes up for each
                                # one (~4 ms of Python each); at 50 Hz the idle cell used both cores
    tf_rate: 10.0               # Hz of sim time for the Panda links' /tf (display only; capture reads the
                                # cameras from /tf_static and pays for every /tf message it receives)
    realtime: true              # false = as fast as possible (~/set_rate switches at run time)
    rate: 1.0                   # real-time factor when realtime
    arm_action: /panda_arm_controller/follow_joint_trajectory
    gripper_action: /panda_gripper/gripper_action
    action_result_timeout: 30.0 # s the arm and gripper action servers keep a finished goal (its request,
                                # trajectory and all, and its result) for a late get_result; rclpy's
                                # default, 900 s, held every trajectory of the last 15 minutes: sim_bridge
                                # grew 36 MB over a 200-goal soak, flat once goals expired
    goal_tolerance: 0.0005      # rad per joint, unless the goal gives goal_tolerance
    goal_time_tolerance: 1.0    # s after the trajectory's end to reach the tolerance
    # Controller-side limits (the second check behind the executor's, like a real robot's), on
    # every FollowJointTrajectory goal from anyone, as it will be interpolated, before the arm
    # moves: joint positions, velocities and accelerations exactly on every segment (URDF position
    # limits, URDF velocity x velocity_scale, Franka datasheet acceleration x acceleration_scale:
    # disco_core.kinematics.SafetyLimits.for_panda); the TCP every check_step s inside the box and
    # >= table_height + table_margin; every link and the hand (the executor's coal geometry) at
    # least arm_clearance from the table and inside the link box, swept by conservative advancement
    # (sim_bridge.controller.check_arm_clearance). A goal that fails is refused with INVALID_GOAL
    # and an error_string naming the point or time, the joint or link and the value or distance.
    workspace_min: [-0.3, -0.85, -0.05]  # m, TCP box in panda_link0 (encloses the executor's)
    workspace_max: [1.0, 0.85, 1.2]
    table_height: 0.0           # m, table top z in panda_link0 (the sim table)
    table_margin: 0.0           # m, TCP must stay >= table_height + table_margin
    check_step: 0.01            # s of trajectory time between interpolated TCP checks
    velocity_scale: 1.0         # (0, 1]: the controller allows the full limits; the executor plans at 0.3
    acceleration_scale: 1.0     # of them, and its 50 ms knots as interpolated here reach 0.30 of the
                                # velocity and 0.36 of the acceleration limits (tools/bench_controller_check.py)
    arm_clearance: 0.0          # m, least distance of any link / the hand to the table and the link box
    # The box every link and the hand stay inside. Not the TCP box: the executor bounds only its
    # TCP, and its plans swing the elbow behind the base (link3 at x -0.32 m in one). Every one of
    # 10 106 random configurations with the TCP in the executor's box and the arm clear of the table
    # keeps its links within x -0.405..0.949, |y| <= 0.854, z <= 1.16 m; this box leaves ~0.1 m
    # beyond that (test_controller_whole_arm.py checks it on other configurations).
    link_box_min: [-0.5, -0.95, -0.05]
    link_box_max: [1.05, 0.95, 1.3]
