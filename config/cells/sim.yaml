# The simulated DISCO cell: MuJoCo sim bridge + the five DISCO nodes.
# Read by `disco up sim` (each node its own rclpy process on Fast DDS) and by
# `ros2 launch disco_ros sim.launch.py` (launch_ros Node actions); format in disco_ros/cell.py.
# Parameter files config/<node>.yaml belong to each node's author; this file only names them.
cell: sim
description: MuJoCo Panda cell with three simulated RGB-D cameras, offline reasoner, committed checkpoint
env:
  MUJOCO_GL: ${MUJOCO_GL:-egl}              # headless rendering for the simulated cameras
  PYOPENGL_PLATFORM: ${PYOPENGL_PLATFORM:-egl}

defaults:
  respawn: true         # a node that dies comes back (the orchestrator's stage timeouts cover the gap)
  respawn_delay: 2.0
  parameters:
    use_sim_time: true  # header stamps and timeouts follow the simulator's /clock

nodes:
  - name: sim_bridge
    executable: sim_bridge
    params: [config/sim_bridge.yaml]
    parameters:
      use_sim_time: false   # it is the clock: it publishes /clock from the simulation

  - name: capture
    executable: capture
    params: [config/capture.yaml]

  - name: keyframe_reasoner
    executable: keyframe_reasoner
    params: [config/keyframe_reasoner.yaml]

  - name: grasp_sampler
    executable: grasp_sampler
    params: [config/grasp_sampler.yaml]

  - name: executor
    executable: executor
    params: [config/executor.yaml]

  - name: orchestrator
    executable: orchestrator
    params: [config/orchestrator.yaml]

  - name: console          # operator console (browser, :8080) and Foxglove live view (:8765), docs/console.md
    executable: console
    params: [config/console.yaml]
