"""Load -> curvature -> saliency: the one-call entry point of cchsal.

:func:`saliency` takes a file path, a :class:`cchsal.io.Surface`, a ``trimesh.Trimesh`` or
plain arrays and returns one saliency value per vertex of the input, in input order.
:func:`saliency_details` returns the intermediate results too (curvature, radius, bins,
timings), for the CLI and the experiments.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from cchsal._validate import as_faces, as_points, bbox_diagonal, one_of, positive
from cchsal.defaults import CLIP_PERCENTILES, DEFAULT_QUANTIZATION, LEE_SCALES, RADIUS_FRACTION

METHODS = ("cch", "lee")


@dataclass
class SaliencyResult:
    """Saliency and what it was computed from.

    Attributes
    ----------
    saliency : (n,) float64
    curvature : (n,) float64
        Gaussian curvature for ``"cch"``, signed mean curvature for ``"lee"``.
    method : str
    curvature_method : str
    radius : float or None
        CCH ball radius (``"cch"`` only).
    bins : int or None
        CCH bins (``"cch"`` only).
    quantization : str or None
    timings : dict of str to float
        Seconds per step.
    """

    saliency: np.ndarray
    curvature: np.ndarray
    method: str
    curvature_method: str
    radius: float | None = None
    bins: int | None = None
    quantization: str | None = None
    timings: dict = field(default_factory=dict)


def as_geometry(surface_or_points, faces=None):
    """``(points, faces or None)`` from a path, a Surface, a trimesh object or arrays."""
    if isinstance(surface_or_points, (str, os.PathLike)):
        from cchsal.io import read

        surface_or_points = read(surface_or_points)
    if hasattr(surface_or_points, "points") and hasattr(surface_or_points, "faces"):
        points, mesh_faces = surface_or_points.points, surface_or_points.faces
    elif hasattr(surface_or_points, "vertices") and hasattr(surface_or_points, "faces"):
        # trimesh.Trimesh (trimesh itself may have dropped unreferenced vertices on load)
        points, mesh_faces = surface_or_points.vertices, surface_or_points.faces
    else:
        points, mesh_faces = surface_or_points, None
    if faces is not None:
        mesh_faces = faces
    points = as_points(points)
    if mesh_faces is not None:
        mesh_faces = as_faces(mesh_faces, len(points))
        if len(mesh_faces) == 0:
            mesh_faces = None
    return points, mesh_faces


def saliency_details(
    surface_or_points,
    faces=None,
    *,
    method: str = "cch",
    curvature: str | np.ndarray = "auto",
    radius: float | None = None,
    radius_fraction: float | None = None,
    bins: int | None = None,
    quantization: str = DEFAULT_QUANTIZATION,
    clip_percentiles=CLIP_PERCENTILES,
    eps: float | None = None,
    scales=LEE_SCALES,
) -> SaliencyResult:
    """:func:`saliency` with its intermediate results; same parameters."""
    from cchsal import curvature as curvature_module

    one_of(method, "method", METHODS)
    points, faces = as_geometry(surface_or_points, faces)
    timings = {}
    if radius is not None and radius_fraction is not None:
        raise ValueError("give radius or radius_fraction, not both")
    t0 = time.perf_counter()
    if isinstance(curvature, str):
        curvature_method = curvature
        if method == "cch":
            values = curvature_module.gaussian_curvature(points, faces, method=curvature)
        else:
            if curvature == "angle_defect":
                raise ValueError("Lee saliency uses mean curvature: curvature must be 'auto', 'cotangent' or 'quadric'")
            values = curvature_module.mean_curvature(points, faces, method=curvature)
    else:
        curvature_method = "given"
        values = np.asarray(curvature, dtype=np.float64)
    timings["curvature"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    if method == "cch":
        from cchsal.cch import bins_for, cch_saliency

        if radius is None:
            fraction = RADIUS_FRACTION if radius_fraction is None else positive(radius_fraction, "radius_fraction")
            radius = fraction * bbox_diagonal(points)
            if radius == 0.0:
                raise ValueError(
                    "all points are equal, so a radius relative to the bounding-box diagonal is 0; "
                    "give radius explicitly"
                )
        bins = bins_for(len(points)) if bins is None else bins
        s = cch_saliency(
            points, values, radius=radius, bins=bins, quantization=quantization, clip_percentiles=clip_percentiles
        )
        result = SaliencyResult(s, values, method, curvature_method, float(radius), int(bins), quantization)
    else:
        from cchsal.lee import lee_saliency

        s = lee_saliency(points, values, eps=eps, scales=scales)
        result = SaliencyResult(s, values, method, curvature_method)
    timings["saliency"] = time.perf_counter() - t0
    result.timings = timings
    return result


def saliency(
    surface_or_points,
    faces=None,
    *,
    method: str = "cch",
    curvature: str | np.ndarray = "auto",
    radius: float | None = None,
    radius_fraction: float | None = None,
    bins: int | None = None,
    quantization: str = DEFAULT_QUANTIZATION,
    clip_percentiles=CLIP_PERCENTILES,
    eps: float | None = None,
    scales=LEE_SCALES,
) -> np.ndarray:
    """Saliency of every vertex or point: load, curvature, then CCH (or Lee et al. 2005).

    Parameters
    ----------
    surface_or_points : path, Surface, trimesh.Trimesh or (n, 3) float
        A file is read with :func:`cchsal.io.read`, which keeps the file's vertex list.
    faces : (f, 3) int, optional
        Triangles, when ``surface_or_points`` is an array. Without faces the input is a
        point cloud.
    method : {"cch", "lee"}
        ``"cch"``: the paper's saliency (Gaussian curvature, eqs. 1–5). ``"lee"``: the
        baseline of Lee, Varshney and Jacobs 2005 (mean curvature, SPEC §2).
    curvature : str or (n,) float
        Estimator name for :func:`cchsal.curvature.gaussian_curvature` (``"cch"``) or
        :func:`cchsal.curvature.mean_curvature` (``"lee"``), or the values themselves.
    radius : float, optional
        CCH ball radius in model units. Default ``radius_fraction`` × bbox diagonal.
    radius_fraction : float, optional
        CCH ball radius as a fraction of the bounding-box diagonal; default 0.04.
    bins : int, optional
        CCH bins; default :func:`cchsal.cch.bins_for` ``(n)``.
    quantization : {"uniform", "clipped"}
        CCH quantization (see :func:`cchsal.cch.quantize`); the default is
        :data:`cchsal.defaults.DEFAULT_QUANTIZATION`, measured in docs/curvature.md.
    clip_percentiles : (2,) float
        For ``"clipped"``.
    eps : float, optional
        Lee's base scale; default 0.003 × bbox diagonal.
    scales : sequence of float
        Lee's scale multipliers.

    Returns
    -------
    saliency : (n,) float64

    Examples
    --------
    >>> from cchsal.synthetic import sphere_mesh
    >>> points, faces = sphere_mesh(1.0, subdivisions=3)
    >>> saliency(points, faces).shape
    (642,)
    """
    return saliency_details(
        surface_or_points,
        faces,
        method=method,
        curvature=curvature,
        radius=radius,
        radius_fraction=radius_fraction,
        bins=bins,
        quantization=quantization,
        clip_percentiles=clip_percentiles,
        eps=eps,
        scales=scales,
    ).saliency
