# Published by the orchestrator on ~/status whenever its state changes.
std_msgs/Header header
string state                # "idle" | "capture" | "reason" | "sample" | "select" | "execute" | "done" | "error"
string instruction
int32 error_code
string message
