"""Curvature magnitude as saliency: ``|H|`` and ``|K|``, the simplest baselines.

Plain curvature is what most saliency papers compare with first (Lee et al. 2005 argue
against it; the eye-tracking benchmarks report it as a baseline). Both functions use the
package's estimators (:func:`cchsal.curvature.mean_curvature`,
:func:`cchsal.curvature.gaussian_curvature`), so they work on meshes and point clouds
alike with ``curvature="auto"`` (the quadric fit).

References
----------
C. H. Lee, A. Varshney, D. W. Jacobs, "Mesh saliency", ACM SIGGRAPH 2005 (curvature as
the comparison baseline).

M. Meyer, M. Desbrun, P. Schröder, A. H. Barr, "Discrete differential-geometry operators
for triangulated 2-manifolds", VisMath 2003 (the mesh estimators).
"""

from __future__ import annotations

import numpy as np

from cchsal._validate import as_mesh
from cchsal.curvature import curvature_values

__all__ = ["abs_gaussian_curvature_saliency", "abs_mean_curvature_saliency"]


def _magnitude(points, faces, curvature, kind, method):
    """|curvature| with the estimator name (or the values) resolved as every method does."""
    points, faces = as_mesh(points, faces)
    values, _ = curvature_values(points, faces, curvature, kind=kind, method=method)
    return np.abs(values)


def abs_mean_curvature_saliency(points, faces=None, *, curvature="auto") -> np.ndarray:
    """``|H|``: the magnitude of the mean curvature at every point.

    Parameters
    ----------
    points : (n, 3) float
    faces : (f, 3) int, optional
        Without faces the input is a point cloud.
    curvature : str or (n,) float
        A :func:`cchsal.curvature.mean_curvature` estimator (``"auto"``, ``"quadric"``,
        ``"cotangent"`` for meshes) or the signed mean curvature itself.

    Returns
    -------
    (n,) float64
        ``>= 0``; ``1/R`` everywhere on a sphere of radius R.

    Raises
    ------
    ValueError
        Bad shapes; an estimator that needs faces on a point cloud; fewer than 6 points
        for the quadric fit; given values of the wrong length.

    Examples
    --------
    >>> from cchsal.synthetic import sphere_mesh
    >>> points, faces = sphere_mesh(2.0, subdivisions=3)
    >>> s = abs_mean_curvature_saliency(points, faces)
    >>> bool(abs(s.mean() / 0.5 - 1) < 0.1)  # within the fit's error on a faceted sphere
    True
    """
    return _magnitude(points, faces, curvature, "mean", "absh")


def abs_gaussian_curvature_saliency(points, faces=None, *, curvature="auto") -> np.ndarray:
    """``|K|``: the magnitude of the Gaussian curvature at every point (``1/R²`` on a sphere of radius R).

    ``points`` and ``faces`` as in :func:`abs_mean_curvature_saliency`; ``curvature`` a
    :func:`cchsal.curvature.gaussian_curvature` estimator (``"auto"``, ``"quadric"``,
    ``"angle_defect"`` for meshes) or the Gaussian curvature itself. Returns (n,) float64
    ``>= 0``; raises as :func:`abs_mean_curvature_saliency`.

    >>> from cchsal.synthetic import sphere_mesh
    >>> s = abs_gaussian_curvature_saliency(*sphere_mesh(2.0, subdivisions=3))
    >>> bool(abs(s.mean() / 0.25 - 1) < 0.15)  # within the fit's error on a faceted sphere
    True
    """
    return _magnitude(points, faces, curvature, "gaussian", "absk")
