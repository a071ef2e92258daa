"""Joint probabilistic data association: marginal association probabilities beta (docs/reference_task.md, step 3).

Shared by the JPDAF (:mod:`.jpdaf`) and the sample-based JPDAF (:mod:`.sjpdaf`);
only the per-pair likelihoods differ (Gaussian innovation vs. particle average).

A joint event ``theta`` assigns each measurement to at most one track (or to
clutter) and each track to at most one measurement (Bar-Shalom & Fortmann). With

.. math::

    L_{tj} = \\frac{P_{D,t}\\, g_{tj}}{\\lambda\\, (1 - P_{D,t} P_G)}

(``g_tj`` the likelihood of measurement ``j`` under track ``t``, ``lambda`` the
clutter density) its probability is ``P(theta) ∝ prod_{(t,j) in theta} L_tj``,
and the marginals are ``beta_tj = sum_{theta ∋ (t,j)} P(theta) / sum_theta P(theta)``,
``beta_t0 = 1 - sum_j beta_tj`` (track ``t`` not detected).

Gating splits tracks and measurements into independent groups (connected
components of the gate matrix). Per group:

* **exact** enumeration of all feasible joint events when their number is at
  most ``max_exact_events``;
* otherwise the **k best joint events by Murty's algorithm** (ranked
  assignments on ``-log L`` with one private "missed" column per track, each
  solved with scipy's ``linear_sum_assignment``), normalised over those ``k``.
  The cost grows with ``k`` and the group size polynomially instead of
  exponentially, so many people close together stay fast.
"""

from __future__ import annotations

import heapq

import numpy as np
from scipy.optimize import linear_sum_assignment

_BIG = 1e9


def gate_groups(gated: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Connected components of the (T, M) gate matrix: list of (track indices, measurement indices)."""
    T, M = gated.shape
    parent = list(range(T + M))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for t, j in zip(*np.nonzero(gated), strict=True):
        ra, rb = find(int(t)), find(T + int(j))
        if ra != rb:
            parent[ra] = rb
    groups: dict[int, tuple[list[int], list[int]]] = {}
    for t in range(T):
        groups.setdefault(find(t), ([], []))[0].append(t)
    for j in range(M):
        r = find(T + j)
        if r in groups:
            groups[r][1].append(j)
    return [(np.array(ts), np.array(js, dtype=int)) for ts, js in groups.values()]


def _exact(L: np.ndarray) -> np.ndarray:
    """Marginals over all feasible joint events of one group; L (T, M) with 0 = outside gate."""
    T, M = L.shape
    beta = np.zeros((T, M + 1))
    options = [np.flatnonzero(L[t] > 0) for t in range(T)]
    total = 0.0
    used = np.zeros(M, dtype=bool)
    assign = [-1] * T

    def rec(t: int, w: float) -> None:
        nonlocal total
        if t == T:
            total += w
            for tt, j in enumerate(assign):
                beta[tt, j + 1] += w  # j = -1 -> column 0 (missed)
            return
        assign[t] = -1
        rec(t + 1, w)
        for j in options[t]:
            if not used[j]:
                used[j] = True
                assign[t] = int(j)
                rec(t + 1, w * L[t, j])
                used[j] = False
        assign[t] = -1

    rec(0, 1.0)
    return beta / total


def _solve(cost: np.ndarray) -> tuple[float, np.ndarray] | None:
    rows, cols = linear_sum_assignment(cost)
    c = cost[rows, cols].sum()
    if c >= _BIG / 2:
        return None
    return c, cols


def _murty(L: np.ndarray, k: int) -> np.ndarray:
    """Marginals over the k most probable joint events (Murty's ranked assignment)."""
    T, M = L.shape
    with np.errstate(divide="ignore"):
        cost_tm = np.where(L > 0, -np.log(np.where(L > 0, L, 1.0)), _BIG)
    miss = np.full((T, T), _BIG)
    np.fill_diagonal(miss, 0.0)
    base = np.hstack([cost_tm, miss])  # column M + t = track t missed
    first = _solve(base)
    beta = np.zeros((T, M + 1))
    if first is None:
        beta[:, 0] = 1.0
        return beta
    heap: list = [(first[0], 0, first[1], base)]
    counter = 1
    events: list[tuple[float, np.ndarray]] = []
    while heap and len(events) < k:
        c, _, cols, cost = heapq.heappop(heap)
        events.append((c, cols))
        # partition: for the i-th row, forbid its assignment and fix the rows before it
        fixed = cost.copy()
        for t in range(T):
            sub = fixed.copy()
            sub[t, cols[t]] = _BIG
            sol = _solve(sub)
            if sol is not None:
                heapq.heappush(heap, (sol[0], counter, sol[1], sub))
                counter += 1
            # fix row t to its assignment for the following partitions
            keep = fixed[t, cols[t]]
            fixed[t, :] = _BIG
            fixed[:, cols[t]] = _BIG
            fixed[t, cols[t]] = keep
    costs = np.array([c for c, _ in events])
    w = np.exp(-(costs - costs.min()))
    for wi, (_, cols) in zip(w, events, strict=True):
        for t, col in enumerate(cols):
            beta[t, col + 1 if col < M else 0] += wi
    return beta / w.sum()


def association_probabilities(
    likelihood: np.ndarray,
    detection_probability: np.ndarray,
    gate_probability: float,
    clutter_density: float,
    max_exact_events: int = 2000,
    k_best: int = 64,
) -> tuple[np.ndarray, dict]:
    """beta (T, M + 1) from pair likelihoods g (T, M); column 0 = track not detected.

    likelihood: g_tj [1/m^2], 0 outside the gate; detection_probability: P_D,t (T,);
    gate_probability: P_G; clutter_density: lambda [1/m^2].
    Returns beta and a small dict of statistics (groups, largest group, method used).
    """
    g = np.asarray(likelihood, dtype=float)
    T, M = g.shape
    beta = np.zeros((T, M + 1))
    beta[:, 0] = 1.0
    stats = {"groups": 0, "largest": 0, "murty_groups": 0}
    if T == 0 or M == 0:
        return beta, stats
    pd = np.clip(np.asarray(detection_probability, dtype=float), 0.0, 0.999)
    L = pd[:, None] * g / (clutter_density * (1.0 - pd * gate_probability))[:, None]
    for ts, js in gate_groups(g > 0):
        if len(js) == 0:
            continue
        stats["groups"] += 1
        stats["largest"] = max(stats["largest"], len(ts))
        Lg = L[np.ix_(ts, js)]
        n_events = float(np.prod([1.0 + np.count_nonzero(row) for row in Lg]))
        if n_events <= max_exact_events:
            b = _exact(Lg)
        else:
            stats["murty_groups"] += 1
            b = _murty(Lg, k_best)
        beta[ts, 0] = b[:, 0]
        beta[np.ix_(ts, js + 1)] = b[:, 1:]
    return beta, stats
