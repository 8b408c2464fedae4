"""disco_core.selection.resample_rounds: the orchestrator's sampling rounds, without ROS.

Hand-built sample(...) / plan(...) callables stand in for the sampler and the executor: each
round's candidates are a list of keyframe deviations (m), and a stand-in executor finds feasible
exactly the candidates farther than `infeasible_within` from the keyframe (or none at all).
"""
import math

import pytest

from disco_core.selection import (ResamplePolicy, RoundCandidates, RoundPlan, resample_rounds,
                                  round_seed)

TOL = 0.05


class Cell:
    """Stand-in sampler + executor. rounds[k]: round k's ranked deviations; infeasible: a
    deviation -> infeasible? predicate (default: nothing is feasible within 5 cm)."""

    def __init__(self, rounds, infeasible=lambda d: d <= 0.05):
        self.rounds, self.infeasible = list(rounds), infeasible
        self.gammas, self.plans = [], []

    def sample(self, round_index, gamma):
        assert round_index == len(self.gammas)
        self.gammas.append(gamma)
        return RoundCandidates(list(self.rounds[round_index]), payload=f"round {round_index}")

    def plan(self, cands, indices, within_tolerance):
        self.plans.append((cands.payload, list(indices), within_tolerance))
        for pos, k in enumerate(indices):
            d = cands.deviations[k]
            if not self.infeasible(d):
                return RoundPlan(True, pos, d, f"candidate {k} feasible", payload=(cands.payload, k))
        return RoundPlan(False, message=f"none of {len(indices)} candidates is feasible")


def _policy(**kw):
    kw = dict(escalation=[1.0, 2.0], relaxation=[1e-3], max_rounds=3, min_near_infeasible=4,
              near_radius=0.02) | kw
    return ResamplePolicy(**kw)


def _run(cell, policy, request_gamma=0.0, tolerance=TOL):
    lines = []
    out = resample_rounds(policy, cell.sample, cell.plan, request_gamma, tolerance, log=lines.append)
    return out, lines


def test_a_feasible_grasp_within_the_tolerance_ends_the_search_in_one_round():
    cell = Cell([[0.08, 0.01, 0.09]], infeasible=lambda d: False)
    out, lines = _run(cell, _policy())
    assert cell.gammas == [0.0] and out.rounds == 1 and lines == []
    # the first feasible one is 8 cm away, the untried 1 cm one is planned alone: it wins
    assert cell.plans == [("round 0", [0, 1, 2], False), ("round 0", [1], True)]
    assert out.found and out.indices == [1] and out.plan.chosen == 0 and out.plan.deviation == 0.01
    assert out.plan.payload == ("round 0", 1) and out.candidates.payload == "round 0"


def test_no_feasible_grasp_triggers_the_weaker_round():
    cell = Cell([[0.01, 0.02], [0.03, 0.04]], infeasible=lambda d: True)
    out, lines = _run(cell, _policy())
    assert cell.gammas == [0.0, 1e-3]                # then the relaxation list is used up
    assert not out.found and out.rounds == 2
    assert isinstance(out.failure, RoundPlan) and out.failure.message == "none of 2 candidates is feasible"
    assert lines == ["round 0: no feasible grasp (none of 2 candidates is feasible); sampling again with a "
                     "weaker pull (gamma 0.001)"]


def test_a_round_that_selection_leaves_empty_is_infeasible_and_its_candidates_are_the_failure():
    cell = Cell([[], []])
    out, _ = _run(cell, _policy())
    assert cell.gammas == [0.0, 1e-3] and cell.plans == []
    assert not out.found and isinstance(out.failure, RoundCandidates) and out.failure.payload == "round 1"


def test_far_feasible_grasps_trigger_the_stronger_round_and_the_nearest_is_kept():
    cell = Cell([[0.09], [0.07], [0.08]], infeasible=lambda d: False)
    out, lines = _run(cell, _policy())
    assert cell.gammas == [0.0, 1.0, 2.0]            # escalation, then the round limit (3)
    assert out.rounds == 3 and out.found and out.plan.deviation == 0.07 and out.candidates.payload == "round 1"
    assert lines[0].startswith("round 0: best feasible grasp is 9.0 cm from the keyframe (> 5.0 cm): stronger pull")
    assert ResamplePolicy.REASON_ROUNDS in lines[-1]


