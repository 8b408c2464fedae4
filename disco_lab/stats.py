"""Success rates with standard errors clustered by object instance.

An evaluation's trials are not independent: the 100 trials of a family come from 5 instances, and
trials on the same instance succeed or fail together far more than trials on different ones. The
binomial error sqrt(p (1 - p) / n) treats them as 100 independent draws and is too small. The
cluster-robust (sandwich) variance of a ratio estimator treats each instance as one draw:

    p = sum_c ok_c / sum_c n_c
    Var(p) = C / (C - 1) * sum_c (ok_c - p n_c)^2 / (sum_c n_c)^2        (C clusters)

with ok_c, n_c the successes and trials of cluster c (Cameron & Miller 2015, "A practitioner's
guide to cluster-robust inference", eq. for the CR1 small-sample factor C / (C - 1)). With one
trial per cluster it is the binomial error times sqrt(C / (C - 1)); when every cluster's trials
agree it is the error of C draws, not of sum n_c.
"""
from __future__ import annotations

import math
from collections import defaultdict


def cluster_counts(records, key: str = "idx") -> dict:
    """{cluster: (ok, n)} summed over ``records`` (dicts with ``ok``, ``n`` and the cluster ``key``)."""
    acc = defaultdict(lambda: [0, 0])
    for r in records:
        acc[r[key]][0] += r["ok"]
        acc[r[key]][1] += r["n"]
    return {c: (ok, n) for c, (ok, n) in acc.items()}


def clustered_rate(counts: dict) -> dict:
    """dict(success, se, n, clusters, se_binomial) of the pooled success rate over clusters
    ``counts`` = {cluster: (ok, n)}; se is the cluster-robust error above (0 with one cluster:
    it cannot be estimated, and the binomial error is reported beside it)."""
    n_tot = sum(n for _, n in counts.values())
    if n_tot == 0:
        raise ValueError("counts: no trials")
    p = sum(ok for ok, _ in counts.values()) / n_tot
    C = sum(1 for _, n in counts.values() if n > 0)
    binom = math.sqrt(max(p * (1 - p), 0.0) / n_tot)
    if C < 2:
        return dict(success=p, se=float("nan"), n=n_tot, clusters=C, se_binomial=binom)
    resid = sum((ok - p * n) ** 2 for ok, n in counts.values())
    se = math.sqrt(C / (C - 1) * resid) / n_tot
    return dict(success=p, se=se, n=n_tot, clusters=C, se_binomial=binom)
