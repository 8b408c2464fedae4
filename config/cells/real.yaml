# The real DISCO cell: Franka Panda driven by franka_ros2, three Intel RealSense cameras.
# No sim_bridge: the robot, gripper and cameras come from their own drivers, started separately:
#
#   ros2 launch franka_bringup franka.launch.py robot_ip:=<fci-ip> arm_id:=panda   (arm + gripper)
#   ros2 launch realsense2_camera rs_launch.py camera_namespace:=camera camera_name:=front \
#        serial_no:="'<serial>'" align_depth.enable:=true                        (once per camera:
#                                                                                 front, left, top)
#
# realsense2_camera (4.x) publishes /<camera_namespace>/<camera_name>/color/image_raw,
# .../aligned_depth_to_color/image_raw, .../color/camera_info, with frames
# <camera_name>_color_optical_frame; the remaps below map our /<cam>/... names onto them.
# The camera extrinsics (<cam>_color_optical_frame relative to panda_link0, on /tf_static) come
# from your hand-eye calibration (e.g. a static_transform_publisher per camera).
#
# franka_ros2 with arm_id panda serves /panda_arm_controller/follow_joint_trajectory
# (joint_trajectory_controller) and /panda_gripper/gripper_action (franka_gripper's GripperCommand
# action). ROS 2 Jazzy does not remap action names (rcl applies -r to topics and services only),
# so they are executor parameters, set below (for an FR3: /fr3_arm_controller/... and
# /fr3_gripper/gripper_action).
#
# Read by `disco up real` and `ros2 launch disco_ros cell.launch.py`; format in disco_ros/cell.py.
cell: real
description: Franka Panda (franka_ros2, arm_id panda) with three RealSense D4xx cameras

defaults:
  respawn: true
  respawn_delay: 2.0

nodes:
  - name: capture
    executable: capture
    params: [config/capture.yaml]
    parameters:
      # the site's hand-eye calibration, written at commissioning (layout: disco_core/perception/calibration.py);
      # capture refuses any /tf_static that disagrees with it (docs/perception.md)
      calibration_file: config/calibration/real.yaml
    remaps:
      /front/color/image_raw: /camera/front/color/image_raw
      /front/aligned_depth_to_color/image_raw: /camera/front/aligned_depth_to_color/image_raw
      /front/color/camera_info: /camera/front/color/camera_info
      /left/color/image_raw: /camera/left/color/image_raw
      /left/aligned_depth_to_color/image_raw: /camera/left/aligned_depth_to_color/image_raw
      /left/color/camera_info: /camera/left/color/camera_info
      /top/color/image_raw: /camera/top/color/image_raw
      /top/aligned_depth_to_color/image_raw: /camera/top/aligned_depth_to_color/image_raw
      /top/color/camera_info: /camera/top/color/camera_info

  - name: keyframe_reasoner
    executable: keyframe_reasoner
    params: [config/keyframe_reasoner.yaml]

  - name: grasp_sampler
    executable: grasp_sampler
    params: [config/grasp_sampler.yaml]

  - name: executor
    executable: executor
    params: [config/executor.yaml]
    respawn: false        # never restart motion on a real robot behind the operator's back
    parameters:           # franka_ros2 names (arm_id panda)
      arm_action: /panda_arm_controller/follow_joint_trajectory
      gripper_action: /panda_gripper/gripper_action
    # /joint_states needs no remap: franka_bringup merges arm and finger joints there
    # (joint_state_publisher over franka/joint_states and panda_gripper/joint_states)

  - name: orchestrator
    executable: orchestrator
    params: [config/orchestrator.yaml]

  - name: console          # operator console (browser, :8080) and Foxglove live view (:8765), docs/console.md
    executable: console
    params: [config/console.yaml]
