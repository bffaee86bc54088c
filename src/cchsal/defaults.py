"""Defaults and tolerances of the paper and of SPEC.md, named once."""

#: CCH ball radius as a fraction of the bounding-box diagonal (paper III-A).
RADIUS_FRACTION = 0.04
#: Percentiles that bound the "clipped" quantization.
CLIP_PERCENTILES = (1.0, 99.0)
#: Lee et al. 2005: eps = 0.003 x bbox diagonal, scales sigma = s * eps.
LEE_EPS_FRACTION = 0.003
LEE_SCALES = (2, 3, 4, 5, 6)
#: Eq. 7 weighting of QEM.
QEM_LAMBDA = 100.0
QEM_ALPHA_PERCENTILE = 30.0
#: Registration protocol (SPEC 5).
REGISTRATION_ANGLE_DEG = 20.0
#: CCH quantization used by the pipeline and the CLI. The paper's is "uniform";
#: docs/curvature.md measures both with the default curvature estimator.
DEFAULT_QUANTIZATION = "uniform"
