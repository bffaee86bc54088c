"""Defaults and tolerances of the paper and of docs/method.rst, named once.

One policy (docs/design.md, "Defaults"): the library and the command line share a default; the
few pairs that differ are named together at the end, each with its reason in one line.
"""

from cchsal._deprecation import module_getattr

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
#: Registration protocol (docs/method.rst, section 'Registration protocol').
REGISTRATION_ANGLE_DEG = 20.0
#: CCH quantization used by the pipeline and the CLI. The paper's is "uniform";
#: benchmarks/log/curvature.md measures both with the default curvature estimator.
DEFAULT_QUANTIZATION = "uniform"
#: Saliency -> QEM weight, the library's and the applications' alike (`saliency_weights(mode=...)`,
#: `cchsal simplify --weight-mode`, the simplification experiment, Fig. 8): a bounded ramp on the
#: saliency's rank (1 for the least salient RANK_WEIGHT_START %, up to RANK_WEIGHT_CAP), the
#: winner of benchmarks/bench_simplify_detail.py (benchmarks/log/results-simplification.md). Eq. 7 as
#: written is `mode="paper"` (`--weight-mode paper`), bit for bit, one flag away; it zeroes the
#: quadric of every vertex with S = 0 and collapses half the bunny, which is why it is not the
#: default. Eq. 7 on S / mean(S) floored at 1 ("normalized") doubles plain QEM's Metro error.
QEM_WEIGHT_MODE = "rank"
#: Where the merged vertex goes in `cchsal simplify`: "weighted" (the weighted quadric's
#: minimiser, the paper's) or "plain" (the unweighted one's; weights reorder collapses only).
#: "plain" with the QEM_HOLD tie-break is the winner of benchmarks/bench_simplify_detail.py
#: with the regional default saliency (benchmarks/log/results-simplification.md): "weighted" missed
#: the overall goal on a CAD-like plate (1.36x plain QEM at 500 faces).
QEM_PLACEMENT = "plain"
#: ...while eq. 7 (`--weight-mode paper` or `normalized`) keeps the paper's placement, so that
#: `--weight-mode paper` alone is the paper's CCH-QEM.
QEM_PLACEMENT_EQ7 = "weighted"
#: `simplify(..., placement="plain", hold=...)`: a vertex of weight W also resists sliding
#: along the surface with a point quadric hold * (W - 1) * area * |x - p|^2 in its collapse
#: price, which breaks the exact ties of planar and cylindrical regions toward the salient
#: vertices (a CAD-like plate's salient error was 1.09x plain QEM at 2000 faces without it).
QEM_HOLD = 1e-6
#: How far an edge collapse may turn the normal of a face that survives it, in degrees
#: (`simplify(..., max_normal_turn=...)`, `cchsal simplify --max-normal-turn`; the library's and
#: the command's values are below): at 90 degrees a collapse slides a vertex along a crease at
#: zero quadric cost and turns a face by ~40 degrees, which made plain QEM 12-60x MeshLab's
#: error on a CAD part (benchmarks/bench_simplify_detail.py, benchmarks/log/results-simplification.md).
#: `saliency_weights(mode="rank")`: W = 1 below the RANK_WEIGHT_START-th percentile of the
#: saliency, rising linearly with the rank to RANK_WEIGHT_CAP at the most salient vertex.
#: Measured in benchmarks/log/results-simplification.md (benchmarks/bench_simplify_detail.py).
RANK_WEIGHT_CAP = 10.0
RANK_WEIGHT_START = 90.0
#: ...scaled by min(1, reduction / RANK_FULL_REDUCTION) when the share of faces removed
#: (the reduction) is given: full from half the faces removed on.
RANK_FULL_REDUCTION = 0.5
#: CCH settings behind `cchsal simplify --weights cch`: the saliency default, because the
#: salient regions a user judges the result by are the default saliency's (an angle-defect,
#: clipped saliency had a lower Metro error with "normalized" weights but kept the default
#: saliency's regions worse, 1.34x plain QEM on a CAD part; benchmarks/log/results-simplification.md).
SIMPLIFY_CCH_CURVATURE = "auto"
SIMPLIFY_CCH_QUANTIZATION = DEFAULT_QUANTIZATION
#: Saliency method of the pipeline and the CLI (a key of cchsal.methods.METHODS).
DEFAULT_METHOD = "cch"
#: Regional CCH saliency (cchsal.regional): Gaussian spread sigma = SPREAD_FRACTION
#: x the CCH radius, so the filter's 2-sigma ball is the CCH ball (benchmarks/log/saliency-default.md).
SPREAD_FRACTION = 0.5
#: Keypoints (cchsal.keypoints, `cchsal keypoints`): the non-maximum-suppression radius in
#: point spacings. Measured in benchmarks/log/keypoints.md: 3 spacings repeat best at 300 keypoints
#: per 30k points.
NMS_RADIUS_SPACINGS = 3.0
#: Keypoints: the saliency field suppressed when none is given (cchsal.keypoints, `cchsal
#: keypoints --method`). The paper's CCH: its maxima are single points, and at 3 spacings they
#: repeat 0.54-0.66 of the time (Tombari's protocol, 0.2 % noise, five models); the regional
#: CCH's spread makes wide, flat maxima that repeat 0.12-0.41 (benchmarks/log/keypoints.md).
KEYPOINT_METHOD = "cch-paper"
#: Evaluation (cchsal.evaluate, `cchsal evaluate --top`): the share of the ground truth's
#: elements counted as positives (fixated) by AUC and NSS.
EVALUATE_TOP = 0.2

