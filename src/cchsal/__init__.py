"""cchsal: surface saliency with curvature co-occurrence histograms.

Wei, Gao, Ji, Chen, "Surface Saliency Detection Based on Curvature Co-Occurrence
Histograms", IEEE Access. Arrays in, arrays out: ``points`` (n, 3), ``faces`` (f, 3),
per-point values (n,), in input order.

>>> import cchsal
>>> from cchsal.synthetic import sphere_mesh
>>> points, faces = sphere_mesh(1.0, subdivisions=2)
>>> s = cchsal.saliency(points, faces)
>>> s.shape
(162,)
"""

__version__ = "0.1.0"

from cchsal.cch import bins_for, cch_histogram, cch_saliency, inverted_pmf, quantize
from cchsal.curvature import gaussian_curvature, mean_curvature, principal_curvatures
from cchsal.errors import InputError
from cchsal.io import Surface, read, write, write_las, write_ply, write_scalar
from cchsal.pipeline import saliency, saliency_details

__all__ = [
    "__version__",
    "InputError",
    "Surface",
    "bins_for",
    "cch_histogram",
    "cch_saliency",
    "gaussian_curvature",
    "inverted_pmf",
    "mean_curvature",
    "principal_curvatures",
    "quantize",
    "read",
    "saliency",
    "saliency_details",
    "write",
    "write_las",
    "write_ply",
    "write_scalar",
]
