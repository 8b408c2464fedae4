"""Diffusion policies (Chi et al. 2023 design) over action sequences, steered by keyframe inpainting.

- :mod:`.normalize`         per-dimension min-max normalisation of observations and actions to [-1, 1].
- :mod:`.diffusion_policy`  PolicyConfig, EMA weights, DiffusionPolicy (observation history of
                            ``n_obs`` steps -> ``horizon`` actions, ``n_action`` executed), ObsHistory.

The diffusion schedule and the sampling loop are the grasp model's (:mod:`disco_core.diffusion`);
only the denoiser differs (:class:`disco_core.diffusion.temporal_unet.TemporalUnet`).
"""
from .diffusion_policy import DiffusionPolicy, ObsHistory, PolicyConfig  # noqa: F401
from .normalize import Normalizer  # noqa: F401
