"""disco_core: DISCO's algorithms as a small library with no middleware imports.

Perception (clouds, calibration), language-to-keyframe reasoning, the grasp diffusion model with
constrained inpainting, and Panda kinematics. Nothing here imports rclpy, ROS messages or disco_ros.
"""
