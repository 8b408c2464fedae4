# sim_bridge: the MuJoCo Franka cell (sim_bridge/node.py). ROS 2 params-file layout.
sim_bridge:
  ros__parameters:
    seed: 0                     # scene seed (objects, poses, colours, depth-noise stream)
    scene_spec: ""              # JSON/YAML SceneSpec, e.g. '{"families": ["mug"], "num_objects": 3}'; "" = 1 random object
    cameras: [front, left, top]
    camera_rate: 2.0            # Hz of sim time (each frame renders rgb + depth (+ seg for noise) of every camera)
    depth_noise: true           # RealSense D435-like depth artefacts
    joint_state_rate: 50.0      # Hz of sim time for /joint_states, /tf, /clock
    realtime: true              # false = as fast as possible (~/set_rate switches at run time)
    rate: 1.0                   # real-time factor when realtime
    arm_action: /panda_arm_controller/follow_joint_trajectory
    gripper_action: /panda_gripper/gripper_action
    goal_tolerance: 0.0005      # rad per joint, unless the goal gives goal_tolerance
    goal_time_tolerance: 1.0    # s after the trajectory's end to reach the tolerance
