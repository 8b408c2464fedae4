"""ros2 launch disco_ros sim.launch.py - the simulated cell (sim_bridge + the DISCO nodes).

The nodes, parameter files, remaps and respawn come from config/cells/sim.yaml, the same
description `disco up sim` reads; `cell:=<name or path>` picks another one.
"""
from disco_ros.cell import launch_description


def generate_launch_description():
    return launch_description("sim")
