# One 6-DoF grasp of the Franka Hand.
# pose is the TCP frame (panda_hand_tcp) in the base frame: z is the approach direction (from the
# hand toward the object), y the direction the fingers close along, x = y cross z.
geometry_msgs/PoseStamped pose
float64 width                  # finger opening before closing, metres
float64 score                  # higher is better; sampler-defined, comparable within one array
float64 keyframe_deviation     # D_key: distance of the constrained dims to the keyframe, metres
string part                    # part the grasp is expected to hold, "" if unknown
