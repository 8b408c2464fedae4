"""Keyframe inpainting for diffusion sampling: `none`, `vanilla` (RePaint) and `disco` (Eqs. 11-12).

Every function works on a batch of B samples of dimension d at one reverse step i -> i-1, given
the step Gaussian q_{i-1} = N(mu, Sigma) with diagonal Sigma = diag(var), the model's ancestral
sample a~ = mu + sqrt(var) * z, a mask m over dimensions (per sample or shared) and the known
part a_known (Eq. 9: the keyframe scaled by sqrt(alpha_bar_{i-1}), optionally noised).

Modes
-----
- ``none``     a_{i-1} = a~                                       (unconditional, Eq. 4)
- ``vanilla``  a_{i-1} = m * a_known + (1 - m) * a~                (Eqs. 6-8)
- ``disco``    the masked dimensions solve                         (Eqs. 11-12)
                   min sum_{k: m_k = 1} (a_k - a_known_k)^2
                   s.t. 1/2 (a - c)^T Sigma^{-1} (a - c) <= bound
               with the unmasked dimensions following the model (a_k = a~_k for m_k = 0).

Bound readings (``bound=``)
---------------------------
- ``nll``     Eq. 12 literally: -log q(a) <= gamma  <=>  1/2 (a - mu)^T Sigma^{-1} (a - mu) <= gamma'
              with gamma' = gamma - 1/2 log((2 pi)^d |Sigma|), over the whole vector (the unmasked
              dimensions, fixed at a~, use up part of the budget). The set is empty when gamma' is
              below the unmasked dimensions' share (always when gamma' < 0: the early, noisy
              steps for small gamma); the step then falls back to the model's sample a~ and the
              fallback is counted (``InpaintResult.fallback``).
- ``excess``  (default) the NLL above its minimum is bounded on the masked marginal:
              1/2 sum_{m_k = 1} (a_k - c_k)^2 / var_k <= gamma, a ball of radius
              sigma_i sqrt(2 gamma) for isotropic steps, centred on c = a~ (``center="sample"``,
              default: the model's noise is kept, as the published code centres its trust region
              on the sample) or on c = mu (``center="mean"``). Never empty. gamma -> 0 gives the
              unconditional step (centre a~), gamma -> inf hard inpainting.

Solvers
-------
- :func:`solve_ball_diag`: exact, vectorised over the batch: closed form when the masked
  variances of a sample are equal (DDPM steps), otherwise Newton on the secular equation
  1/||y(lambda)|| = 1/Delta (monotone, converges to machine precision in a few iterations).
- :func:`solve_ball_linear`: adds linear constraints l <= A a <= u (workspace box, table
  half-space). Keeps the Mahalanobis bound exact: the KKT multiplier lambda of the bound is found by
  a bracketed search (bisection in log lambda, then secant polish) where each lambda is one
  warm-started OSQP QP with the bound moved into the objective. Only samples whose closed-form
  solution violates a linear constraint pay for it (the closed form is optimal otherwise).
- :func:`cvxpy_reference`: the same problem with CVXPY per sample (tests and the benchmark's
  reference, as the published code solves it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import torch

MODES = ("none", "vanilla", "disco")
BOUNDS = ("excess", "nll")
CENTERS = ("sample", "mean")

#: gamma per keyframe type. The paper's appendix uses position 1e-2, velocity 1e-3, joint values
#: 3^-4; for positions our gamma sweep of the grasp model (bound "excess", translation in the
#: object's normalised frame; docs/diffusion.md) puts the knee at 1e-1: more part matches than
#: 1e-2 (41.9 vs 37.1 %) at nearly the same lift success (82.5 vs 85.0 %), while 1 drops to 57 %.
#: Approach keyframes (beyond the paper) constrain the approach axis, dims 3:6 of a grasp sample
#: in the "zy" representation (disco_core.grasps.representation), with their own bound; their
#: default comes from the approach sweep of `disco eval approach` (docs/diffusion.md).
GAMMA_DEFAULTS = {"position": 1e-1, "velocity": 1e-3, "joint": 3.0**-4, "approach": 1.0}
#: disco_msgs/msg/Keyframe type constants -> names.
KEYFRAME_TYPES = {0: "position", 1: "velocity", 2: "joint", 3: "approach"}
TYPE_APPROACH = 3


# --------------------------------------------------------------------------------------------
# gamma schedules
# --------------------------------------------------------------------------------------------
def gamma_for_type(kind: int | str, overrides: dict | None = None) -> float:
    """gamma for a keyframe type (int constant of disco_msgs/Keyframe or its name)."""
    name = KEYFRAME_TYPES.get(kind, kind) if isinstance(kind, int) else str(kind)
    table = dict(GAMMA_DEFAULTS)
    table.update(overrides or {})
    if name not in table:
        raise ValueError(f"unknown keyframe type {kind!r}")
    return float(table[name])


def gamma_schedule(gamma: float, kind: str = "constant", final: float | None = None) -> Callable[[int, int], float]:
    """A schedule gamma_{i-1} = f(i, n_steps) over reverse steps (i = n_steps .. 1).

    kind: ``constant``; ``geometric`` (log-linear from gamma at i = n_steps to ``final`` at i = 1);
    ``linear`` (linear in i between the same end points).
    """
    if kind == "constant":
        return lambda i, n: float(gamma)
    if final is None:
        raise ValueError("schedule needs `final`")
    if kind == "geometric":
        return lambda i, n: float(gamma * (final / gamma) ** ((n - i) / max(n - 1, 1)))
    if kind == "linear":
        return lambda i, n: float(gamma + (final - gamma) * (n - i) / max(n - 1, 1))
    raise ValueError(f"unknown schedule {kind!r}")


# --------------------------------------------------------------------------------------------
# exact solver, diagonal Sigma, no other constraints
# --------------------------------------------------------------------------------------------
def solve_ball_diag(target: torch.Tensor, center: torch.Tensor, var: torch.Tensor,
                    mask: torch.Tensor, budget: torch.Tensor, newton_iters: int = 30):
    """Per sample: min sum_{m=1} (a - t)^2  s.t.  1/2 sum_{m=1} (a - c)^2 / var <= budget.

    target, center: (B, d); var: (B, d) or broadcastable; mask: (B, d) or (d,) bool;
    budget: (B,) >= 0. Unmasked entries of the result are copied from ``center``.
    Returns (a (B, d), lam (B,) KKT multiplier of the bound, 0 where inactive).
    Closed form per sample when its masked variances are equal; Newton on the secular equation
    otherwise (Eq. 11 with the L2 D_key of the paper).
    """
    B, d = target.shape
    m = mask.expand(B, d).to(target.dtype)
    var = var.expand(B, d).clamp_min(1e-300)
    delta = (target - center) * m
    w = m / var                                                      # 1/var on masked dims
    q0 = 0.5 * (w * delta * delta).sum(-1)                           # bound value at a = target
    budget = budget.clamp_min(0.0)
    active = q0 > budget
    # isotropic per sample: a = c + delta * sqrt(budget / q0)
    vmax = torch.where(m > 0, var, torch.zeros_like(var)).amax(-1)
    vmin = torch.where(m > 0, var, torch.full_like(var, float("inf"))).amin(-1)
    iso = (vmax - vmin) <= 1e-12 * vmax.clamp_min(1e-300)
    scale = torch.where(active, torch.sqrt(budget / q0.clamp_min(1e-300)), torch.ones_like(q0))
    lam = torch.zeros_like(q0)
    if bool((active & iso).any()):
        v = vmax
        lam_iso = (1.0 / scale - 1.0) * v                            # (1 + lam / v) = 1 / scale
        lam = torch.where(active & iso, lam_iso, lam)
    need = active & ~iso
    if bool(need.any()):
        # secular equation in scaled coordinates y_k = g_k / (h_k + lam), g = delta/sqrt(w), h = var
        h = var
        g = torch.where(m > 0, delta / torch.sqrt(w.clamp_min(1e-300)), torch.zeros_like(delta))
        Delta = torch.sqrt(2.0 * budget)
        L = torch.zeros_like(q0)
        for _ in range(newton_iters):
            hl = h + L[:, None]
            ny2 = ((g / hl) ** 2).sum(-1)
            ny = torch.sqrt(ny2.clamp_min(1e-300))
            dphi = ((g * g) / hl**3).sum(-1) / ny**3
            phi = 1.0 / ny - 1.0 / Delta.clamp_min(1e-300)
            step = torch.where(need, -phi / dphi.clamp_min(1e-300), torch.zeros_like(L))
            L = (L + step).clamp_min(0.0)
            if float(step.abs().max()) <= 1e-14 * float(L.abs().max() + 1e-300):
                break
        lam = torch.where(need, L, lam)
        # a - c = delta / (1 + lam w)
        a_need = center + delta / (1.0 + L[:, None] * w)
    a_masked_iso = center + delta * scale[:, None]
    a = torch.where(m > 0, a_masked_iso, center)
    if bool(need.any()):
        a = torch.where(need[:, None] & (m > 0), a_need, a)
    return a, lam


# --------------------------------------------------------------------------------------------
# linear constraints: exact bound via a multiplier search with warm-started OSQP
# --------------------------------------------------------------------------------------------
@dataclass
class LinearConstraints:
    """l <= A a <= u on the full d-vector (rows may use unmasked dimensions: they are fixed at a~).

    A: (n, d); l, u: (n,) (use +-inf for one-sided rows), shared by the batch or (B, n)."""

    A: np.ndarray
    l: np.ndarray
    u: np.ndarray

    def violation(self, a: np.ndarray) -> np.ndarray:
        """Max violation per sample, a: (B, d) -> (B,)."""
        Aa = a @ self.A.T
        return np.maximum(np.maximum(self.l - Aa, Aa - self.u), 0.0).max(-1)

    def rows(self, b: int):
        l = self.l[b] if self.l.ndim == 2 else self.l
        u = self.u[b] if self.u.ndim == 2 else self.u
        return l, u

    @staticmethod
    def box(d: int, dims: Sequence[int], lo: Sequence[float], hi: Sequence[float]) -> "LinearConstraints":
        A = np.zeros((len(dims), d))
        for r, k in enumerate(dims):
            A[r, k] = 1.0
        return LinearConstraints(A, np.asarray(lo, float), np.asarray(hi, float))


def box_rows(lin: "LinearConstraints", d: int):
    """(lo (d,), hi (d,)) when every row of ``lin`` is a unit row on one dimension (a box), else None.
    Only shared (1-D) bounds qualify."""
    if lin.l.ndim != 1:
        return None
    A = lin.A
    nz = A != 0
    if not np.all(nz.sum(1) == 1):
        return None
    lo, hi = np.full(d, -np.inf), np.full(d, np.inf)
    for r in range(A.shape[0]):
        k = int(np.flatnonzero(nz[r])[0])
        a = A[r, k]
        l_, u_ = lin.l[r] / a, lin.u[r] / a
        if a < 0:
            l_, u_ = u_, l_
        lo[k], hi[k] = max(lo[k], l_), min(hi[k], u_)
    return lo, hi


def solve_ball_box(target, center, var, mask, budget, a_free, lo, hi, iters: int = 200):
    """Exact solution with per-dimension bounds lo <= a <= hi, vectorised over the batch.

    With the bound's multiplier lam the problem separates per dimension; each 1-D convex problem is
    solved by clipping its unconstrained minimiser, a_k(lam) = clip((t_k + lam w_k c_k)/(1 + lam w_k),
    lo_k, hi_k), and q(lam) = 1/2 sum w (a(lam) - c)^2 is non-increasing: bisection in log lam finds
    q(lam) = budget (strong duality: the box stays the domain). Unmasked dims stay at a_free and must
    satisfy their bounds (else infeasible). Arrays (B, d); returns (a, feasible (B,))."""
    B, d = target.shape
    m = np.broadcast_to(mask, (B, d)).astype(bool)
    var = np.broadcast_to(var, (B, d))
    w = np.where(m, 1.0 / var, 0.0)
    lo_b, hi_b = np.broadcast_to(lo, (B, d)), np.broadcast_to(hi, (B, d))
    feas = np.all(m | ((a_free >= lo_b - 1e-12) & (a_free <= hi_b + 1e-12)), axis=1)

    def a_of(lam):
        lam = lam[:, None]
        with np.errstate(invalid="ignore", over="ignore"):
            x = np.where(np.isinf(lam), center, (target + lam * w * center) / (1 + lam * w))
        return np.where(m, np.clip(x, lo_b, hi_b), a_free)

    def q_of(a):
        return 0.5 * (w * (a - center) ** 2).sum(1)

    a0 = a_of(np.zeros(B))
    ok0 = q_of(a0) <= budget
    ainf = a_of(np.full(B, np.inf))
    feas &= q_of(ainf) <= budget * (1 + 1e-12) + 1e-15
    lo_l, hi_l = np.full(B, -30.0), np.full(B, 30.0)          # log10 lambda bracket
    for _ in range(iters):
        mid = 0.5 * (lo_l + hi_l)
        q = q_of(a_of(10.0**mid))
        over = q > budget
        lo_l, hi_l = np.where(over, mid, lo_l), np.where(over, hi_l, mid)
        if np.all(hi_l - lo_l < 1e-13):
            break
    a = np.where(ok0[:, None], a0, a_of(10.0**hi_l))
    return np.where(feas[:, None], a, a_free), feas


def _osqp_setup(P, q, A, l, u):
    import osqp
    import scipy.sparse as sp

    s = osqp.OSQP()
    s.setup(P=sp.csc_matrix(P), q=q, A=sp.csc_matrix(A), l=l, u=u, verbose=False,
            eps_abs=1e-11, eps_rel=1e-11, max_iter=40000, polishing=False, warm_starting=True)
    return s


def solve_ball_linear(target: np.ndarray, center: np.ndarray, var: np.ndarray, mask: np.ndarray,
                      budget: np.ndarray, a_free: np.ndarray, lin: LinearConstraints,
                      tol: float = 1e-10, max_iter: int = 80):
    """Per sample: min sum_{m=1} (a-t)^2 s.t. 1/2 sum_{m=1} (a-c)^2/var <= budget, l <= A a <= u,
    unmasked a = a_free. Arrays (B, d), budget (B,). Returns (a (B, d), feasible (B,) bool).

    The bound is kept exact: with multiplier lam the problem is the QP
    min |a - t|^2 + lam * sum w (a - c)^2 s.t. linear rows (one warm-started OSQP, P updated in
    place); q(lam) = 1/2 sum w (a(lam) - c)^2 is non-increasing, and lam solves q(lam) = budget
    (bracketing in log lam, then bisection/secant to ``tol`` relative on q). Samples whose bound
    and rows cannot meet (q(inf) > budget) are reported infeasible and returned as a_free
    projected by nothing (caller falls back)."""
    B, d = target.shape
    mask = np.broadcast_to(mask, (B, d)).astype(bool)
    var = np.broadcast_to(var, (B, d))
    out = a_free.copy()
    feasible = np.ones(B, bool)
    for b in range(B):
        k = np.flatnonzero(mask[b])
        if k.size == 0:
            continue
        u_ = np.flatnonzero(~mask[b])
        l_row, u_row = lin.rows(b)
        A_m = lin.A[:, k]
        shift = lin.A[:, u_] @ a_free[b, u_] if u_.size else 0.0
        lo = np.where(np.isfinite(l_row), l_row - shift, -np.inf)
        hi = np.where(np.isfinite(u_row), u_row - shift, np.inf)
        t, c, w = target[b, k], center[b, k], 1.0 / var[b, k]
        keep = np.any(A_m != 0, axis=1)
        if not keep.all():                       # rows on unmasked dims only: check, then drop
            if np.any(lo[~keep] > 1e-12) or np.any(hi[~keep] < -1e-12):
                feasible[b] = False
                continue
            A_m, lo, hi = A_m[keep], lo[keep], hi[keep]
        n = k.size
        q_of = lambda x: 0.5 * float(np.sum(w * (x - c) ** 2))
        if A_m.shape[0] == 0:
            a_k, _ = solve_ball_diag(torch.from_numpy(t[None]), torch.from_numpy(c[None]),
                                     torch.from_numpy(var[b, k][None].copy()), torch.ones(1, n, dtype=torch.bool),
                                     torch.tensor([float(budget[b])], dtype=torch.float64))
            out[b, k] = a_k[0].numpy()
            continue

        def P_of(lam):
            return np.diag(2.0 * (1.0 + lam * w))

        def q_lin(lam):
            return -2.0 * (t + lam * w * c)

        solver = _osqp_setup(P_of(0.0), q_lin(0.0), A_m, lo, hi)

        def solve(lam, ref_lam=None):
            if np.isinf(lam):   # minimise the bound alone over the polytope
                P, qv = np.diag(2.0 * w), -2.0 * w * c
            else:
                P, qv = P_of(lam), q_lin(lam)
                if lam > 1.0:   # rescale for conditioning: divide the objective by lam
                    P, qv = P / lam, qv / lam
            solver.update(Px=np.diag(P)[np.arange(n)], q=qv)
            r = solver.solve(raise_error=False)
            return np.asarray(r.x, float)

        x0 = solve(0.0)
        if q_of(x0) <= budget[b] * (1 + tol) + 1e-300:
            out[b, k] = x0
            continue
        xinf = solve(np.inf)
        if q_of(xinf) > budget[b] * (1 + 1e-9) + 1e-14:
            feasible[b] = False
            continue
        lo_l, hi_l = 0.0, 1.0
        x_hi = solve(hi_l)
        it = 0
        while q_of(x_hi) > budget[b] and it < 200:
            lo_l, hi_l = hi_l, hi_l * 10.0
            x_hi = solve(hi_l)
            it += 1
        x = x_hi
        for _ in range(max_iter):
            mid = math.sqrt(lo_l * hi_l) if lo_l > 0 else hi_l / 10.0
            if lo_l == 0 and mid < 1e-12:
                mid = 0.5 * hi_l
            xm = solve(mid)
            if q_of(xm) > budget[b]:
                lo_l = mid
            else:
                hi_l, x = mid, xm
            if hi_l - lo_l <= tol * hi_l:
                break
        out[b, k] = x
    return out, feasible


def cvxpy_reference(target, center, var, mask, budget, a_free, lin: LinearConstraints | None = None):
    """The same per-sample problem with CVXPY (one solve per sample, as the published code does).
    Returns (a (B, d), feasible (B,))."""
    import cvxpy as cp

    B, d = target.shape
    mask = np.broadcast_to(mask, (B, d)).astype(bool)
    var = np.broadcast_to(var, (B, d))
    out = a_free.copy()
    ok = np.ones(B, bool)
    for b in range(B):
        k = np.flatnonzero(mask[b])
        if k.size == 0:
            continue
        x = cp.Variable(k.size)
        cons = [0.5 * cp.sum(cp.multiply(1.0 / var[b, k], cp.square(x - center[b, k]))) <= budget[b]]
        if lin is not None:
            u_ = np.flatnonzero(~mask[b])
            l_row, u_row = lin.rows(b)
            shift = lin.A[:, u_] @ a_free[b, u_] if u_.size else 0.0
            expr = lin.A[:, k] @ x + shift
            for r in range(lin.A.shape[0]):
                if np.isfinite(l_row[r]):
                    cons.append(expr[r] >= l_row[r])
                if np.isfinite(u_row[r]):
                    cons.append(expr[r] <= u_row[r])
        prob = cp.Problem(cp.Minimize(cp.sum_squares(x - target[b, k])), cons)
        try:
            prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, tol_ktratio=1e-10)
        except Exception:  # pragma: no cover - solver failure counts as infeasible
            ok[b] = False
            continue
        if x.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
            ok[b] = False
            continue
        out[b, k] = x.value
    return out, ok


# --------------------------------------------------------------------------------------------
# one inpainting step
# --------------------------------------------------------------------------------------------
@dataclass
class InpaintConfig:
    """How keyframes enter a reverse step. gamma is a float or a schedule f(i, n_steps)."""

    mode: str = "disco"
    bound: str = "excess"
    center: str = "sample"
    gamma: float | Callable[[int, int], float] = GAMMA_DEFAULTS["position"]
    noise_known: bool = True          # Eq. 9 noise on the known part; False: sqrt(abar) * key only
    linear: LinearConstraints | None = None
    linear_last_steps: int = 0        # apply `linear` only on the last K reverse steps (0: all)

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.bound not in BOUNDS:
            raise ValueError(f"bound must be one of {BOUNDS}, got {self.bound!r}")
        if self.center not in CENTERS:
            raise ValueError(f"center must be one of {CENTERS}, got {self.center!r}")

    def gamma_at(self, i: int, n: int) -> float:
        return float(self.gamma(i, n)) if callable(self.gamma) else float(self.gamma)


@dataclass
class InpaintResult:
    a: torch.Tensor                       # (B, d) a_{i-1}
    fallback: torch.Tensor                # (B,) bool: bound empty, followed the model
    active: torch.Tensor                  # (B,) bool: bound active (keyframe outside it)
    stats: dict = field(default_factory=dict)


def known_part(key: torch.Tensor, abar_prev: float, noise: bool, generator=None) -> torch.Tensor:
    """Eq. 9: a_known ~ N(sqrt(abar_{i-1}) a_key, (1 - abar_{i-1}) I); noise=False: the mean."""
    out = math.sqrt(abar_prev) * key
    if noise and abar_prev < 1.0:
        z = torch.randn(key.shape, generator=generator, dtype=key.dtype, device=key.device)
        out = out + math.sqrt(1.0 - abar_prev) * z
    return out


def inpaint_step(cfg: InpaintConfig, a_tilde: torch.Tensor, mu: torch.Tensor, var: torch.Tensor,
                 a_known: torch.Tensor, mask: torch.Tensor, gamma: float,
                 linear: LinearConstraints | None = None) -> InpaintResult:
    """One reverse step's a_{i-1} (Eqs. 6-8 vanilla; Eqs. 11-12 disco).

    a_tilde, mu, a_known: (B, d); var: (B, d), (B, 1) or (1, 1) per-dim variances of Sigma_theta;
    mask: (B, d) or (d,) bool; gamma: the bound of this step. ``linear``: optional rows applied
    exactly (OSQP path) to the samples whose closed-form solution violates them.
    """
    B, d = a_tilde.shape
    mask = mask.to(torch.bool).expand(B, d)
    none_mask = torch.zeros(B, dtype=torch.bool, device=a_tilde.device)
    if cfg.mode == "none" or not bool(mask.any()):
        return InpaintResult(a_tilde, none_mask, none_mask)
    if cfg.mode == "vanilla":
        return InpaintResult(torch.where(mask, a_known, a_tilde), none_mask, mask.any(-1))
    if var.shape[-1] == 1 and linear is None:
        return _inpaint_iso(cfg, a_tilde, mu, var.to(a_tilde.dtype), a_known, mask, gamma)
    var = var.expand(B, d).to(a_tilde.dtype)
    mf = mask.to(a_tilde.dtype)
    if cfg.bound == "nll":
        center = mu
        logdet = torch.log(var.clamp_min(1e-300)).sum(-1)
        gprime = _gamma_vec(gamma, B, a_tilde) - 0.5 * (d * math.log(2 * math.pi) + logdet)   # Eq. 12
        used = 0.5 * (((a_tilde - mu) ** 2 / var) * (1 - mf)).sum(-1)         # unmasked dims at a~
        budget = gprime - used
    else:
        center = a_tilde if cfg.center == "sample" else mu
        budget = _gamma_vec(gamma, B, a_tilde)
    fallback = budget < 0
    a_m, lam = solve_ball_diag(a_known, center, var, mask, budget.clamp_min(0.0))
    a = torch.where(mask, a_m, a_tilde)
    a = torch.where(fallback[:, None], a_tilde, a)
    active = (lam > 0) & ~fallback
    stats = {}
    if linear is not None:
        a_np = a.detach().cpu().double().numpy()
        bad = (linear.violation(a_np) > 1e-9) & ~fallback.cpu().numpy()
        idx = np.flatnonzero(bad)
        stats["linear_solved"] = int(idx.size)
        if idx.size:
            sub = LinearConstraints(linear.A, linear.l[idx] if linear.l.ndim == 2 else linear.l,
                                    linear.u[idx] if linear.u.ndim == 2 else linear.u)
            args_np = (a_known.detach().cpu().double().numpy()[idx], center.detach().cpu().double().numpy()[idx],
                       var.detach().cpu().double().numpy()[idx], mask.cpu().numpy()[idx],
                       budget.clamp_min(0).detach().cpu().double().numpy()[idx],
                       a_tilde.detach().cpu().double().numpy()[idx])
            box = box_rows(sub, d)
            if box is not None:
                sol, feas = solve_ball_box(*args_np, *box)
            else:
                sol, feas = solve_ball_linear(*args_np, sub)
            sol_t = torch.as_tensor(sol, dtype=a.dtype, device=a.device)
            feas_t = torch.as_tensor(feas, device=a.device)
            rows = torch.as_tensor(idx, device=a.device)
            a[rows] = torch.where(feas_t[:, None], sol_t, a_tilde[rows])
            fallback = fallback.clone()
            fallback[rows] = fallback[rows] | ~feas_t
            stats["linear_infeasible"] = int((~feas).sum())
    return InpaintResult(a, fallback, active, stats)


def _gamma_vec(gamma, B: int, like: torch.Tensor) -> torch.Tensor:
    """gamma as a (B,) tensor: a float shared by the batch or one value per sample."""
    return torch.as_tensor(gamma, dtype=like.dtype, device=like.device).expand(B).clone()


def _inpaint_iso(cfg, a_tilde, mu, var, a_known, mask, gamma) -> InpaintResult:
    """Fast path of :func:`inpaint_step` for isotropic Sigma = var I, var: (B, 1): closed form."""
    B, d = a_tilde.shape
    mf = mask.to(a_tilde.dtype)
    if cfg.bound == "nll":
        center = mu
        gprime = _gamma_vec(gamma, B, a_tilde) - 0.5 * d * (math.log(2 * math.pi) + torch.log(var[:, 0]))  # Eq. 12
        budget = gprime - 0.5 * (((a_tilde - mu) ** 2) * (1 - mf)).sum(-1) / var[:, 0]
    else:
        center = a_tilde if cfg.center == "sample" else mu
        budget = _gamma_vec(gamma, B, a_tilde)
    delta = (a_known - center) * mf
    q = 0.5 * (delta * delta).sum(-1) / var[:, 0]
    fallback = budget < 0
    active = (q > budget) & ~fallback
    scale = torch.where(active, torch.sqrt(budget.clamp_min(0) / q.clamp_min(1e-300)), torch.ones_like(q))
    a = torch.where(mask, center + delta * scale[:, None], a_tilde)
    a = torch.where(fallback[:, None], a_tilde, a)
    return InpaintResult(a, fallback, active)


def key_deviation(a: torch.Tensor, key: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """D_key (Eq. 11, L2): sqrt(sum_{m=1} (a - key)^2) per sample. (B, d) -> (B,)."""
    mask = mask.to(torch.bool).expand_as(a)
    return torch.sqrt((((a - key) ** 2) * mask).sum(-1))


class InpaintHook:
    """Step hook for :func:`disco_core.diffusion.sampling.sample` that applies ``cfg`` each step.

    key: (B, d) or (d,) keyframe at the data level (x_0), mask: (B, d) or (d,) bool. Per reverse
    step the known part is Eq. 9 at level i_prev, gamma follows ``cfg.gamma`` (float or schedule).
    Counts, per sample, the steps where the bound was empty (``fallback_steps``) and active."""

    def __init__(self, cfg: InpaintConfig, key: torch.Tensor, mask: torch.Tensor, generator=None):
        self.cfg, self.key, self.mask, self.generator = cfg, key, mask.to(torch.bool), generator
        self.fallback_steps = None
        self.active_steps = None
        self.solve_seconds = 0.0
        self.n_steps = 0

    def set_key(self, key: torch.Tensor, mask: torch.Tensor | None = None):
        self.key = key
        if mask is not None:
            self.mask = mask.to(torch.bool)

    def __call__(self, info) -> torch.Tensor:
        import time

        B, d = info.a_tilde.shape
        if self.fallback_steps is None:
            self.fallback_steps = torch.zeros(B, dtype=torch.long)
            self.active_steps = torch.zeros(B, dtype=torch.long)
        if self.cfg.mode == "none":
            return info.a_tilde
        t0 = time.perf_counter()
        key = self.key.to(info.a_tilde.dtype).expand(B, d)
        known = known_part(key, info.abar_prev, self.cfg.noise_known, self.generator)
        gamma = self.cfg.gamma_at(info.n_steps - info.k, info.n_steps)
        lin = None
        if self.cfg.linear is not None and (self.cfg.linear_last_steps <= 0
                                            or info.n_steps - info.k <= self.cfg.linear_last_steps):
            lin = self.cfg.linear
        res = inpaint_step(self.cfg, info.a_tilde, info.mu, info.var, known, self.mask, gamma, linear=lin)
        self.fallback_steps += res.fallback.long().cpu()
        self.active_steps += res.active.long().cpu()
        self.solve_seconds += time.perf_counter() - t0
        self.n_steps += 1
        return res.a
