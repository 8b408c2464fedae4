"""Rank and filter grasp candidates before the executor tries them (the orchestrator's "select").

The sampler returns candidates ranked by its own score; selection drops the ones no arm could
execute (non-finite, width outside the hand's stroke, TCP outside the workspace box or below the
table, approach pointing up from under the table), merges near-duplicates (so the executor's IK
tries distinct grasps), and re-ranks by

    rank = s_norm - w_dkey * D_key / dkey_scale - w_approach * (1 + a_z) / 2

where s_norm is the sampler score rescaled to [0, 1] within the array, D_key the keyframe
deviation (m) and a_z the z-component of the approach axis (-1: straight down, best reached by
a table-top arm; +1: from below).

    sel = select_candidates(T (N, 4, 4), widths (N,), scores (N,), dkeys (N,), table_height=0.0)
    sel.order        # indices into the input, best first
    sel.rejected     # {index: reason}

When a sampling round gives nothing good, `ResamplePolicy` says which gamma the next round uses:
a stronger pull when feasible grasps exist but lie far from the keyframe (the paper's ablation: a
larger gamma forces the keyframe), a weaker one when none is feasible (the pull itself may be what
drives the grasps into collision or out of reach, so let the model's own distribution back in).
A stronger pull only puts more grasps near the keyframe, so it is skipped when the rounds so far
already put enough there (`min_near_infeasible` within `near_radius`) and every one was planned and
infeasible. `resample_rounds` runs the rounds over two callables, the caller's sampling round and
its executor's plan, and returns the best feasible plan (`RoundsOutcome`):

    out = resample_rounds(policy, sample, plan, request_gamma=0.0, tolerance=0.05)
    out.plan, out.candidates, out.indices    # or out.failure when no round gave a feasible grasp
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SelectionConfig:
    max_width: float = 0.08
    workspace_lo: tuple = (0.15, -0.6, 0.0)
    workspace_hi: tuple = (0.85, 0.6, 0.6)
    max_approach_z: float = 0.5          # reject approach axes pointing up more than this
    min_tcp_height: float = -0.005       # m above the table
    w_dkey: float = 0.5
    dkey_scale: float = 0.05             # m
    w_approach: float = 0.2
    dedupe_distance: float = 0.01        # m
    dedupe_angle: float = 0.26           # rad (15 degrees)
    max_candidates: int = 24


@dataclass
class Selection:
    order: list
    rank: np.ndarray                     # (N,) rank value (-inf for rejected)
    rejected: dict = field(default_factory=dict)

    def summary(self) -> str:
        reasons: dict = {}
        for r in self.rejected.values():
            reasons[r] = reasons.get(r, 0) + 1
        rej = ", ".join(f"{n} {r}" for r, n in sorted(reasons.items()))
        return f"{len(self.order)} kept" + (f"; rejected: {rej}" if rej else "")


def _angles(R: np.ndarray, Rs: np.ndarray) -> np.ndarray:
    """Rotation angles (K,) between R (3, 3) and each of Rs (K, 3, 3), modulo the hand's
    180-degree symmetry about its approach axis z."""
    if not len(Rs):
        return np.zeros(0)
    rel = np.einsum("ji,kjl->kil", R, Rs)                        # R^T Rs_k
    tr = np.trace(rel, axis1=1, axis2=2)
    tr_flip = tr - 2.0 * (rel[:, 0, 0] + rel[:, 1, 1])           # trace(rel @ diag(-1, -1, 1))
    c = (np.maximum(tr, tr_flip) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


def contact_objects(T: np.ndarray, object_points: list, max_distance: float = 0.04) -> np.ndarray:
    """Which object each grasp would close on: (N,) index into `object_points`, -1 for none.

    T: (N, 4, 4) TCP poses; object_points: K arrays of (M_k, 3) points, base frame. A grasp's
    contact object is the one with the point nearest its TCP (the point between the fingertips),
    if that point is within `max_distance` (m)."""
    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    out = np.full(len(T), -1, dtype=int)
    if not len(T) or not object_points:
        return out
    tcp = T[:, :3, 3]                                                        # (N, 3)
    nearest = np.stack([np.min(np.linalg.norm(tcp[:, None] - np.asarray(P, float)[None], axis=2), axis=1)
                        if len(P) else np.full(len(T), np.inf) for P in object_points], axis=1)   # (N, K)
    best = np.argmin(nearest, axis=1)
    ok = nearest[np.arange(len(T)), best] <= max_distance
    out[ok] = best[ok]
    return out


def select_candidates(T: np.ndarray, widths: np.ndarray, scores: np.ndarray | None = None,
                      dkeys: np.ndarray | None = None, table_height: float = 0.0,
                      config: SelectionConfig | None = None,
                      excluded: np.ndarray | None = None) -> Selection:
    """Filter and rank N candidates. excluded: optional (N,) bool, True for a grasp that would
    close on an object the instruction excludes (see `contact_objects`); such a grasp is rejected
    whatever its score."""
    cfg = config or SelectionConfig()
    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    n = len(T)
    widths = np.asarray(widths, dtype=float).reshape(n)
    scores = np.zeros(n) if scores is None or len(scores) == 0 else np.asarray(scores, float).reshape(n)
    dkeys = np.zeros(n) if dkeys is None or len(dkeys) == 0 else np.asarray(dkeys, float).reshape(n)
    rejected: dict = {}
    lo = np.asarray(cfg.workspace_lo, float)
    hi = np.asarray(cfg.workspace_hi, float)
    excluded = np.zeros(n, bool) if excluded is None else np.asarray(excluded, bool).reshape(n)
    finite = np.all(np.isfinite(T.reshape(n, 16)), axis=1) & np.isfinite(widths)
    Tf = np.where(finite[:, None, None], T, np.eye(4))              # keeps the tests below finite
    R, p = Tf[:, :3, :3], Tf[:, :3, 3]
    orthonormal = np.all(np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)) <= 1e-3, axis=(1, 2))
    # the first failed test names the reason, in this order
    tests = [(excluded, "on an excluded object"), (~finite, "non-finite"),
             (~orthonormal, "non-orthonormal rotation"),
             (~((widths >= 0.0) & (widths <= cfg.max_width + 1e-6)), "width outside stroke"),
             (p[:, 2] < table_height + cfg.min_tcp_height, "below table"),
             (np.any(p < lo, axis=1) | np.any(p > hi, axis=1), "outside workspace"),
             (R[:, 2, 2] > cfg.max_approach_z, "approach from below")]
    bad = np.zeros(n, bool)
    for mask, reason in tests:
        for i in np.flatnonzero(mask & ~bad):
            rejected[int(i)] = reason
        bad |= mask
    ok = np.flatnonzero(~bad)
    rank = np.full(n, -np.inf)
    if len(ok):
        s = np.where(np.isfinite(scores[ok]), scores[ok], np.nan)
        s = np.nan_to_num(s, nan=np.nanmin(s) if np.any(np.isfinite(s)) else 0.0)
        span = s.max() - s.min()
        s_norm = (s - s.min()) / span if span > 1e-12 else np.ones_like(s)
        dk = np.nan_to_num(dkeys[ok], nan=1.0, posinf=1.0)
        az = T[ok, 2, 2]
        rank[ok] = s_norm - cfg.w_dkey * dk / cfg.dkey_scale - cfg.w_approach * (1.0 + az) / 2.0
    order: list = []
    for i in sorted(ok.tolist(), key=lambda k: (-rank[k], k)):
        if order:
            kept = np.asarray(order)
            near = np.linalg.norm(p[kept] - p[i], axis=1) < cfg.dedupe_distance
            if np.any(near) and np.any(_angles(R[i], R[kept[near]]) < cfg.dedupe_angle):
                rejected[i] = "duplicate"
                continue
        if len(order) >= cfg.max_candidates:
            rejected[i] = "beyond max_candidates"
            continue
        order.append(i)
    return Selection(order, rank, rejected)


@dataclass
class ResamplePolicy:
    """gamma of each sampling round. 0 means the sampler's default for the keyframe type.

    escalation: gammas for the rounds after one whose best feasible grasp was farther than the
        tolerance from the keyframe (a "far" round: a stronger pull toward the keyframe).
    relaxation: gammas for the rounds after one with no feasible grasp at all.
    max_rounds: rounds in all, the first included.
    near_radius, min_near_infeasible: r (m) and k, the evidence that makes a "far" round
        pointless. A stronger pull changes where the grasps land, not which grasps near the
        keyframe the arm can execute: it puts most of its samples within r of the keyframe (r: its
        reach, e.g. 2 cm for gamma 1, where 83 % of its samples land against 37 % at the default
        0.1; docs/cell.md, "Speed"). If the rounds so far already had k distinct candidates
        (selection merges near-duplicates) within r, each planned by the executor (IK + collisions)
        and each infeasible, the far round would sample a neighbourhood already shown infeasible,
        so the feasible grasp in hand (beyond the tolerance) is kept. With feasible grasps within
        r but farther out (a bottle's body keyframe sits inside the bottle: its first round's
        candidates lie 2-5 cm away), the count stays low and the far round runs. Counted over all
        rounds of the goal; a round that left a candidate within r unplanned never skips (the
        evidence is incomplete). If a fraction p of the grasps within r were feasible, k
        infeasible in a row would happen with probability (1 - p)^k. k = 0 turns the skip off;
        r should not exceed the caller's tolerance (only then are all candidates within r planned).

        policy = ResamplePolicy([1.0, 1.0], [1e-3])
        g = policy.first()                    # 0.0
        g = policy.next("far")                # 1.0
        g = policy.next("infeasible")         # 1e-3
        g = policy.next("infeasible")         # None: stop
        policy.next("infeasible", have_feasible=True)   # None: keep the feasible grasp in hand
        policy = ResamplePolicy([1.0, 1.0], [1e-3], min_near_infeasible=4, near_radius=0.02)
        policy.first()
        policy.next("far", near_infeasible=9)  # None: 9 candidates within 2 cm, all infeasible
        policy.reason                          # why, for the log

    `reason` says why the last `first()` / `next()` answered as it did (a sentence for the log;
    it starts with one of the REASON_* words below).
    """

    escalation: list = field(default_factory=list)
    relaxation: list = field(default_factory=list)
    max_rounds: int = 3
    min_near_infeasible: int = 4
    near_radius: float = 0.02            # m

    # first words of `reason`
    REASON_STRONGER = "stronger pull"
    REASON_WEAKER = "weaker pull"
    REASON_NEAR_INFEASIBLE = "near keyframe infeasible"
    REASON_KEEP = "keep the feasible grasp"
    REASON_ROUNDS = "rounds used up"
    REASON_NO_GAMMA = "no gamma left"
    REASON_REQUEST = "request gamma"

    def __post_init__(self):
        self._esc = [float(g) for g in self.escalation]
        self._rel = [float(g) for g in self.relaxation]
        self._rounds = 0
        self._near_infeasible = 0
        self.reason = ""
        if int(self.min_near_infeasible) < 0:
            raise ValueError(f"min_near_infeasible: {self.min_near_infeasible} < 0")
        if not float(self.near_radius) >= 0.0:
            raise ValueError(f"near_radius: {self.near_radius} is not >= 0")

    @property
    def near_infeasible(self) -> int:
        """Candidates within near_radius planned and found infeasible, over the rounds so far."""
        return self._near_infeasible

    def first(self, request_gamma: float = 0.0) -> float:
        """An explicit request gamma (> 0) is the only round: the caller asked for that pull."""
        self._rounds = 1
        self._near_infeasible = 0
        if request_gamma > 0:
            self._esc, self._rel = [], []
            self.reason = f"{self.REASON_REQUEST} {float(request_gamma):g}: one round at the pull asked for"
            return float(request_gamma)
        self.reason = "first round: the sampler's default gamma"
        return 0.0

    def next(self, outcome: str, have_feasible: bool = False, near_infeasible: int = 0,
             near_untried: int = 0) -> float | None:
        """outcome "far" | "infeasible" of the round just run -> the next gamma, or None to stop.

        have_feasible: an earlier round already gave a feasible grasp. Then an infeasible round
        (a stronger pull that drove every grasp into collision) ends the search: a weaker pull
        than the first round's only lands farther from the keyframe than the grasp in hand.
        near_infeasible: the round's candidates within near_radius of the keyframe that the
        executor planned and found infeasible (distinct candidates, after selection's merging of
        near-duplicates); added to the goal's count. near_untried: the round's candidates within
        near_radius that were not planned; any of them keeps a "far" round (see the class)."""
        if outcome not in ("far", "infeasible"):
            raise ValueError(f"outcome: {outcome!r} is not 'far' or 'infeasible'")
        if int(near_infeasible) < 0 or int(near_untried) < 0:
            raise ValueError(f"near_infeasible {near_infeasible}, near_untried {near_untried}: counts are >= 0")
        self._near_infeasible += int(near_infeasible)
        if outcome == "infeasible" and have_feasible:
            self.reason = f"{self.REASON_KEEP}: this round had none feasible, an earlier one did"
            return None
        queue = self._esc if outcome == "far" else self._rel
        if self._rounds >= self.max_rounds:
            self.reason = f"{self.REASON_ROUNDS}: {self._rounds} of max_rounds {self.max_rounds}"
            return None
        if not queue:
            which = "escalation" if outcome == "far" else "relaxation"
            self.reason = f"{self.REASON_NO_GAMMA}: the {which} list is used up"
            return None
        k, n = int(self.min_near_infeasible), self._near_infeasible
        if outcome == "far" and k > 0 and int(near_untried) == 0 and n >= k:
            self.reason = (f"{self.REASON_NEAR_INFEASIBLE}: {n} candidates within {self.near_radius * 100:.1f} cm "
                           f"were planned and all infeasible (min_near_infeasible {k}); a stronger pull would only "
                           f"add more there, so the feasible grasp in hand is kept")
            return None
        self._rounds += 1
        g = queue.pop(0)
        if outcome == "infeasible":
            self.reason = f"{self.REASON_WEAKER} (gamma {g:g}): no feasible grasp"
        else:
            r = f"{self.near_radius * 100:.1f} cm"
            why = (f"{int(near_untried)} candidates within {r} were not planned" if near_untried else
                   "the skip is off (min_near_infeasible 0)" if k == 0 else
                   f"{n} planned and infeasible within {r} so far (< min_near_infeasible {k})")
            self.reason = (f"{self.REASON_STRONGER} (gamma {g:g}): the best feasible grasp is beyond the "
                           f"tolerance; {why}")
        return g


# ------------------------------------------------------------------------------------------------
# the resampling rounds


@dataclass
class RoundCandidates:
    """One round's candidates as selection ranked them, best first.

    deviations: (K,) D_key of each candidate (m; inf where the goal has no keyframe). K = 0: the
    round left none the arm could execute. payload: the caller's (its messages), handed back."""

    deviations: list
    payload: object = None


