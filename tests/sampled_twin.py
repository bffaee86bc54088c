"""The sampled regional CCH (cchsal.ball_sampling's definition) written out independently.

Brute force from the definition in the words of docs/neighbors.md: the hash in Python
integers, the balls by all N² distances (or, for the accuracy study at larger N, by
scipy's cKDTree), the levels by counting, the sums in float64. Nothing here calls the
kernels it checks.
"""

from __future__ import annotations

import numpy as np

MASK = (1 << 64) - 1


def splitmix64(x: int) -> int:
    z = (x + 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def levels_twin(n: int, seed: int = 0) -> np.ndarray:
    """l_j = leading zeros of the top 32 bits of splitmix64(j XOR splitmix64(seed))."""
    key = splitmix64(seed)
    return np.array([32 - (splitmix64(j ^ key) >> 32).bit_length() for j in range(n)], dtype=np.int64)


def ball_pairs(points, radius, *, tree: bool = False, block: int = 512):
    """(i, j, |p_i - p_j|^2) of the ordered pairs within ``radius`` (i = j included), by blocks of centers."""
    points = np.asarray(points, float)
    n = len(points)
    r2 = radius * radius
    if tree:
        from scipy.spatial import cKDTree

        t = cKDTree(points)
        for start in range(0, n, 5000):
            lists = t.query_ball_point(points[start : start + 5000], radius * (1 + 1e-9))
            sizes = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
            i = np.repeat(np.arange(start, start + len(lists)), sizes)
            j = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])
            d = np.zeros(len(i))
            for axis in range(3):
                d += (points[i, axis] - points[j, axis]) ** 2
            keep = d <= r2  # the closed ball in the kernels' float64 arithmetic
            yield i[keep], j[keep], d[keep]
    else:
        for start in range(0, n, block):
            c = points[start : start + block]
            d2 = np.zeros((len(c), n))
            for axis in range(3):
                d2 += np.subtract.outer(c[:, axis], points[:, axis]) ** 2
            i, j = np.nonzero(d2 <= r2)
            yield i + start, j, d2[i, j]


def center_levels(i, j, n, levels, m, first=0, start=None):
    """L_c = the smallest L >= start_c (default 0) with #{j in B(c), j != c, l_j >= L} <= m, for the
    centers c = first..first + n - 1."""
    other = i != j
    counts = np.zeros((n, 34), dtype=np.int64)
    np.add.at(counts, (i[other] - first, levels[j[other]]), 1)
    at_least = counts[:, ::-1].cumsum(1)[:, ::-1]  # at_least[c, L] = #{l_j >= L}
    fits = at_least <= m
    if start is not None:
        fits &= np.arange(34)[None, :] >= np.asarray(start)[first : first + n, None]
    return np.argmax(fits, axis=1)


def sample(blocks, n, levels, m, start=None):
    """The sample A(i) of every center as pairs (i, j, d2), and the levels L_i (each >= start_i if given)."""
    level = np.zeros(n, dtype=np.int64)
    out_i, out_j, out_d = [], [], []
    for i, j, d in blocks:
        lo, hi = int(i.min()), int(i.max()) + 1
        level[lo:hi] = center_levels(i, j, hi - lo, levels, m, lo, start)
        keep = (i != j) & (levels[j] >= level[i])
        out_i.append(i[keep]), out_j.append(j[keep]), out_d.append(d[keep])
    return np.concatenate(out_i), np.concatenate(out_j), np.concatenate(out_d), level


def quantize_uniform(curvature, k):
    g = np.asarray(curvature, float)
    if not g.max() > g.min():
        return np.zeros(len(g), dtype=np.int64)
    return np.minimum(np.floor((g - g.min()) / (g.max() - g.min()) * k), k - 1).astype(np.int64)


def sampled_regional(points, curvature, radius, k, neighbors, *, spread=0.5, seed=0, tree=False, details=False,
                     exact_histogram=None, information_neighbors=None):
    """Steps 1-6 of the definition: the sampled regional CCH saliency, in float64.

    ``neighbors = M`` bounds the spread's sample; the histogram's and the information's
    hold at most ``ceil(M / 4)`` (``information_neighbors`` overrides it). ``exact_histogram``:
    use this H instead of the sampled one (a diagnostic of the study).
    """
    m = (neighbors + 3) // 4 if information_neighbors is None else information_neighbors
    spread_m = neighbors
    points = np.asarray(points, float)
    n = len(points)
    b = quantize_uniform(curvature, k)
    levels = levels_twin(n, seed)
    i, j, d, level = sample(ball_pairs(points, radius, tree=tree), n, levels, m)
    weight = np.exp2(level).astype(np.int64)
    u = np.zeros((k, k), dtype=np.int64)
    np.add.at(u, (b, b), 1)
    np.add.at(u, (b[i], b[j]), weight[i])
    h = u + u.T if exact_histogram is None else np.asarray(exact_histogram)
    p = h / h.sum()
    w = np.zeros_like(p)
    w[h > 0] = -np.log(p[h > 0])
    s = np.bincount(i, weights=w[b[i], b[j]], minlength=n)
    c = np.bincount(i, minlength=n)
    s0 = (w[b, b] + weight * s) / (1.0 + weight * c)
    out = {"levels": levels, "center_levels": level, "sample_sizes": c, "histogram": h, "information": s0}
    if spread == 0:
        result = s0
    else:
        sigma = spread * radius
        # step 6: the spread's level, from two levels below the center's level for m on the spread's ball
        spread_ball = list(ball_pairs(points, 2.0 * sigma, tree=tree))
        ball_level = level if 2.0 * sigma == radius else sample(spread_ball, n, levels, m)[3]
        start = np.maximum(ball_level - 2, 0)
        i, j, d, level = sample(spread_ball, n, levels, spread_m, start)
        weight = np.exp2(level)
        out["spread_starts"] = start
        g = np.exp(-d / (2.0 * sigma * sigma))
        num = np.bincount(i, weights=g * s0[j], minlength=n)
        den = np.bincount(i, weights=g, minlength=n)
        result = (s0 + weight * num) / (1.0 + weight * den)
        out["spread_levels"] = level
        out["spread_sample_sizes"] = np.bincount(i, minlength=n)
    return (result, out) if details else result
