"""Move per-element values between vertices, faces and other point sets.

Saliency is computed per vertex (or per point of a cloud); ground truth and other fields
may live on faces or on another sampling of the same surface. Three transfers cover
every case :mod:`cchsal.evaluate` and the method comparison need:

- :func:`vertex_to_face`: a face's value is the mean of its three corners (the convention
  of eye-tracking mesh benchmarks, which score per face).
- :func:`face_to_vertex`: a vertex's value is the area-weighted mean of its incident faces.
- :func:`nearest_transfer`: each target point takes the value of the nearest source point
  (for point clouds, and between two samplings of one surface).

>>> import numpy as np
>>> faces = np.array([[0, 1, 2]])
>>> vertex_to_face(np.array([0.0, 3.0, 6.0]), faces)
array([3.])
"""

from __future__ import annotations

import numpy as np

from cchsal._validate import as_faces, as_points, as_values

__all__ = ["face_areas", "face_to_vertex", "nearest_transfer", "vertex_to_face"]


def face_areas(points, faces) -> np.ndarray:
    """Area of every triangle of ``points`` (n, 3) and ``faces`` (f, 3): (f,) float64.

    Raises ValueError for bad shapes or face indices out of range.
    """
    points = as_points(points)
    faces = as_faces(faces, len(points))
    corners = points[faces]
    return 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)


def vertex_to_face(values, faces) -> np.ndarray:
    """Per-face values: the mean of the values at each face's three corners.

    Parameters
    ----------
    values : (n,) float
        One value per vertex.
    faces : (f, 3) int
        Indices into ``values``.

    Returns
    -------
    (f,) float64

    Raises
    ------
    ValueError
        ``values`` not finite or not 1-D; ``faces`` not (f, 3) or indexing past ``values``.
    TypeError
        Values that are not numbers or faces that are not integers.

    Examples
    --------
    >>> vertex_to_face([1.0, 2.0, 3.0, 4.0], [[0, 1, 2], [1, 2, 3]])
    array([2., 3.])
    """
    values = np.asarray(values)
    if values.ndim != 1:
        raise ValueError(f"values must have shape (n,), one per vertex; got {values.shape}")
    values = as_values(values, len(values), "values")
    faces = as_faces(faces, len(values))
    return values[faces].mean(axis=1)


def face_to_vertex(values, points, faces) -> np.ndarray:
    """Per-vertex values: the area-weighted mean of the values of the incident faces.

    ``v_i = sum_{f ∋ i} A_f x_f / sum_{f ∋ i} A_f``. A vertex whose incident faces all
    have zero area takes their plain mean; a vertex with no incident face (unreferenced)
    takes the value of the face whose centroid is nearest.

    Parameters
    ----------
    values : (f,) float
        One value per face.
    points : (n, 3) float
    faces : (f, 3) int

    Returns
    -------
    (n,) float64
        Raises ValueError for shapes that do not match (``values`` must have one entry per
        face), non-finite values, or a mesh without faces.

    Examples
    --------
    >>> points = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
    >>> face_to_vertex([1.0, 3.0], points, [[0, 1, 2], [1, 3, 2]])
    array([1., 2., 2., 3.])
    """
    points = as_points(points)
    faces = as_faces(faces, len(points))
    if len(faces) == 0:
        raise ValueError("faces must hold at least one triangle to transfer face values to vertices")
    values = as_values(values, len(faces), "values")
    n = len(points)
    area = face_areas(points, faces)
    corner_faces = np.repeat(np.arange(len(faces)), 3)
    corner_vertices = faces.reshape(-1)
    weight = np.bincount(corner_vertices, weights=area[corner_faces], minlength=n)
    weighted = np.bincount(corner_vertices, weights=(area * values)[corner_faces], minlength=n)
    count = np.bincount(corner_vertices, minlength=n)
    plain = np.bincount(corner_vertices, weights=values[corner_faces], minlength=n)
    out = np.empty(n)
    has_area = weight > 0
    out[has_area] = weighted[has_area] / weight[has_area]
    only_flat = ~has_area & (count > 0)
    out[only_flat] = plain[only_flat] / count[only_flat]
    orphan = count == 0
    if orphan.any():
        from scipy.spatial import cKDTree

        centroids = points[faces].mean(axis=1)
        _, nearest = cKDTree(centroids).query(points[orphan])
        out[orphan] = values[nearest]
    return out


def nearest_transfer(values, source_points, target_points, *, workers: int = -1) -> np.ndarray:
    """Values at ``target_points``: each takes the value of its nearest source point.

    Parameters
    ----------
    values : (n,) float
        One value per source point.
    source_points : (n, 3) float
    target_points : (m, 3) float
    workers : int
        Threads for the k-d tree query (``-1``: all cores).

    Returns
    -------
    (m,) float64

    Raises
    ------
    ValueError
        ``values`` not one per source point, non-finite values or coordinates.

    Examples
    --------
    >>> nearest_transfer([1.0, 2.0], [[0, 0, 0], [1, 0, 0]], [[0.9, 0, 0], [0.2, 0, 0]])
    array([2., 1.])
    """
    from scipy.spatial import cKDTree

    source_points = as_points(source_points, "source_points")
    target_points = as_points(target_points, "target_points")
    values = as_values(values, len(source_points), "values")
    _, nearest = cKDTree(source_points).query(target_points, workers=workers)
    return values[nearest]
