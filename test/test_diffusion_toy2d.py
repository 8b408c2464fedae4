"""The 2-D toy policy: temporal mask, keyframe switching, and disco vs vanilla toward an unseen keyframe."""
import numpy as np
import torch

from disco_core import toy2d as T

torch.set_num_threads(1)


def test_temporal_mask():
    cfg = T.ToyConfig()
    m = T.temporal_mask(cfg).reshape(cfg.T_p, 2)
    free = cfg.T_o + cfg.T_a - 1
    assert not m[:free].any() and m[free:].all()


def test_toy_policy_steered_by_unseen_keyframes():
    pol = T.train_policy(iters=1200, seed=0)
    none = [T.rollout(pol, [], mode="none", seed=s) for s in range(4)]
    assert all(r.reached_goal and not r.collided for r in none)     # the policy itself works
    for name, kf in T.KEYFRAMES.items():
        disco = [T.rollout(pol, [kf, tuple(T.GOAL)], mode="disco", gamma=1.0, seed=s) for s in range(4)]
        van = [T.rollout(pol, [kf, tuple(T.GOAL)], mode="vanilla", seed=s) for s in range(4)]
        # disco follows the keyframe's side and still completes the task
        sides = [np.sign(r.path[np.argmin(abs(r.path[:, 0])), 1]) == np.sign(kf[1]) for r in disco]
        assert sum(sides) >= 3, name
        assert sum(r.reached_goal and not r.collided for r in disco) >= 3, name
        # keyframe switching happened (first keyframe reached/stalled, then the goal keyframe)
        assert all(len(r.switches) >= 1 for r in disco)
        # vanilla is pulled closer to the out-of-distribution keyframe than disco
        assert np.mean([r.keyframe_dist[0] for r in van]) < np.mean([r.keyframe_dist[0] for r in disco])
