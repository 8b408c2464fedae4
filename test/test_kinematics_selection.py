"""Candidate selection (disco_core.selection) and marker geometry (disco_core.markers)."""
import numpy as np
import pytest

from disco_core.markers import gripper_outline
from disco_core.selection import SelectionConfig, select_candidates


def pose(x, y, z, approach=(0, 0, -1.0)):
    a = np.asarray(approach, float)
    a /= np.linalg.norm(a)
    yv = np.cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else np.cross(a, [0, 1.0, 0])
    yv /= np.linalg.norm(yv)
    T = np.eye(4)
    T[:3, :3] = np.c_[np.cross(yv, a), yv, a]
    T[:3, 3] = [x, y, z]
    return T


def test_filters_name_each_reason():
    T = np.stack([pose(0.5, 0, 0.1), pose(0.5, 0, 0.1, (0, 0, 1)), pose(1.5, 0, 0.1), pose(0.5, 0, -0.05),
                  pose(0.6, 0.1, 0.1), pose(0.5, 0, 0.1)])
    T[4, 0, 3] = np.nan
    W = np.array([0.04, 0.04, 0.04, 0.04, 0.04, 0.2])
    sel = select_candidates(T, W, np.ones(6), np.zeros(6), 0.0)
    assert sel.order == [0]
    assert sel.rejected == {1: "approach from below", 2: "outside workspace", 3: "below table",
                            4: "non-finite", 5: "width outside stroke"}
    assert "5 " not in sel.summary() and "rejected" in sel.summary()


def test_rank_prefers_score_then_keyframe_then_top_approach():
    T = np.stack([pose(0.5, 0, 0.1), pose(0.55, 0, 0.1), pose(0.6, 0, 0.1, (1, 0, 0)), pose(0.45, 0, 0.1)])
    sc = np.array([0.1, 0.9, 0.9, 0.9])
    dk = np.array([0.0, 0.0, 0.0, 0.04])
    sel = select_candidates(T, np.full(4, 0.04), sc, dk, 0.0)
    assert sel.order[0] == 1          # best score, on the keyframe, from the top
    assert sel.order.index(2) < sel.order.index(3)   # side approach costs less than 4 cm off the keyframe
    # with no keyframe weight the deviating top grasp beats the side one
    sel2 = select_candidates(T, np.full(4, 0.04), sc, dk, 0.0, SelectionConfig(w_dkey=0.0))
    assert sel2.order.index(3) < sel2.order.index(2)


def test_duplicates_merged_including_hand_symmetry_and_cap():
    a = pose(0.5, 0, 0.1)
    b = a.copy()
    b[:3, :3] = a[:3, :3] @ np.diag([-1.0, -1.0, 1.0])   # same grasp turned 180 deg about approach
    b[0, 3] += 0.003
    c = pose(0.5, 0.05, 0.1)
    sel = select_candidates(np.stack([a, b, c]), np.full(3, 0.04), np.array([1.0, 0.9, 0.8]), None, 0.0)
    assert sel.order == [0, 2] and sel.rejected[1] == "duplicate"
    many = np.stack([pose(0.3 + 0.02 * i, 0, 0.1) for i in range(30)])
    sel = select_candidates(many, np.full(30, 0.04), np.linspace(1, 0, 30), None, 0.0, SelectionConfig(max_candidates=5))
    assert sel.order == [0, 1, 2, 3, 4]


def test_gripper_outline_fingers_at_width_along_closing_axis():
    T = pose(0.5, 0.1, 0.2)
    segs = gripper_outline(T, 0.06)
    tips = segs[:2, 0]
    assert np.isclose(np.linalg.norm(tips[0] - tips[1]), 0.06)
    assert np.allclose((tips[1] - tips[0]) / 0.06, T[:3, 1])
    # the palm is behind the TCP, against the approach direction
    assert np.dot(segs[2].mean(0) - T[:3, 3], T[:3, 2]) < 0


def test_resample_policy_escalates_when_far_and_relaxes_when_infeasible():
    from disco_core.selection import ResamplePolicy

    p = ResamplePolicy(escalation=[1.0, 2.0], relaxation=[1e-3], max_rounds=3)
    assert p.first() == 0.0
    assert p.next("far") == 1.0                 # feasible but far: pull harder
    assert p.next("infeasible") == 1e-3         # nothing feasible: let the model back in
    assert p.next("far") is None                # three rounds in all
    p = ResamplePolicy(escalation=[1.0], relaxation=[1e-3], max_rounds=5)
    p.first()
    assert p.next("infeasible") == 1e-3
    assert p.next("infeasible") is None         # relaxation list used up
    assert p.next("far") == 1.0
    p = ResamplePolicy(escalation=[1.0], relaxation=[1e-3])
    assert p.first(request_gamma=0.3) == 0.3    # an explicit gamma is the only round
    assert p.next("far") is None and p.next("infeasible") is None
    with pytest.raises(ValueError):
        ResamplePolicy().next("bad")
    p = ResamplePolicy(escalation=[1.0], relaxation=[1e-3])
    p.first()
    assert p.next("far") == 1.0
    assert p.next("infeasible", have_feasible=True) is None   # the round-1 grasp in hand is kept



