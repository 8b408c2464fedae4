# executor node (disco_ros/nodes/executor.py): Pinocchio IK + coal collision + time parametrisation.
# Action names follow ros2_control's joint_trajectory_controller and the Franka gripper; a real
# franka_ros2 cell changes only these names. gripper_position_per_width: franka_gripper (and our
# sim_bridge) take GripperCommand.position per finger = width / 2 -> 0.5; a gripper controller that
# takes the gap itself -> 1.0.
executor:
  ros__parameters:
    arm_action: /panda_arm_controller/follow_joint_trajectory
    gripper_action: /panda_gripper/gripper_action
    joint_states_topic: /joint_states
    base_frame: panda_link0
    pregrasp_distance: 0.10        # m, backed off along the approach axis (TCP -z)
    lift_height: 0.10              # m, straight up after closing
    velocity_scale: 0.3            # fraction of the URDF joint velocity limits
    acceleration_scale: 0.3        # fraction of the Franka datasheet acceleration limits
    trajectory_dt: 0.05            # s between trajectory points
    time_parametrization: toppra   # toppra (time-optimal along each path, the toppra library) | trapezoid
    plan_reuse_tolerance: 0.001    # rad; an execute right after its plan_only, from this close, runs that plan
    collision_margin: 0.003        # m
    cloud_resolution: 0.005        # m, octree cell of the scene cloud
    workspace_min: [0.0, -0.7, 0.0]   # TCP safety box in panda_link0 (m)
    workspace_max: [0.9, 0.7, 0.9]
    # The executor's own table: a request's table_height can only raise it (effective = max(this,
    # request); a lower request is clamped and the response message says so). All limits here are
    # read-only at run time. Joint, velocity and acceleration limits: URDF + Franka datasheet.
    table_height: 0.0              # m, table top z in panda_link0 (sim: 0.0)
    table_margin: 0.0              # m, TCP >= table_height + table_margin (links/fingers: collision_margin)
    max_candidates: 64
    ik_restarts: 12
    gripper_max_effort: 70.0       # N (Franka Hand: 70 N continuous)
    gripper_position_per_width: 0.5
    empty_width: 0.004             # m; closed narrower = nothing held
    server_timeout: 5.0
    motion_timeout_margin: 10.0
    gripper_timeout: 10.0
    joint_state_timeout: 2.0
    goal_tolerance: 0.005          # rad per joint at each trajectory's end (0: controller default)
    goal_time_tolerance: 2.0       # s to settle after the end (0: controller default)
    seed: 0
    supervisor_node: /orchestrator  # an execution this node requested stops (arm held, gripper as it is) when its
                                    # process ends or it leaves the graph mid-motion (docs/cell.md); "": not watched
