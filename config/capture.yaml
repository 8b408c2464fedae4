# capture node (disco_ros/nodes/capture.py): realsense2_camera topic layout, fusion and segmentation.
capture:
  ros__parameters:
    cameras: [front, left, top]
    color_topic: /{camera}/color/image_raw
    depth_topic: /{camera}/aligned_depth_to_color/image_raw
    info_topic: /{camera}/color/camera_info
    base_frame: panda_link0
    sync_slop: 0.05          # s: max spread of the stamps of one synchronised set
    max_age: 2.0             # s: frames older than this are stale (Capture.max_age overrides)
    age_from: receipt        # receipt: wall time since arrival (no shared clock needed); stamp: header vs node clock
    clock_jump_threshold: 1.0  # s: node clock or a stream's stamps this far back (sim restart, bag loop) empties the buffers
    max_future_stamp: 1.0    # s: frames stamped further ahead of the node clock are dropped and counted (0: off, e.g. unsynced camera clocks)
    scene_reset_topic: /sim_bridge/scene_reset  # std_msgs/Header: frames stamped before it are stale ("" = none)
    scene_reset_window: 5.0  # s: a reset stamped further ahead of the node clock is ignored and logged (a spoof
                             # stamped in the future would otherwise hold every frame back as stale)
    # The cameras' extrinsics: the cell's calibration (docs/perception.md "Trust"), loaded at start-up; a
    # /tf_static that disagrees beyond the tolerances is ignored and logged once per publisher and frame.
    # A calibration change is a restart with a new file or `~/reload_calibration` (std_srvs/Trigger).
    calibration_file: config/calibration/sim.yaml   # a real cell: its own hand-eye calibration; "" = trust /tf_static
    calibration_tolerance: 0.005            # m
    calibration_rotation_tolerance: 0.01    # rad
    self_filter: true        # drop the points on the robot (URDF collision geometry at /joint_states) before segmentation
    self_filter_padding: 0.01  # m around every link, the hand and the fingers
    joint_states_topic: /joint_states
    depth_scale: 0.001       # m per depth unit (16UC1 mm)
    stride: 2                # back-project every 2nd pixel (the voxel grid is coarser anyway)
    voxel_size: 0.004
    box_min: [0.20, -0.45, -0.03]   # workspace crop in panda_link0 (kept below z=0 so RANSAC sees the table)
    box_max: [0.85, 0.45, 0.50]
    view_box_min: [0.30, -0.32, 0.0] # region each view's ROI shows the reasoner
    view_box_max: [0.78, 0.32, 0.28]
    outlier_neighbors: 16
    outlier_std: 2.5
    plane_distance: 0.006
    table_clearance: 0.006
    cluster_eps: 0.0095
    min_object_points: 40
    plane_sample: 6000       # RANSAC on at most this many low points (0: all); the plane is reused while no camera moves
    fuse_parts: true         # one object, one segment: fuse a floating handle bar / a split fork into its object
    fuse_gap: 0.035          # m: parts farther apart than this are separate objects
    support_gap: 0.015       # m: a cluster whose bottom is this far above the table rests on nothing (a part, never an object)
    label_objects: true      # fill Object.label from the cloud's geometry
