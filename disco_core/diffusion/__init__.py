"""DDPM over small action vectors (grasps, toy trajectories) with per-step mu/Sigma for inpainting.

- :mod:`.schedule`  beta/alpha_bar schedules, strided (DDIM / fewer-step) step lists.
- :mod:`.model`     PointNet-style cloud encoder and a FiLM-MLP epsilon denoiser.
- :mod:`.sampling`  reverse chain that exposes mu_theta, Sigma_theta and a~ at every step and
                    calls a step hook (the inpainting of :mod:`disco_core.inpainting`).
- :mod:`.training`  epsilon-prediction loss and a small training loop.
"""
from .schedule import Schedule  # noqa: F401
from .sampling import sample, SampleOutput  # noqa: F401