@dataclass
class RoundPlan:
    """The executor's answer for some of a round's candidates (plan only, in the order given).

    feasible: a candidate was planned feasible; chosen: its position in the indices handed to
    `plan` (the executor tried those before it and found them infeasible); deviation: its D_key
    (m); message: the executor's, for the log; payload: the caller's (the answer message)."""

    feasible: bool
    chosen: int = -1
    deviation: float = float("inf")
    message: str = ""
    payload: object = None


@dataclass
class RoundsOutcome:
    """What `resample_rounds` found.

    candidates, indices, plan: the best feasible plan (least D_key over the rounds), the round's
    candidates it came from and the indices into them that were handed to `plan` (plan.chosen
    is a position in those); all None when no round gave a feasible grasp. failure: then the
    last round's failure, its RoundPlan, or its RoundCandidates when selection kept none.
    rounds: sampling rounds run."""

    candidates: RoundCandidates | None = None
    indices: list | None = None
    plan: RoundPlan | None = None
    failure: RoundCandidates | RoundPlan | None = None
    rounds: int = 0

    @property
    def found(self) -> bool:
        return self.plan is not None


def round_seed(seed: int, round_index: int) -> int:
    """The sampler seed of round `round_index` (0 first): a new one per round, within int64;
    a negative seed (random) stays negative."""
    return (int(seed) + int(round_index)) % 2**63 if seed >= 0 else int(seed)


