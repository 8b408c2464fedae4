# One segmented object on the table, in the base frame.
uint32 id                      # capture-assigned id, stable within one snapshot
string label                   # category if known ("mug", "bottle", ...); "" when unknown
string color                   # palette colour name estimated from the pixels ("red", "blue", ...)
geometry_msgs/Point centroid   # metres
geometry_msgs/Pose box_pose    # oriented bounding box centre and orientation
geometry_msgs/Vector3 box_size # oriented bounding box extents, metres
uint32 num_points
sensor_msgs/PointCloud2 cloud  # the object's points (x, y, z float32 and rgb)
