# orchestrator node (disco_ros/nodes/orchestrator.py): the language goal, one stage after another.
orchestrator:
  ros__parameters:
    capture_service: /capture/capture
    reason_service: /keyframe_reasoner/reason
    sample_service: /grasp_sampler/sample_grasps
    execute_service: /executor/execute_grasp
    # every number here has a range the node declares (PARAMETER_RANGES): rclpy refuses a value outside
    # it, here at start-up and from `disco param set` later; max_num_samples and max_instruction_chars
    # are read-only (set them here)
    capture_timeout: 15.0       # s per stage; a stage past its timeout ends the goal with TIMEOUT
    reason_timeout: 60.0        # the first call may load the text embedder
    sample_timeout: 30.0
    execute_timeout: 120.0
    default_mode: disco         # none | vanilla | disco
    default_num_samples: 32     # grasps per sampling round (docs/diffusion.md, "Steps and samples")
    max_num_samples: 1024
    max_instruction_chars: 1000  # longer instructions answer INVALID_ARGUMENT
    include_images: true        # the openai reasoner needs the views; the offline one ignores them
    capture_max_age: 5.0        # s; frames older are stale (0: the capture node's default); stale/missing
                                # frames are retried until capture_timeout
    lift_height: 0.0            # 0: the executor's default
    max_candidates: 64          # candidates handed to the executor after selection (screened in ~1 ms, planned ~50 ms)
    selection_w_dkey: 0.5       # rank = score - w_dkey * D_key / 5 cm - w_approach * (1 + a_z) / 2
    selection_w_approach: 0.2
    keyframe_tolerance: 0.05    # m; best feasible grasp farther from the keyframe -> another round (docs/cell.md: why 5 cm)
    gamma_escalation: [1.0, 1.0]  # next gamma when the best feasible grasp is beyond keyframe_tolerance (stronger pull)
    gamma_relaxation: [0.001]     # next gamma when no candidate is feasible (weaker pull); new seed each round
    max_sample_rounds: 3          # sampling rounds per goal in all; a request gamma > 0 gets one round
    far_round_near_radius: 0.02       # m; r: where a stronger pull puts its samples (gamma 1: 83 % within 2 cm, the
                                      # default 0.1: 37 %; docs/cell.md "Speed"); at most keyframe_tolerance
    far_round_min_near_infeasible: 4  # k: skip the stronger-pull round once k distinct candidates within r were planned
                                      # and all infeasible (over the goal's rounds): it would only sample a spot already
                                      # shown infeasible. 4: if half the grasps there were feasible, 4 infeasible in a
                                      # row happen 6 % of the time (0.5^4; 2 would be 25 %); 0: never skip. Assumes the
                                      # executor's max_candidates is not below ours (it plans all we send)
    base_frame: panda_link0
