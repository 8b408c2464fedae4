# One consistent capture of the scene: fused cloud, segmented objects and the calibrated views.
std_msgs/Header header               # stamp: the time of the synchronised camera frames
sensor_msgs/PointCloud2 scene_cloud  # fused, cropped, table removed; base frame
ObjectArray objects
CameraView[] views
float64 table_height                 # z of the fitted table plane in the base frame, metres
