"""cchsal: surface saliency with curvature co-occurrence histograms.

Wei, Gao, Ji, Chen, "Surface Saliency Detection Based on Curvature Co-Occurrence
Histograms", IEEE Access. Arrays in, arrays out: ``points`` (n, 3), ``faces`` (f, 3),
per-point values (n,).
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
