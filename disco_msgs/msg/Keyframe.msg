# A coarse 3D keyframe that steers the grasp diffusion (DISCO, Sec. "Keyframe Generation").
# Keyframes are guides, not exact grasp points: the sampler pulls its samples toward them only as
# far as the bound gamma allows (Eqs. 11-12).

uint8 TYPE_POSITION=0      # end-effector (TCP) position; gamma default 1e-2
uint8 TYPE_VELOCITY=1      # end-effector velocity; gamma default 1e-3
uint8 TYPE_JOINT=2         # joint values
uint8 TYPE_APPROACH=3      # approach direction of the TCP (its z axis), in `direction`; position unused

std_msgs/Header header     # frame_id is the robot base frame (REP 105: panda_link0 / base_link)
uint8 type                 # selects the gamma that applies (see the sampler's parameters)
geometry_msgs/Point position   # metres in header.frame_id
bool[3] axis_mask          # which of x, y, z this keyframe constrains (true = constrained)
string part                # object part it points at ("handle", "rim", "head", ...), may be empty
string description         # the key step it comes from, in words
geometry_msgs/Vector3 direction  # TYPE_APPROACH: unit vector in header.frame_id, the way the hand moves
                                 # in ("from the top" = 0 0 -1); ignored by the other types
