"""cchsal: surface saliency with curvature co-occurrence histograms.

Wei, Gao, Ji, Chen, "Surface Saliency Detection Based on Curvature Co-Occurrence
Histograms", IEEE Access. Arrays in, arrays out: ``points`` (n, 3), ``faces`` (f, 3),
per-point values (n,), in input order.

One convention everywhere: **modules are nouns, verbs are top-level functions**, as in
trimesh (``trimesh.registration.icp``). ``cchsal.simplify(...)`` is the function of
:mod:`cchsal.simplification`, ``cchsal.metro(...)`` of :mod:`cchsal.distance`,
``cchsal.register(...)`` of :mod:`cchsal.registration`, ``cchsal.render(...)`` of
:mod:`cchsal.rendering`, ``cchsal.sample_by_saliency(...)`` of :mod:`cchsal.sampling`,
``cchsal.keypoints(...)`` of :mod:`cchsal.keypoint_detection`.

The modules' former names (``cchsal.simplify``, ``cchsal.metro``, ``cchsal.register``,
``cchsal.render``, ``cchsal.keypoints``) are kept as deprecated import aliases for
``from cchsal.simplify import simplify`` and the like (each use warns); the attribute
``cchsal.simplify`` is the function.

>>> import cchsal
>>> from cchsal.synthetic import sphere_mesh
>>> points, faces = sphere_mesh(1.0, subdivisions=2)
>>> s = cchsal.saliency(points, faces)
>>> s.shape
(162,)
"""

__version__ = "0.2.0"

from cchsal import distance, keypoint_detection, methods, registration, rendering, sampling, simplification
from cchsal._deprecation import alias_modules, module_getattr
from cchsal import data  # the shipped models: cchsal.data.path("bunny")
from cchsal.cch import bins_for, cch_histogram, cch_paper_saliency, inverted_pmf, quantize
from cchsal.curvature import gaussian_curvature, mean_curvature, principal_curvatures
from cchsal.distance import MetroResult, metro
from cchsal.errors import InputError
from cchsal.io import Surface, mesh_problems, read, write, write_las, write_ply, write_scalar
from cchsal.keypoint_detection import CoarseResult, coarse_register, keypoints, point_spacing
from cchsal.lee import lee_saliency
from cchsal.methods import METHODS, SaliencyResult
from cchsal.pipeline import saliency, saliency_details
from cchsal.regional import cooccurrence_sum, pair_information, regional_cch_saliency
from cchsal.registration import ICPResult, register, registration_errors, rotation_about_axis
from cchsal.rendering import render, save_png, write_html
from cchsal.sampling import sample_by_saliency
from cchsal.settings import CCHSettings, resolve_cch_settings
from cchsal.simplification import saliency_weights, simplify
from cchsal.smooth import gaussian_smooth
from cchsal.tiling import TiledResult, saliency_file, tiled_cch, tiled_cch_saliency

# The modules' former names, for `from cchsal.render import render` in older code: entries of
# sys.modules only (so that the package attributes stay the functions) whose every attribute
# read warns. And the functions' former names, which warn too (docs/design.md, "Names").
alias_modules(__name__, {
    "simplify": "simplification", "metro": "distance", "register": "registration", "render": "rendering",
    "keypoints": "keypoint_detection",
})  # fmt: skip
__getattr__ = module_getattr(__name__, {"cch_saliency": "cchsal.cch.cch_paper_saliency"})
del alias_modules, module_getattr  # used once, here: not part of the package namespace

__all__ = [
    "__version__",
    "CCHSettings",
    "CoarseResult",
    "ICPResult",
    "InputError",
    "METHODS",
    "MetroResult",
    "SaliencyResult",
    "Surface",
    "TiledResult",
    "bins_for",
    "cch_histogram",
    "cch_paper_saliency",
    "coarse_register",
    "cooccurrence_sum",
    "data",
    "gaussian_curvature",
    "gaussian_smooth",
    "inverted_pmf",
    "keypoints",
    "lee_saliency",
    "mean_curvature",
    "mesh_problems",
    "metro",
    "pair_information",
    "point_spacing",
    "principal_curvatures",
    "quantize",
    "read",
    "regional_cch_saliency",
    "register",
    "registration_errors",
    "render",
    "resolve_cch_settings",
    "rotation_about_axis",
    "saliency",
    "saliency_details",
    "saliency_file",
    "saliency_weights",
    "sample_by_saliency",
    "save_png",
    "simplify",
    "tiled_cch",
    "tiled_cch_saliency",
    "write",
    "write_html",
    "write_las",
    "write_ply",
    "write_scalar",
]
