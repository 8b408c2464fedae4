# One calibrated view of the paper's multi-view prompt (front, left or top).
# Normalised view coordinates (u, v) run from the bottom-left (0, 0) to the top-right (1, 1) of the
# region of interest `roi` of `image` (the paper's prompt convention). A normalised point maps to a
# pixel as col = roi.x_offset + u * roi.width, row = roi.y_offset + (1 - v) * roi.height, and a
# pixel plus depth maps to the base frame through camera_info and camera_pose.
string name                          # "front" | "left" | "top"
sensor_msgs/Image image              # rgb8 colour
sensor_msgs/Image depth              # 16UC1 millimetres, aligned to colour
sensor_msgs/CameraInfo camera_info
geometry_msgs/PoseStamped camera_pose  # optical frame in the base frame
sensor_msgs/RegionOfInterest roi     # crop shown to the reasoner
