"""Thin ROS nodes: parse messages, call disco_core, publish. One module per node."""
