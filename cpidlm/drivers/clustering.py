"""A second driver categorization: clusters of identified parameters, and its agreement
with the threshold categories.

Parameter vectors (per-driver ARX coefficients, or calibrated IDM parameters) are
standardised per component and clustered by k-means (Lloyd's algorithm, k-means++ seeding,
the best of ``n_init`` restarts). Agreement with the threshold categories:

- the contingency table (categories x clusters);
- the *matched accuracy*: clusters mapped one-to-one onto categories to maximise the
  drivers on the diagonal (Hungarian assignment), then the share of drivers on it;
- the adjusted Rand index (Hubert and Arabie 1985): 0 for chance, 1 for identical
  partitions, independent of label names.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment
from scipy.special import comb

from cpidlm.data.errors import DataError


def standardise(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(z, mean, std)`` per column of x (N, d); constant columns keep std 1."""
    mean, std = x.mean(axis=0), x.std(axis=0)
    std = np.where(std < 1e-12, 1.0, std)
    return (x - mean) / std, mean, std


def kmeans(
    x: np.ndarray, k: int, n_init: int = 20, max_iter: int = 300, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, float]:
    """k-means on rows of x (N, d).

    Returns:
        ``(labels (N,), centres (k, d), inertia)`` of the best restart.
    """
    n = len(x)
    if not 1 <= k <= n:
        raise DataError("clustering", f"cannot make {k} clusters of {n} drivers")
    rng = np.random.default_rng(seed)
    best = (None, None, np.inf)
    for _ in range(n_init):
        centres = [x[rng.integers(n)]]
        for _ in range(1, k):  # k-means++: next centre with probability ~ squared distance
            d2 = np.min(((x[:, None] - np.array(centres)[None]) ** 2).sum(-1), axis=1)
            total = d2.sum()
            pick = rng.choice(n, p=d2 / total) if total > 0 else rng.integers(n)
            centres.append(x[pick])
        c = np.array(centres, dtype=float)
        labels = np.full(n, -1)
        for _ in range(max_iter):
            d2 = ((x[:, None] - c[None]) ** 2).sum(-1)
            new = d2.argmin(axis=1)
            if (new == labels).all():
                break
            labels = new
            for j in range(k):
                if (labels == j).any():
                    c[j] = x[labels == j].mean(axis=0)
        inertia = float(((x - c[labels]) ** 2).sum())
        if inertia < best[2]:
            best = (labels.copy(), c.copy(), inertia)
    return best


def adjusted_rand_index(a: Sequence, b: Sequence) -> float:
    """Adjusted Rand index of two labelings of the same items."""
    table = pd.crosstab(pd.Series(list(a)), pd.Series(list(b))).to_numpy()
    n = table.sum()
    sum_ij = comb(table, 2).sum()
    sum_a, sum_b = comb(table.sum(axis=1), 2).sum(), comb(table.sum(axis=0), 2).sum()
    expected = sum_a * sum_b / comb(n, 2)
    maximum = 0.5 * (sum_a + sum_b)
    return float((sum_ij - expected) / (maximum - expected)) if maximum != expected else 1.0


def agreement(categories: Sequence[str], clusters: Sequence[int]) -> dict:
    """Contingency table, cluster -> category matching, matched accuracy and ARI."""
    cats, clus = (
        pd.Series(list(categories), name="category"),
        pd.Series(list(clusters), name="cluster"),
    )
    table = pd.crosstab(cats, clus)
    rows, cols = linear_sum_assignment(-table.to_numpy())
    mapping = {int(table.columns[c]): str(table.index[r]) for r, c in zip(rows, cols, strict=True)}
    matched = sum(int(table.iloc[r, c]) for r, c in zip(rows, cols, strict=True))
    return {
        "contingency": table,
        "mapping": mapping,
        "matched_accuracy": matched / len(cats),
        "ari": adjusted_rand_index(cats, clus),
    }
