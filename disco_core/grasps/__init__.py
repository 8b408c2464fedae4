"""Grasp representation, antipodal candidates, datasets and the diffusion grasp sampler.

- :mod:`.representation` object-centric normalised frame (centroid, PCA yaw, scale) and the 9-D
  grasp vector (3 translation + 6D rotation [approach z, closing y], Zhou et al. 2019) <-> 4x4
  T_base_tcp; the approach axis is dims 3:6 of the sample (approach keyframes).
- :mod:`.antipodal`      surface samples with normals from primitive shapes; antipodal pairs.
- :mod:`.dataset`        npz shards + manifest.json (resumable generation, train/held-out split).
- :mod:`.sampler`        GraspSampler: checkpoint -> grasps with none/vanilla/disco keyframes.
- :mod:`.screen`         HandSweepScreen: keep the samples whose open hand clears the observed cloud on its way in.
"""
