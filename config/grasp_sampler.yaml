# grasp_sampler node (disco_ros/nodes/grasp_sampler.py): diffusion grasps + DISCO inpainting.
grasp_sampler:
  ros__parameters:
    model_path: ""                 # "" = the package's models/grasp_diffusion
    goal_model_path: ""            # GoalDiff checkpoint (e.g. models/grasp_goaldiff) for mode goaldiff; "" = off
    device: cpu                    # cpu | cuda
    torch_threads: 1
    base_frame: panda_link0
    default_mode: disco            # none | vanilla | disco (request mode "" uses this)
    default_num_samples: 32        # disco eval steps: 32 keep the top-1 success of 64 (docs/diffusion.md), 30 % faster
    max_num_samples: 512
    max_gamma: 1.0e+6                # request gamma above this is INVALID_ARGUMENT (< 0 too; 0 = per-type default)
    max_cloud_points: 1000000      # object_cloud width*height above this is BAD_OBJECT_CLOUD
    bound: excess                  # excess (NLL above its minimum, default) | nll (Eq. 12 literally)
    center: sample                 # excess bound centred on the model's sample a~ (sample) or on mu (mean)
    gamma_position: 0.1            # knee of our gamma sweep (docs/diffusion.md); the paper uses 1e-2
    gamma_velocity: 0.001          # 1e-3 for velocities
    gamma_joint: 0.012345679       # 3^-4 for joint values
    gamma_approach: 1.0            # TYPE_APPROACH keyframes on the approach axis (disco eval approach, docs/diffusion.md)
    sample_steps: 0                # 0 = all diffusion steps; fewer = strided (DDIM-style, eta 1)
    noise_known: true              # Eq. 9 noise on the known part
    table_height: 0.0
    table_clearance: 0.013         # TCP z >= table_height + clearance (exact, last reverse steps): the
                                   # fingertips reach 9.5 mm past the TCP along a vertical approach, and
                                   # the executor keeps 3 mm (collision_margin) between them and the table
    use_table_constraint: true
    workspace: [0.25, 0.80, -0.40, 0.40, 0.0, 0.50]
    use_workspace_constraint: false
    min_points: 32