def resample_rounds(policy: ResamplePolicy, sample, plan, request_gamma: float = 0.0,
                    tolerance: float = float("inf"), log=None) -> RoundsOutcome:
    """Sample -> select -> plan in rounds whose gamma `policy` picks, until a feasible grasp lies
    within `tolerance` (m) of the keyframe or the policy stops (see ResamplePolicy).

    sample(round_index, gamma) -> RoundCandidates: one sampling round and selection's ranking.
    plan(candidates, indices, within_tolerance) -> RoundPlan: the executor plans
        candidates[indices] in that order up to the first feasible one (all when none is).
        within_tolerance False: the round's whole ranking; True: a second plan of the round, the
        untried candidates within the tolerance alone, asked when the first feasible grasp lies
        beyond it (a grasp there ends the search without another round).
    tolerance: inf when the goal has no keyframe: the first feasible grasp ends the search.
    log(text): one line per round that asks for another (None: no log).
    Either callable may raise (a stage error, a cancelled goal): the rounds end there and the
    exception propagates; nothing is caught here.

    The policy's evidence radius is min(policy.near_radius, tolerance): the first plan of a round
    tries every candidate before the chosen one, and a second one every untried candidate within
    the tolerance, so all candidates within that radius are planned when a "far" round is asked.
    """
    log = log or (lambda text: None)
    r_near = min(policy.near_radius, tolerance)
    best = RoundsOutcome()
    gamma = policy.first(request_gamma)
    while gamma is not None:
        cands = sample(best.rounds, gamma)
        best.rounds += 1
        dk = [float(d) for d in cands.deviations]
        if not dk:
            best.failure = cands
            gamma = policy.next("infeasible", have_feasible=best.found)
            continue
        first = plan(cands, list(range(len(dk))), False)
        if not first.feasible:
            best.failure = first
            gamma = policy.next("infeasible", have_feasible=best.found,
                                near_infeasible=sum(d <= r_near for d in dk))
            if gamma is not None:
                log(f"round {best.rounds - 1}: no feasible grasp ({first.message[:80]}); "
                    f"sampling again with a weaker pull (gamma {gamma:g})")
            continue
        chosen, indices, tried = _within_tolerance(cands, first, dk, tolerance, plan)
        if not best.found or chosen.deviation < best.plan.deviation:
            best.candidates, best.indices, best.plan = cands, indices, chosen
        if chosen.deviation <= tolerance:
            break
        # (only with the round's first plan: its chosen grasp lies beyond tolerance >= r_near)
        gamma = policy.next("far", near_infeasible=sum(dk[k] <= r_near for k in tried),
                            near_untried=sum(d <= r_near for k, d in enumerate(dk) if k not in tried))
        log(f"round {best.rounds - 1}: best feasible grasp is {chosen.deviation * 100:.1f} cm from the keyframe "
            f"(> {tolerance * 100:.1f} cm): {policy.reason}")
    return best


def _within_tolerance(cands: RoundCandidates, first: RoundPlan, dk: list, tolerance: float, plan):
    """A round's feasible first plan -> (the round's plan, the indices it was asked for, the
    indices known infeasible). When its grasp lies beyond the tolerance, the untried candidates
    within it are planned alone first; a feasible one there replaces it."""
    indices = list(range(len(dk)))
    tried = set(range(first.chosen))               # the executor passed them: infeasible
    near = [k for k in range(first.chosen + 1, len(dk)) if dk[k] <= tolerance]
    if first.deviation <= tolerance or not near:
        return first, indices, tried
    second = plan(cands, near, True)
    if second.feasible:
        return second, near, tried
    tried.update(near)                             # every candidate within the tolerance failed
    return first, indices, tried
