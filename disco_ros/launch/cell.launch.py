"""ros2 launch disco_ros cell.launch.py - the real cell (franka_ros2 + RealSense drivers run apart).

The nodes, parameter files, remaps and respawn come from config/cells/real.yaml, the same
description `disco up real` reads; `cell:=<name or path>` picks another one.
"""
from disco_ros.cell import launch_description


def generate_launch_description():
    return launch_description("real")
