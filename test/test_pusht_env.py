"""Push-T (disco_lab.envs): the paper's start distribution on the real gym-pusht env, the
instruction-followed predicate on scripted paths, and the scripted expert on a fixed seed."""
import numpy as np
import pytest

pytest.importorskip("gym_pusht")
pytest.importorskip("pymunk")

from disco_lab.envs import pusht as pt  # noqa: E402
from disco_lab.envs import pusht_expert as ex  # noqa: E402


@pytest.fixture(scope="module")
def env():
    return pt.PushT()


def test_reset_draws_the_paper_start_distribution(env):
    starts = np.array([env.reset(s) for s in range(40)])
    gx, gy = pt.GOAL_POSE[:2]
    assert np.all(starts[:, 0] > gx) and np.all(starts[:, 1] < gy)            # pusher: target's top-right
    assert np.all(starts[:, 2] < gx) and np.all(starts[:, 3] > gy)            # block: its bottom-left (y down)
    assert np.all(np.abs(starts[:, :2] - pt.AGENT_START) <= pt.AGENT_JITTER)
    assert np.all(np.abs(starts[:, 2:4] - pt.BLOCK_START) <= pt.BLOCK_JITTER)
    assert starts[:, 4].std() > 1.0                                             # random rotation
    assert np.allclose(env.reset(7), env.reset(7))                              # a seed is one start
    assert env.coverage() < 0.95


def test_side_points_and_instructions():
    assert pt.side_point((100, 200), "left").tolist() == [0.0, 200.0]
    assert pt.side_point((100, 200), "top").tolist() == [100.0, 100.0]          # image y grows downward
    assert "TOP" in pt.instruction("top")
    with pytest.raises(ValueError, match="side"):
        pt.side_point((0, 0), "up")


def test_instruction_followed_on_scripted_paths():
    block = (200.0, 300.0)
    left = pt.side_point(block, "left")
    via_left = np.array([[380, 130], [250, 150], [120, 220], left + (5, 5), [120, 380], [150, 360]])
    contacts = [0, 0, 0, 0, 0, 3]
    assert pt.instruction_followed(via_left, contacts, block, "left")
    assert not pt.instruction_followed(via_left, contacts, block, "right")
    # the same path, but the push starts before the pusher reaches the side point: not followed
    assert not pt.instruction_followed(via_left, [0, 0, 2, 0, 0, 3], block, "left")
    assert not pt.instruction_followed(via_left, [1, 0, 0, 0, 0, 0], block, "left")
    # no contact at all: any pass counts (the push never started)
    assert pt.instruction_followed(via_left, [0] * 6, block, "left")


def test_expert_solves_a_fixed_seed_with_the_asked_detour(env):
    sim = pt.PushT()
    ep = ex.run_episode(env, sim, 2, "left")
    assert ep.success and ep.coverage > 0.95 and len(ep.actions) < pt.MAX_STEPS
    path = np.array([o[:2] for o in ep.obs])
    assert pt.instruction_followed(path, ep.contacts, ep.obs[0][2:4], "left")
    assert not pt.instruction_followed(path, ep.contacts, ep.obs[0][2:4], "right")