def test_resample_policy_skips_the_far_round_when_the_near_candidates_were_all_infeasible():
    """The mug's case: many candidates within near_radius of the keyframe, every one planned and
    infeasible, the feasible grasp in hand beyond the tolerance. A stronger pull would only add more
    grasps there."""
    from disco_core.selection import ResamplePolicy

    p = ResamplePolicy(escalation=[1.0, 1.0], relaxation=[1e-3], max_rounds=3, min_near_infeasible=6)
    p.first()
    assert p.next("far", near_infeasible=9) is None
    assert p.reason.startswith(ResamplePolicy.REASON_NEAR_INFEASIBLE) and "9 candidates within 2.0 cm" in p.reason, \
        p.reason
    # exactly k is enough; the evidence adds up over the goal's rounds (same keyframe, same scene)
    p = ResamplePolicy(escalation=[1.0, 1.0], relaxation=[1e-3], max_rounds=3, min_near_infeasible=6)
    p.first()
    assert p.next("far", near_infeasible=4) == 1.0
    assert p.next("far", near_infeasible=2) is None and p.near_infeasible == 6, p.reason
    # an infeasible round's near candidates count as well (they were all planned)
    p = ResamplePolicy(escalation=[1.0], relaxation=[1e-3], max_rounds=3, min_near_infeasible=6)
    p.first()
    assert p.next("infeasible", near_infeasible=7) == 1e-3          # the skip is for "far" rounds only
    assert p.next("far") is None and p.reason.startswith(ResamplePolicy.REASON_NEAR_INFEASIBLE), p.reason


def test_resample_policy_still_runs_the_far_round_when_near_candidates_were_few_or_untried():
    """The hammer's and bottle's case (the second round found 8.8 -> 0.0 cm, 5.3 -> 1.6 cm): few or
    no candidates within near_radius (the bottle's lay 2-5 cm away: the caller counts none), or
    some of them never planned, is no evidence."""
    from disco_core.selection import ResamplePolicy

    def fresh(k=6):
        p = ResamplePolicy(escalation=[1.0, 1.0], relaxation=[1e-3], max_rounds=3, min_near_infeasible=k)
        p.first()
        return p

    p = fresh()
    assert p.next("far") == 1.0                                   # none near the keyframe
    assert p.reason.startswith(ResamplePolicy.REASON_STRONGER), p.reason
    assert fresh().next("far", near_infeasible=5) == 1.0          # fewer than k
    assert fresh().next("far", near_infeasible=20, near_untried=1) == 1.0   # one never planned
    assert fresh(k=0).next("far", near_infeasible=50) == 1.0     # 0: the skip is off
    p = fresh()
    p.next("far", near_infeasible=5)
    p.first()                                                     # a new goal starts from zero
    assert p.near_infeasible == 0 and p.next("far", near_infeasible=5) == 1.0
    # the other reasons still come first and are named
    p = ResamplePolicy(escalation=[1.0], relaxation=[], max_rounds=2, min_near_infeasible=6)
    p.first()
    assert p.next("far") == 1.0
    assert p.next("far", near_infeasible=30) is None and p.reason.startswith(ResamplePolicy.REASON_ROUNDS)
    with pytest.raises(ValueError):
        fresh().next("far", near_infeasible=-1)
    with pytest.raises(ValueError):
        ResamplePolicy(min_near_infeasible=-1)

def test_grasps_that_would_close_on_an_excluded_object_are_rejected():
    import numpy as np

    from disco_core.selection import contact_objects, select_candidates

    mug = np.random.default_rng(0).normal([0.5, 0.0, 0.05], 0.01, (100, 3))
    bottle = np.random.default_rng(1).normal([0.5, 0.2, 0.08], 0.01, (100, 3))
    T = np.tile(np.eye(4), (3, 1, 1))
    T[:, :3, :3] = np.diag([1.0, -1.0, -1.0])        # approach straight down
    T[0, :3, 3], T[1, :3, 3], T[2, :3, 3] = [0.5, 0.0, 0.05], [0.5, 0.2, 0.08], [0.3, -0.3, 0.05]
    who = contact_objects(T, [mug, bottle])
    assert who.tolist() == [0, 1, -1]
    sel = select_candidates(T, np.full(3, 0.04), np.array([3.0, 2.0, 1.0]), excluded=who == 0)
    assert sel.rejected[0] == "on an excluded object" and sel.order[0] == 1
