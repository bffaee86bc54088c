"""Saliency baselines a user compares the CCH with, each from its paper.

Every function takes ``points (n, 3)`` and ``faces (f, 3)`` or ``None`` and returns one
float64 value per point, in input order:

=======================================  =====================  ================================
function                                 works on               from
=======================================  =====================  ================================
:func:`abs_mean_curvature_saliency`      meshes, point clouds   ``|H|`` (curvature magnitude)
:func:`abs_gaussian_curvature_saliency`  meshes, point clouds   ``|K|``
:func:`surface_variation_saliency`       meshes, point clouds   Pauly, Keiser, Gross 2003
:func:`spectral_saliency`                meshes only            Song, Liu, Rosin, Lai 2014
:func:`cluster_saliency`                 meshes, point clouds   Tasse, Kosinka, Dodgson 2015
=======================================  =====================  ================================
"""

from cchsal.baselines.cluster import cluster_saliency, fpfh
from cchsal.baselines.curvature_magnitude import abs_gaussian_curvature_saliency, abs_mean_curvature_saliency
from cchsal.baselines.spectral import spectral_saliency
from cchsal.baselines.surface_variation import surface_variation_by_scale, surface_variation_saliency

__all__ = [
    "abs_gaussian_curvature_saliency",
    "abs_mean_curvature_saliency",
    "cluster_saliency",
    "fpfh",
    "spectral_saliency",
    "surface_variation_by_scale",
    "surface_variation_saliency",
]
