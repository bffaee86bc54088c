"""Neighborhoods and normals shared by the baseline saliency methods (private to the package)."""

from __future__ import annotations

import numpy as np

from cchsal._validate import length_unit

#: Rows of neighbor coordinates held at once by the chunked k-nearest-neighbor passes.
CHUNK_ENTRIES = 1_000_000


def chunks(n: int, k: int):
    """Slices of at most ``CHUNK_ENTRIES // k`` rows covering ``range(n)``."""
    step = max(64, CHUNK_ENTRIES // max(k, 1))
    for start in range(0, n, step):
        yield slice(start, min(n, start + step))


def vertex_normals(points, faces) -> np.ndarray:
    """Area-weighted vertex normals of a mesh (unit length; zero where a vertex has no face)."""
    # in the power-of-two unit of length_unit: the same bits, no overflow of the squared norms
    corners = (points * length_unit(points))[faces]
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = np.zeros_like(points)
    for c in range(3):
        np.add.at(normals, faces[:, c], face_normals)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def pca_normals(points, tree, k: int) -> np.ndarray:
    """Unit normals from the smallest-eigenvalue eigenvector of each point's k-neighborhood.

    Oriented away from the centroid of the cloud (outward for star-shaped objects).
    """
    n = len(points)
    k = min(k, n)
    normals = np.empty_like(points)
    for rows in chunks(n, k):
        _, index = tree.query(points[rows], k=k)
        index = index.reshape(len(index), -1)
        local = points[index]
        local = local - local.mean(axis=1, keepdims=True)
        covariance = np.einsum("nki,nkj->nij", local, local)
        _, vectors = np.linalg.eigh(covariance)
        normals[rows] = vectors[:, :, 0]
    outward = points - points.mean(axis=0)
    flip = np.einsum("ij,ij->i", normals, outward) < 0
    normals[flip] *= -1.0
    return normals


def referenced(faces, n: int) -> np.ndarray:
    """Mask of the vertices that some face uses."""
    used = np.zeros(n, dtype=bool)
    used[faces.reshape(-1)] = True
    return used


def point_areas(points, faces, tree, k: int) -> np.ndarray:
    """Surface area each point stands for, so that sums over points become area integrals.

    With faces: a third of the area of every incident triangle (a vertex without a face
    gets the median of the others). Without: ``pi d_k^2 / k`` with ``d_k`` the distance to
    the ``k``-th nearest neighbor (the disc of the k nearest points, shared among them).
    Both are only ever used as relative weights.
    """
    n = len(points)
    if faces is not None and len(faces):
        corners = points[faces]
        face_area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
        area = np.zeros(n)
        for c in range(3):
            np.add.at(area, faces[:, c], face_area / 3.0)
        used = area > 0
        if used.any() and not used.all():
            area[~used] = np.median(area[used])
    else:
        k = min(k, n - 1)
        area = np.empty(n)
        for rows in chunks(n, k + 1):
            distance, _ = tree.query(points[rows], k=k + 1)
            area[rows] = np.pi * distance.reshape(len(distance), -1)[:, -1] ** 2 / k
    if not np.any(area > 0):
        return np.ones(n)
    # coincident points: the smallest positive area, so that no point is weightless
    return np.maximum(area, np.min(area[area > 0]))
