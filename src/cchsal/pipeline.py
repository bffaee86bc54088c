"""Load -> curvature -> saliency: the one-call entry point of cchsal.

:func:`saliency` takes a file path, a :class:`cchsal.io.Surface`, a ``trimesh.Trimesh`` or
plain arrays and returns one saliency value per vertex of the input, in input order.
:func:`saliency_details` returns the intermediate results too (curvature, radius, bins,
timings), for the CLI and the experiments. The methods themselves, and how to add one,
are in :mod:`cchsal.methods`.
"""

from __future__ import annotations

import os

import numpy as np

from cchsal._validate import as_mesh
from cchsal.defaults import DEFAULT_METHOD
from cchsal.io import read
from cchsal.methods import METHODS, SaliencyResult, get

__all__ = ["METHODS", "SaliencyResult", "as_geometry", "saliency", "saliency_details"]


def as_geometry(surface_or_points, faces=None):
    """``(points, faces or None)`` from a path, a Surface, a trimesh object or arrays.

    Raises
    ------
    cchsal.InputError
        A path that cannot be read (:func:`cchsal.io.read`).
    ValueError, TypeError
        Points not (n, 3) finite numbers, faces not (f, 3) integers in ``[0, n)``.
    """
    if isinstance(surface_or_points, (str, os.PathLike)):
        surface_or_points = read(surface_or_points)
    if hasattr(surface_or_points, "points") and hasattr(surface_or_points, "faces"):
        points, mesh_faces = surface_or_points.points, surface_or_points.faces
    elif hasattr(surface_or_points, "vertices") and hasattr(surface_or_points, "faces"):
        # trimesh.Trimesh (trimesh itself may have dropped unreferenced vertices on load)
        points, mesh_faces = surface_or_points.vertices, surface_or_points.faces
    else:
        points, mesh_faces = surface_or_points, None
    return as_mesh(points, mesh_faces if faces is None else faces)


def saliency_details(
    surface_or_points, faces=None, *, method: str = DEFAULT_METHOD, curvature="auto", **options
) -> SaliencyResult:
    """:func:`saliency` with its intermediate results; same parameters.

    Returns
    -------
    SaliencyResult
        ``saliency``, the ``curvature`` used, the resolved ``parameters`` and ``timings``.

    Raises
    ------
    ValueError, TypeError
        As :func:`saliency`.
    """
    row = get(method)
    row.check_options(options)
    points, faces = as_geometry(surface_or_points, faces)
    if row.needs_faces and faces is None:
        clouds = ", ".join(name for name, other in METHODS.items() if not other.needs_faces)
        raise ValueError(
            f"method {method!r} needs a triangle mesh; got a point cloud (no faces). Methods that work on "
            f"point clouds: {clouds}"
        )
    if row.curvature is None and curvature not in (None, "auto"):
        raise ValueError(f"method {method!r} uses no curvature; got curvature={curvature!r}")
    if row.curvature is None:
        return row.function(points, faces, **options)
    return row.function(points, faces, curvature=curvature, **options)


def saliency(
    surface_or_points, faces=None, *, method: str = DEFAULT_METHOD, curvature="auto", **options
) -> np.ndarray:
    """Saliency of every vertex or point: load, curvature, then the chosen method.

    Parameters
    ----------
    surface_or_points : path, Surface, trimesh.Trimesh or (n, 3) float
        A file is read with :func:`cchsal.io.read`, which keeps the file's vertex list.
    faces : (f, 3) int, optional
        Triangles, when ``surface_or_points`` is an array. Without faces the input is a
        point cloud.
    method : str
        A key of :data:`cchsal.methods.METHODS`: {methods}
    curvature : str or (n,) float
        Estimator name for the curvature the method reads (``"cch"``, ``"cch-paper"``:
        :func:`cchsal.curvature.gaussian_curvature`, ``"lee"``:
        :func:`cchsal.curvature.mean_curvature`), or the values themselves.
    **options
        The method's own options (see each function in :mod:`cchsal.methods`). For
        ``"cch"`` (the default, regional CCH: :func:`cchsal.regional.regional_cch_saliency`)
        and ``"cch-paper"`` (the paper's eqs. 1–5 exactly, :func:`cchsal.cch.cch_paper_saliency`):
        ``radius`` (model units; default ``radius_fraction`` × bbox diagonal),
        ``radius_fraction`` (default 0.04), ``bins`` (default
        :func:`cchsal.cch.bins_for` ``(n)``), ``quantization`` (``"uniform"``, the paper's,
        or ``"clipped"``; default :data:`cchsal.defaults.DEFAULT_QUANTIZATION`),
        ``clip_percentiles``; ``"cch"`` also takes ``spread`` (default 0.5). For ``"lee"``: ``eps`` (default 0.003 × bbox diagonal) and
        ``scales``.

    Returns
    -------
    saliency : (n,) float64
        In input order, one per vertex of the file (unreferenced vertices included).

    Raises
    ------
    ValueError
        An unknown ``method``; a point cloud for a method that needs faces; bad shapes or
        values of the input (``points`` not (n, 3), faces out of range, NaN); an estimator
        the method cannot use (``"angle_defect"`` for ``"lee"``); both ``radius`` and
        ``radius_fraction``; all points equal without an explicit radius; a value the
        method refuses (radius <= 0, bins < 1, ...).
    TypeError
        An option the method does not take; arguments of the wrong type.
    cchsal.InputError
        A file that cannot be read (a ``ValueError``).
    ImportError
        A file format whose optional reader (laspy) is not installed.

    Examples
    --------
    >>> from cchsal.synthetic import sphere_mesh
    >>> points, faces = sphere_mesh(1.0, subdivisions=3)
    >>> saliency(points, faces).shape
    (642,)
    """
    return saliency_details(surface_or_points, faces, method=method, curvature=curvature, **options).saliency


def _rst_text(text: str) -> str:
    """``text`` with the characters reST reads as markup (``|H|`` is a substitution) escaped."""
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("*", "\\*")


if saliency.__doc__:  # the method list comes from the table (None under python -OO)
    saliency.__doc__ = saliency.__doc__.replace(
        "{methods}", "; ".join(f"``{row.name!r}``: {_rst_text(row.summary)}" for row in METHODS.values()) + "."
    )