def test_an_infeasible_stronger_round_keeps_the_feasible_grasp_in_hand():
    cell = Cell([[0.09], [0.01]])                    # the stronger pull drives it into collision
    out, _ = _run(cell, _policy())
    assert cell.gammas == [0.0, 1.0] and out.found and out.plan.deviation == 0.09


@pytest.mark.parametrize("far_first", [False, True], ids=["near-ranked-first", "near-planned-after"])
def test_the_far_round_is_skipped_when_the_near_candidates_were_all_planned_and_infeasible(far_first):
    near = [0.01] * 8
    cell = Cell([[0.08] + near if far_first else near + [0.08]])
    out, lines = _run(cell, _policy())
    assert cell.gammas == [0.0] and out.found and out.plan.deviation == 0.08
    if far_first:   # the far one chosen first, then the 8 near ones alone: all infeasible
        assert cell.plans == [("round 0", list(range(9)), False), ("round 0", list(range(1, 9)), True)]
    else:
        assert cell.plans == [("round 0", list(range(9)), False)]
    assert "near keyframe infeasible: 8 candidates within 2.0 cm" in lines[-1], lines


@pytest.mark.parametrize("near, radius, k", [([0.01] * 2, 0.02, 4), ([0.03] * 8, 0.02, 4), ([0.01] * 8, 0.02, 0)],
                         ids=["few-near", "beyond-the-radius", "skip-off"])
def test_the_far_round_still_runs_with_few_or_farther_near_candidates_or_the_skip_off(near, radius, k):
    cell = Cell([near + [0.08], [0.06]])
    out, _ = _run(cell, _policy(near_radius=radius, min_near_infeasible=k, max_rounds=2))
    assert cell.gammas == [0.0, 1.0] and out.plan.deviation == 0.06


def test_the_near_count_adds_up_over_the_rounds():
    """2 + 2 near-infeasible candidates over two rounds reach min_near_infeasible 4."""
    cell = Cell([[0.01, 0.01, 0.08], [0.01, 0.01, 0.09], [0.07]])
    out, lines = _run(cell, _policy())
    assert cell.gammas == [0.0, 1.0] and out.plan.deviation == 0.08
    assert "4 candidates within 2.0 cm" in lines[-1]


def test_the_round_limit_and_a_request_gamma_of_one_round():
    cell = Cell([[0.09]] * 5, infeasible=lambda d: False)
    out, _ = _run(cell, _policy(escalation=[1.0] * 5, max_rounds=2))
    assert cell.gammas == [0.0, 1.0] and out.rounds == 2
    cell = Cell([[0.01]] * 3)
    out, _ = _run(cell, _policy(), request_gamma=0.5)
    assert cell.gammas == [0.5] and not out.found and out.rounds == 1


def test_without_a_keyframe_the_first_feasible_grasp_ends_the_search():
    cell = Cell([[math.inf, math.inf]], infeasible=lambda d: False)
    out, _ = _run(cell, _policy(), tolerance=math.inf)
    assert cell.plans == [("round 0", [0, 1], False)] and out.found and out.plan.chosen == 0


def test_a_cancelled_goal_raised_by_sample_ends_the_rounds_there():
    class Cancelled(Exception):
        pass

    cell = Cell([[0.01], [0.02]])
    sampled = []

    def sample(round_index, gamma):
        if round_index == 1:        # the node's stage check between rounds
            raise Cancelled("cancelled before stage 'sample'")
        sampled.append(gamma)
        return cell.sample(round_index, gamma)

    with pytest.raises(Cancelled):
        resample_rounds(_policy(), sample, cell.plan, tolerance=TOL)
    assert sampled == [0.0] and len(cell.plans) == 1


def test_round_seeds_stay_within_int64_and_random_stays_random():
    assert [round_seed(7, k) for k in range(3)] == [7, 8, 9]
    assert round_seed(2**63 - 1, 1) == 0 and all(0 <= round_seed(2**63 - 1, k) < 2**63 for k in range(4))
    assert round_seed(-1, 2) == -1
