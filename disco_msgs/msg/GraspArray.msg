# Grasp candidates for one object, ranked best first.
std_msgs/Header header
GraspCandidate[] grasps
