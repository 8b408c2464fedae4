# Simulator ground truth of one object: for evaluation only, never read by the pipeline.
uint32 id
string family                  # "mug" | "bottle" | "hammer" | "fork" | "box" | "can"
string color
geometry_msgs/Pose pose        # body frame in the base frame
float64 mass
string[] part_names
geometry_msgs/Point[] part_centroids   # base frame, one per part_names entry
