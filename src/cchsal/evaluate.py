"""Score a saliency field against ground truth: CC, SIM, KLD, AUC and NSS.

The metrics are the standard ones of saliency evaluation as Bylinskii et al. (2018) define
and compare them, applied to the elements of a surface (faces, vertices or points) instead
of pixels. ``s`` is the saliency and ``g`` the ground truth (for example a per-face
eye-fixation density), both one value per scored element, ``m`` elements:

CC (Pearson linear correlation), higher is better, in [-1, 1]
    ``CC = cov(s, g) / (std(s) std(g))``.
SIM (similarity, histogram intersection), higher is better, in [0, 1]
    Each map is rescaled to [0, 1] by its minimum and maximum, then divided by its sum
    (``P = s' / sum s'``, ``Q = g' / sum g'``); ``SIM = sum_i min(P_i, Q_i)``.
KLD (Kullback-Leibler divergence of the saliency from the ground truth), lower is better, >= 0
    A map with negative values is first shifted so that its minimum is 0; each map is then
    divided by its sum (``P``, ``Q``); ``KLD = sum_i Q_i log(eps + Q_i / (P_i + eps))``
    with ``eps = 2.220446049250313e-16`` (double-precision machine epsilon), as in the
    MIT saliency benchmark's code. A constant map is the uniform distribution.
AUC (area under the ROC curve), higher is better, in [0, 1], chance 0.5
    Positives are the elements in the top ``top`` fraction of the ground truth (default
    20 %): with ``k = ceil(top m)``, every element with ``g >= t``, where ``t`` is the
    k-th largest ground-truth value (ties at ``t`` are all positive). AUC is the
    probability that a positive has a higher saliency than a negative, ties counting
    1/2 (the Mann-Whitney statistic from average ranks; equal to the trapezoidal area
    under the ROC curve).
NSS (normalized scanpath saliency), higher is better, chance 0
    The saliency is standardized, ``z = (s - mean(s)) / std(s)`` with the sample standard
    deviation (``ddof = 1``, as MATLAB's ``std`` in the benchmark code); NSS is the mean of
    ``z`` over the same positives as AUC (the fixated elements).

A constant saliency or ground truth leaves CC, NSS and AUC undefined; the metric functions
then return NaN (the other metrics stay defined where their formula is). :func:`evaluate`
refuses a constant ground truth (nothing to score against) and warns of a constant
saliency.

Per-vertex and per-face fields are brought onto one kind of element with
:mod:`cchsal.transfer` (face = mean of its corners; vertex = area-weighted mean of its
faces; nearest point between two point sets) before scoring.

References
----------
Z. Bylinskii, T. Judd, A. Oliva, A. Torralba, F. Durand, "What do different evaluation
metrics tell us about saliency models?", IEEE TPAMI 41(3), 2019 (arXiv 1604.03605, 2016).

F. P. Tasse, J. Kosinka, N. A. Dodgson, "Quantitative analysis of saliency models",
SIGGRAPH Asia 2016 Technical Briefs (the same metrics on 3-D surfaces).

Examples
--------
>>> import numpy as np
>>> g = np.array([0.0, 0.0, 1.0, 3.0, 0.0])
>>> result = evaluate(g, g, top=0.2)
>>> round(result.cc, 6), round(result.auc, 6)
(1.0, 1.0)
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import asdict, dataclass

import numpy as np

from cchsal._validate import as_faces, as_points, as_values, one_of
from cchsal.defaults import EVALUATE_TOP
from cchsal.errors import InputError
from cchsal.io import read
from cchsal.io import check_input_file
from cchsal.io.npy import load_array
from cchsal.transfer import face_to_vertex, nearest_transfer, vertex_to_face

__all__ = [
    "DEFAULT_TOP",
    "KLD_EPS",
    "Evaluation",
    "load_mask",
    "auc",
    "correlation",
    "evaluate",
    "top_fraction",
    "kl_divergence",
    "load_values",
    "nss",
    "positives",
    "similarity",
]

#: Share of the ground truth's elements counted as positives (fixated) by AUC and NSS
#: (:data:`cchsal.defaults.EVALUATE_TOP`).
DEFAULT_TOP = EVALUATE_TOP
#: The epsilon of KLD: double-precision machine epsilon, as the MIT benchmark code uses.
KLD_EPS = float(np.finfo(np.float64).eps)

_ELEMENTS = ("faces", "vertices")


@dataclass(frozen=True)
class Evaluation:
    """Scores of one saliency field against one ground truth.

    Attributes
    ----------
    cc, sim, kld, auc, nss : float
        The metrics of :mod:`cchsal.evaluate` (NaN where undefined).
    on : {"faces", "vertices", "points"}
        The elements scored.
    elements : int
        Number of elements scored (after the mask).
    positives : int
        Elements counted as positives by AUC and NSS.
    top : float
        The top fraction of the ground truth that defines the positives.
    """

    cc: float
    sim: float
    kld: float
    auc: float
    nss: float
    on: str
    elements: int
    positives: int
    top: float

    def as_dict(self) -> dict:
        """The fields as a plain dict (for tables and JSON)."""
        return asdict(self)


def _pair(saliency, ground_truth):
    saliency = np.asarray(saliency)
    if saliency.ndim != 1:
        raise ValueError(f"saliency must have shape (m,); got {saliency.shape}")
    saliency = as_values(saliency, len(saliency), "saliency")
    ground_truth = as_values(ground_truth, len(saliency), "ground_truth")
    if len(saliency) < 2:
        raise ValueError(f"scoring needs at least 2 elements; got {len(saliency)}")
    return saliency, ground_truth


def top_fraction(top) -> float:
    """``top`` as a float in (0, 1): the share of ground-truth elements counted as positives.

    Raises
    ------
    ValueError, TypeError
        ``top`` not a number in (0, 1).
    """
    if isinstance(top, bool) or not isinstance(top, numbers.Real):
        raise TypeError(f"top must be a number in (0, 1); got {type(top).__name__}")
    top = float(top)
    if not 0.0 < top < 1.0:
        raise ValueError(f"top must be in (0, 1), the share of ground-truth elements counted as positives; got {top}")
    return top


def positives(ground_truth, top: float = DEFAULT_TOP) -> np.ndarray:
    """The elements in the top ``top`` fraction of the ground truth.

    With ``k = ceil(top m)`` and ``t`` the k-th largest value, every element with
    ``g >= t`` (ties at ``t`` included).

    Parameters
    ----------
    ground_truth : (m,) float
    top : float
        In (0, 1).

    Returns
    -------
    (m,) bool

    Raises
    ------
    ValueError
        ``top`` outside (0, 1); non-finite values.

    Examples
    --------
    >>> positives([0.1, 0.9, 0.5, 0.3, 0.2], top=0.4)
    array([False,  True,  True, False, False])
    """
    top = top_fraction(top)
    ground_truth = np.asarray(ground_truth)
    if ground_truth.ndim != 1:
        raise ValueError(f"ground_truth must have shape (m,); got {ground_truth.shape}")
    ground_truth = as_values(ground_truth, len(ground_truth), "ground_truth")
    m = len(ground_truth)
    k = min(m, max(1, math.ceil(top * m - 1e-9)))
    threshold = np.partition(ground_truth, m - k)[m - k]
    return ground_truth >= threshold


def correlation(saliency, ground_truth) -> float:
    """CC: Pearson's linear correlation of saliency and ground truth (NaN if either is constant).

    Raises
    ------
    ValueError
        Shapes that differ, fewer than 2 elements, non-finite values.

    Examples
    --------
    >>> round(correlation([1.0, 2.0, 3.0], [2.0, 4.0, 7.0]), 6)
    0.993399
    """
    s, g = _pair(saliency, ground_truth)
    if np.ptp(s) == 0 or np.ptp(g) == 0:  # not s - mean(s) == 0: the mean of equal values may round
        return math.nan
    s = s - s.mean()
    g = g - g.mean()
    denominator = math.sqrt(float(s @ s) * float(g @ g))
    if denominator == 0.0:
        return math.nan
    return float(np.clip((s @ g) / denominator, -1.0, 1.0))


def _min_max_sum(values):
    shifted = values - values.min()
    span = shifted.max()
    if span == 0.0:
        return np.full(len(values), 1.0 / len(values))
    shifted = shifted / span
    return shifted / shifted.sum()


def similarity(saliency, ground_truth) -> float:
    """SIM: histogram intersection of the two maps, each min-max rescaled then summing to 1.

    A constant map becomes the uniform distribution.

    Raises ValueError as :func:`correlation` does.

    Examples
    --------
    >>> similarity([0.0, 1.0], [0.0, 1.0])
    1.0
    """
    s, g = _pair(saliency, ground_truth)
    return float(np.minimum(_min_max_sum(s), _min_max_sum(g)).sum())


def _as_distribution(values):
    if values.min() < 0:
        values = values - values.min()
    total = values.sum()
    if total == 0.0:  # a constant map, shifted to 0: the uniform distribution, as any other constant
        return np.full(len(values), 1.0 / len(values))
    return values / total


def kl_divergence(saliency, ground_truth, *, eps: float = KLD_EPS) -> float:
    """KLD of the saliency from the ground truth: ``sum Q log(eps + Q / (P + eps))``.

    A constant map is the uniform distribution (also 0 or a negative constant, which the
    shift makes 0 everywhere).

    Raises
    ------
    ValueError
        Shapes that differ, fewer than 2 elements, non-finite values.

    Examples
    --------
    >>> kl_divergence([1.0, 1.0], [1.0, 1.0]) < 1e-12
    True
    """
    s, g = _pair(saliency, ground_truth)
    p = _as_distribution(s)
    q = _as_distribution(g)
    return float(np.sum(q * np.log(eps + q / (p + eps))))


def auc(saliency, ground_truth, *, top: float = DEFAULT_TOP) -> float:
    """AUC with the top ``top`` fraction of the ground truth as positives (NaN without negatives).

    Raises
    ------
    ValueError
        Shapes that differ, fewer than 2 elements, non-finite values, ``top`` outside (0, 1).

    Examples
    --------
    >>> auc([0.9, 0.1, 0.5, 0.3], [1.0, 0.0, 0.0, 0.0], top=0.25)
    1.0
    """
    from scipy.stats import rankdata

    s, g = _pair(saliency, ground_truth)
    positive = positives(g, top)
    n_positive = int(positive.sum())
    n_negative = len(g) - n_positive
    if n_negative == 0:
        return math.nan
    ranks = rankdata(s)
    u = ranks[positive].sum() - n_positive * (n_positive + 1) / 2.0
    return float(u / (n_positive * n_negative))


def nss(saliency, ground_truth, *, top: float = DEFAULT_TOP) -> float:
    """NSS: mean standardized saliency (``ddof = 1``) over the top ``top`` of the ground truth.

    NaN when the saliency is constant.

    Raises ValueError as :func:`auc` does.

    Examples
    --------
    >>> round(nss([0.0, 0.0, 0.0, 4.0], [0.0, 0.0, 0.0, 1.0], top=0.25), 6)
    1.5
    """
    s, g = _pair(saliency, ground_truth)
    positive = positives(g, top)
    spread = float(np.std(s, ddof=1))
    if spread == 0.0 or np.ptp(s) == 0:  # the std of equal values may round to non-zero
        return math.nan
    return float(np.mean((s[positive] - s.mean()) / spread))


def _kind(values, n_vertices, n_faces, given, name):
    if given is not None:
        one_of(given, f"{name}_at", _ELEMENTS)
        expected = n_vertices if given == "vertices" else n_faces
        if len(values) != expected:
            raise ValueError(f"{name} is per {given[:-1]} but holds {len(values)} values; the mesh has {expected} {given}")
        return given
    if len(values) == n_vertices and len(values) != n_faces:
        return "vertices"
    if len(values) == n_faces and len(values) != n_vertices:
        return "faces"
    if len(values) == n_vertices:
        raise ValueError(
            f"{name} has {len(values)} values and the mesh has as many vertices as faces; "
            f"say which with {name}_at='vertices' or 'faces'"
        )
    raise ValueError(
        f"{name} holds {len(values)} values; the mesh has {n_vertices} vertices and {n_faces} faces"
    )


def _to(values, kind, on, points, faces):

    if kind == on:
        return values
    if on == "faces":
        return vertex_to_face(values, faces)
    return face_to_vertex(values, points, faces)


def _as_mask(mask, m):
    mask = np.asarray(mask)
    if mask.dtype == bool:
        if mask.shape != (m,):
            raise ValueError(f"mask must have shape ({m},), one flag per scored element; got {mask.shape}")
        return mask
    if mask.ndim != 1 or (mask.size and mask.dtype.kind not in "iu"):
        raise TypeError(f"mask must be a boolean (m,) array or integer indices; got dtype {mask.dtype}, shape {mask.shape}")
    if mask.size and (mask.min() < 0 or mask.max() >= m):
        raise ValueError(f"mask indices must be in [0, {m}); got {mask.min()} to {mask.max()}")
    flags = np.zeros(m, dtype=bool)
    flags[mask] = True
    return flags


def evaluate(
    saliency,
    ground_truth,
    *,
    points=None,
    faces=None,
    on: str | None = None,
    saliency_at: str | None = None,
    ground_truth_at: str | None = None,
    ground_truth_points=None,
    top: float = DEFAULT_TOP,
    mask=None,
) -> Evaluation:
    """Every metric of :mod:`cchsal.evaluate`, after bringing both fields onto one kind of element.

    Parameters
    ----------
    saliency : (n,) or (f,) float
        Per vertex (or point), or per face.
    ground_truth : (n,) or (f,) or (m,) float
        Per vertex, per face, or per point of ``ground_truth_points``.
    points : (n, 3) float, optional
        The vertices (or cloud points) ``saliency`` belongs to. Needed for face-to-vertex
        transfer and with ``ground_truth_points``.
    faces : (f, 3) int, optional
        The mesh's triangles; without them both fields must already match element for
        element (or ``ground_truth_points`` is given).
    on : {"faces", "vertices"}, optional
        The elements to score on a mesh; default: where the ground truth lives.
    saliency_at, ground_truth_at : {"vertices", "faces"}, optional
        Where each field lives; default from its length (required only when the mesh has
        as many vertices as faces).
    ground_truth_points : (m, 3) float, optional
        Where the ground truth lives when it is not on ``points`` (another sampling of the
        surface, or a point cloud): the saliency is moved to these points by nearest point
        (:func:`cchsal.transfer.nearest_transfer`) and scored there.
    top : float
        Share of the ground truth counted as positives by AUC and NSS (default 0.2).
    mask : (k,) bool or int, optional
        The elements to score (flags or indices on the scored elements); the positives are
        taken within the mask.

    Returns
    -------
    Evaluation

    Raises
    ------
    ValueError
        Lengths that do not match the mesh or each other, an ambiguous element kind,
        ``on`` without faces, a mask of the wrong length, ``top`` outside (0, 1), fewer than
        2 scored elements, non-finite values, a constant ground truth.
    TypeError
        Non-numeric values or a mask that is neither flags nor indices.

    Examples
    --------
    >>> from cchsal.synthetic import sphere_mesh
    >>> points, faces = sphere_mesh(1.0, subdivisions=2)
    >>> field = points[:, 2]
    >>> result = evaluate(field, field[faces].mean(axis=1), points=points, faces=faces)
    >>> result.on, round(result.cc, 6)
    ('faces', 1.0)
    """
    top = top_fraction(top)
    saliency = np.asarray(saliency)
    ground_truth = np.asarray(ground_truth)
    for name, values in (("saliency", saliency), ("ground_truth", ground_truth)):
        if values.ndim != 1:
            raise ValueError(f"{name} must have shape (n,), one value per element; got {values.shape}")
    saliency = as_values(saliency, len(saliency), "saliency")
    ground_truth = as_values(ground_truth, len(ground_truth), "ground_truth")
    if ground_truth_points is not None:
        if points is None:
            raise ValueError("ground_truth_points needs points, the positions the saliency belongs to")
        points = as_points(points)
        if len(saliency) != len(points):
            raise ValueError(
                f"with ground_truth_points the saliency must be one value per point; it holds {len(saliency)} "
                f"values and points has {len(points)} rows"
            )
        target = as_points(ground_truth_points, "ground_truth_points")
        if len(ground_truth) != len(target):
            raise ValueError(
                f"ground_truth holds {len(ground_truth)} values but ground_truth_points has {len(target)} rows"
            )
        s, g, scored_on = nearest_transfer(saliency, points, target), ground_truth, "points"
    elif faces is None:
        if on is not None:
            raise ValueError(f"on={on!r} needs faces; without a mesh both fields must already match element for element")
        if len(saliency) != len(ground_truth):
            raise ValueError(
                f"saliency holds {len(saliency)} values and ground_truth {len(ground_truth)}; without faces "
                "they must match element for element (or give ground_truth_points)"
            )
        s, g, scored_on = saliency, ground_truth, "points"
    else:
        if points is None:
            raise ValueError("faces need points (the vertices) to transfer between vertices and faces")
        points = as_points(points)
        faces = as_faces(faces, len(points))
        s_kind = _kind(saliency, len(points), len(faces), saliency_at, "saliency")
        g_kind = _kind(ground_truth, len(points), len(faces), ground_truth_at, "ground_truth")
        scored_on = g_kind if on is None else one_of(on, "on", _ELEMENTS)
        s = _to(saliency, s_kind, scored_on, points, faces)
        g = _to(ground_truth, g_kind, scored_on, points, faces)
    if mask is not None:
        keep = _as_mask(mask, len(g))
        s, g = s[keep], g[keep]
    if len(g) < 2:
        raise ValueError(f"scoring needs at least 2 elements; the mask leaves {len(g)}")
    where = f"the {len(g):,} scored {scored_on}" + (" (after the mask)" if mask is not None else "")
    if np.ptp(g) == 0:
        raise ValueError(
            f"ground_truth is constant ({g[0]:g} on {where}): it marks no element as more salient than "
            "another, so CC, AUC and NSS are undefined; check that it is the right file"
        )
    if np.ptp(s) == 0:
        warnings.warn(
            f"the saliency is constant ({s[0]:g} on {where}): it ranks nothing, so CC and NSS are "
            "undefined (NaN) and AUC is chance (0.5); check that the saliency is the right file",
            UserWarning,
            stacklevel=2,
        )
    return Evaluation(
        cc=correlation(s, g),
        sim=similarity(s, g),
        kld=kl_divergence(s, g),
        auc=auc(s, g, top=top),
        nss=nss(s, g, top=top),
        on=scored_on,
        elements=len(g),
        positives=int(positives(g, top).sum()),
        top=top,
    )


def load_values(path, *, attribute: str = "quality"):
    """Per-element values from a file, for :func:`evaluate` and ``cchsal evaluate``.

    ``.npy``: a 1-D array (or one column). ``.csv`` / ``.txt``: one number per line, an
    optional header line first. Any surface format :func:`cchsal.io.read` reads (``.ply``
    with a ``quality`` property, as ``cchsal saliency`` writes it): the per-vertex
    ``attribute``, together with the surface itself.

    Parameters
    ----------
    path : str or os.PathLike
    attribute : str
        The per-vertex property to read from a surface file.

    Returns
    -------
    values : (m,) float64
    surface : cchsal.io.Surface or None
        The surface the values came with (surface files only).

    Raises
    ------
    cchsal.errors.InputError
        A missing or unreadable file, values that are not one finite number per element,
        a surface file without ``attribute``.
    """
    import os



    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    check_input_file(path, allow_empty=suffix not in (".npy", ".csv", ".txt"))  # read() names the rest
    surface = None
    try:
        if suffix == ".npy":
            values = load_array(path)
        elif suffix in (".csv", ".txt"):
            with open(path, encoding="utf-8") as handle:
                lines = [line.strip() for line in handle if line.strip()]
            if lines and not _is_number(lines[0].split(",")[0]):
                lines = lines[1:]
            values = np.array([float(line.split(",")[0]) for line in lines])
        else:
            surface = read(path)
            if attribute not in surface.attributes:
                found = ", ".join(sorted(surface.attributes)) or "none"
                raise InputError(f"{path}: no per-vertex {attribute!r} property (found: {found})")
            values = surface.attributes[attribute]
    except (OSError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{path}: not readable as values ({exc})") from exc
    values = np.asarray(values)
    if values.ndim == 2 and values.shape[1] == 1:
        values = values[:, 0]
    if values.ndim != 1 or values.dtype.kind not in "iuf":
        raise InputError(f"{path}: expected one real number per element; got shape {values.shape}, dtype {values.dtype}")
    values = values.astype(np.float64)
    bad = int((~np.isfinite(values)).sum())
    if bad:
        raise InputError(f"{path}: {bad} NaN or infinite value(s)")
    return values, surface


def load_mask(path) -> np.ndarray:
    """The ``mask`` of :func:`evaluate` from a ``.npy`` file (for ``cchsal evaluate --mask``).

    Parameters
    ----------
    path : str or os.PathLike
        A ``.npy`` array of booleans (one per scored element) or of integer indices.

    Returns
    -------
    mask : (m,) bool or (j,) int
        As stored; :func:`evaluate` checks its length or range against what it scores.

    Raises
    ------
    cchsal.errors.InputError
        A missing file, one that is not a readable ``.npy`` array, or values that are
        neither booleans nor integers. The message starts with the path.
    """
    import os



    mask = load_array(os.fspath(path))
    if not isinstance(mask, np.ndarray) or mask.dtype.kind not in "biu":
        raise InputError(f"{path}: expected booleans or integer indices; got dtype {getattr(mask, 'dtype', '?')}")
    return mask


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