# The library and the command line share every default above. Where they differ, both values
# are named here, each pair with its reason in one line (docs/design.md, "Defaults").
#: `simplify(max_normal_turn=)` 90, the paper's flip test (docs/method.rst, section 'Weighted simplification'; the function is the paper's QEM); `cchsal simplify` 30, measured against MeshLab's error on a CAD part (90 again with `--weight-mode paper`: MAX_NORMAL_TURN_EQ7).
MAX_NORMAL_TURN_LIBRARY, MAX_NORMAL_TURN_CLI, MAX_NORMAL_TURN_EQ7 = 90.0, 30.0, 90.0
#: `simplify(placement=)` "weighted", the paper's (the function gets weights, not the mode that made them); `cchsal simplify` QEM_PLACEMENT for rank weights, QEM_PLACEMENT_EQ7 for eq. 7.
QEM_PLACEMENT_LIBRARY = "weighted"
#: `register(init=)` None, ICP from where the clouds are (the paper's protocol, docs/method.rst, section 'Registration protocol'; no Open3D needed); `cchsal register --init` "keypoints", since a user's two scans are in any pose (benchmarks/log/keypoints.md).
REGISTRATION_INIT_LIBRARY, REGISTRATION_INIT_CLI = None, "keypoints"
#: `simplify(weights=)` None, plain QEM (the function weights nothing it is not given); `cchsal simplify --weights` the default saliency, CCH-QEM (the paper's method).
SIMPLIFY_WEIGHTS_LIBRARY, SIMPLIFY_WEIGHTS_CLI = None, DEFAULT_METHOD
#: `render(scalar=)` None, the bare surface (the function draws what it is given); `cchsal render --scalar` "saliency", what the command is for.
RENDER_SCALAR_LIBRARY, RENDER_SCALAR_CLI = None, "saliency"
#: `render(clim=)` None, min..max (a caller comparing pictures sets the range); `cchsal render --clim` "robust", the 1st..99th percentiles, so that one outlier does not wash out the picture.
RENDER_CLIM_LIBRARY, RENDER_CLIM_CLI = None, "robust"
#: `rng=None` in the library, NumPy's fresh entropy; the commands' `--seed` 0, so that a command run twice writes the same file.
SEED_LIBRARY, SEED_CLI = None, 0
#: Most neighbor pairs (ordered, each point with itself included) one pass over every ball
#: may visit before a radius is refused (`cchsal.neighbors.check_pairs`): about 4 minutes per
#: pass at the ~0.9e9 pairs/s of the CCH kernel on this project's 2-core machine (the
#: regional default makes three passes), and 3.4x the 5.9e10 pairs of 10M points at the
#: paper's r = 4 % / 4 (benchmarks/log/scaling.md's largest run is 10M points at r = 1 %). 1M points in
#: a radius beyond the model (1e12 pairs: hours) are refused in a fraction of a second.
#: The environment variable CCHSAL_MAX_PAIRS overrides it (a number; "inf" for no limit).
MAX_PAIRS = 2e11


# Former names, which warn (cchsal._deprecation): the library's and the CLI's weight modes are one.
__getattr__ = module_getattr(__name__, {
    "QEM_WEIGHT_MODE_LIBRARY": f"{__name__}.QEM_WEIGHT_MODE", "QEM_WEIGHT_MODE_CLI": f"{__name__}.QEM_WEIGHT_MODE",
})  # fmt: skip
