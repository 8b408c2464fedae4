# console node (disco_ros/nodes/console.py): the operator console in the browser and the Foxglove
# live view (docs/console.md). Everything here is read once at start.
console:
  ros__parameters:
    http_enabled: true
    http_host: 127.0.0.1        # this machine only; any other address needs the token (below)
    http_port: 8080
    token_env: DISCO_CONSOLE_TOKEN   # the token's environment variable (first), ...
    token_file: ""                   # ... or a file whose first line is the token (>= 16 characters)
    max_event_hz: 5.0           # state pushes per browser per second at most (latest state only)
    jpeg_quality: 75
    foxglove_enabled: true      # false: no Foxglove WebSocket server
    foxglove_host: 127.0.0.1    # the Foxglove protocol has no token: other addresses need foxglove_allow_remote
    foxglove_allow_remote: false
    foxglove_port: 8765
    foxglove_backlog: 32        # messages queued per Foxglove client; the oldest is dropped when full
    foxglove_max_bytes: 4000000 # a larger message is dropped (a 640x480 rgb8 image is 0.92 MB)
    foxglove_topics:            # TOPIC TYPE MAX_HZ ({camera}: each of `cameras`); forwarded while subscribed
      - "/{camera}/color/image_raw sensor_msgs/msg/Image 2.0"
      - "/capture/scene_cloud sensor_msgs/msg/PointCloud2 1.0"
      - "/tf tf2_msgs/msg/TFMessage 10.0"
      - "/tf_static tf2_msgs/msg/TFMessage 0"
      - "/joint_states sensor_msgs/msg/JointState 10.0"
      - "/disco/markers visualization_msgs/msg/MarkerArray 5.0"
      - "/disco/status disco_msgs/msg/CellStatus 0"
    cameras: [front, left, top]
    color_topic: /{camera}/color/image_raw
    info_topic: /{camera}/color/camera_info
    goal_action: /disco/language_grasp
    goal_service: /disco/language_grasp
    stop_service: /disco/stop
    goal_timeout: 300.0         # s; a Foxglove service call waits this long for the goal's answer
    goal_seed: -1               # seed of the console's goals (< 0: random)
    markers_topic: /disco/markers
    status_topic: /disco/status
    tf_static_topic: /tf_static
    base_frame: panda_link0
    expected_nodes: [capture, keyframe_reasoner, grasp_sampler, executor, orchestrator]
    history_size: 10
    max_instruction_chars: 1000
