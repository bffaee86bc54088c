"""Pairs across a tile boundary, visited once: both ends credited by the tile that visits them.

A pair ``(i, j)`` with ``i`` in tile A and ``j`` in tile B is visited only by the tile
with the smaller number (A < B), from A's core point ``i`` to its halo point ``j``: its
two ordered pairs go to H there (:func:`cross_histogram`: ``P + P^T`` of the one-sided
count), and its eq. 5 terms go to both ends (:func:`cross_saliency_sums`: the sums of
``i`` returned with the tile's own, those of ``j`` returned apart and added to ``j``'s in
the assembly). Every sum is an integer, so the result does not depend on which tile
visits a pair, nor in what order.
"""

from __future__ import annotations

import numpy as np

from cchsal.cch import kept_saliency_sums, partial_histogram
from cchsal.neighbors import RadiusGrid

__all__ = ["cross_histogram", "cross_saliency_sums"]


def cross_histogram(centers, center_bins, grid: RadiusGrid, neighbor_bins, bins: int) -> np.ndarray:
    """Eq. 1 over the pairs from ``centers`` to the grid's points, both orders counted.

    Parameters
    ----------
    centers : (c, 3) float
        Points of one tile (none of them in the grid).
    center_bins : (c,) int
    grid : RadiusGrid
        Points of other tiles.
    neighbor_bins : (m,) int
        In the grid's input order.
    bins : int

    Returns
    -------
    H : (bins, bins) int64
        ``P + P^T`` where ``P[m, n]`` counts the pairs (center of bin m, grid point of bin
        n) within the grid's radius: symmetric, each unordered pair counted twice, as eq. 1
        counts it.

    Raises
    ------
    ValueError, TypeError
        As :func:`cchsal.cch.partial_histogram`.
    """
    one_sided = partial_histogram(centers, center_bins, grid, neighbor_bins, bins)
    return one_sided + one_sided.T


def cross_saliency_sums(centers, center_bins, grid: RadiusGrid, neighbor_bins, kept):
    """The integer sums of eq. 5 over the pairs from ``centers`` (one tile's points) to the
    grid's (other tiles'), for both ends: :func:`cchsal.cch.kept_saliency_sums` with
    ``both_ends=True`` and ``kept`` the :func:`cchsal.cch.kept_counts` of the global H.

    Returns
    -------
    center_kept, center_hsum : (c,) int64
        In the order of ``centers``.
    neighbor_kept, neighbor_hsum : (m,) int64
        In the grid's input order.
    """
    return kept_saliency_sums(centers, center_bins, grid, neighbor_bins, kept, both_ends=True)
