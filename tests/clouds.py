"""Random test clouds shared by the kernels' brute-force tests (test_cch, test_lee, test_smooth)."""

from __future__ import annotations

import numpy as np


def random_cloud(rng, n, kind, *, clusters=5, extent=10.0, offset=1000.0, scale=0.3, duplicates=20):
    """``n`` points of one ``kind``: ``"cube"`` (uniform in the unit cube), ``"sphere"`` (on the
    unit sphere), else uneven Gaussian clusters far from the origin (``clusters`` centers in a
    cube of side ``extent`` at ``offset``, standard deviation ``scale``) whose first
    ``n // duplicates`` points repeat the next ones."""
    if kind == "cube":
        return rng.random((n, 3))
    if kind == "sphere":
        v = rng.normal(size=(n, 3))
        return v / np.linalg.norm(v, axis=1, keepdims=True)
    centers = rng.random((clusters, 3)) * extent + offset
    pts = centers[rng.integers(0, clusters, n)] + rng.normal(scale=scale, size=(n, 3))
    pts[: n // duplicates] = pts[n // duplicates : 2 * (n // duplicates)]
    return pts


def bump_precision(kind, saliency_of):
    """Mean share of the top 10 % of ``saliency_of(points, faces)`` that lies on the bumps of
    :func:`cchsal.synthetic.bumpy_sphere` (``kind="mesh"``) or its 10,000-point cloud
    (``"cloud"``) under 1 % noise, over two seeds."""
    from cchsal import synthetic

    precision = []
    for seed in (0, 1):
        if kind == "mesh":
            points, faces, mask = synthetic.bumpy_sphere(subdivisions=5, rng=seed)
        else:
            (points, mask), faces = synthetic.bumpy_sphere_cloud(10000, rng=seed), None
        points = synthetic.add_noise(points, 0.01, 1000 + seed)
        s = saliency_of(points, faces)
        top = np.argsort(-s, kind="stable")[: len(s) // 10]
        precision.append(mask[top].mean())
    return float(np.mean(precision))
