# One language-goal result for one input snapshot, as `disco replay` writes it (and a live cell may
# log it): stamped with the input snapshot's time, so nothing in a replayed bag is silently dropped:
# every input snapshot has a record, with error_code != 0 and the failing stage when it failed.
std_msgs/Header header         # stamp: time of the input snapshot's camera frames
uint32 snapshot_index          # 0-based index of the snapshot in the input bag
string instruction
int32 error_code               # disco_msgs/ErrorCode
string message
string stage                   # stage that failed ("" on success): read | capture | reason | sample
Object target
Keyframe[] keyframes
string reasoning
GraspArray grasps
