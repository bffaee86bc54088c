"""Point-to-point ICP registration and the paper's registration protocol (III-B, docs/method.rst, section 'Registration protocol').

The paper judges a saliency by what it is good for: keep ``P %`` of the points chosen by
their saliency (:mod:`cchsal.sampling`), rotate that subset, and let ICP register it back
onto the whole cloud (eq. 6, ``V' = R_θ · D(V)``). The better the kept points capture the
shape, the smaller the registration error. This module holds the rest of that protocol,
each piece usable alone:

- registration: :func:`register` (and :class:`ICPTarget` to reuse one target), point-to-point
  ICP through small_gicp (``pip install 'cchsal[register]'``); both return an
  :class:`ICPResult`;
- the protocol: :func:`rotation_about_axis`, :func:`rotation_angle_deg`,
  :func:`registration_errors` and :func:`registration_trial` (docs/method.rst, section 'Registration protocol').

The samplers used to live here; they are re-exported from :mod:`cchsal.sampling` so that
``from cchsal.registration import sample_by_saliency`` keeps working.

References
----------
.. [1] Y. Wei, Y. Gao, X. Ji, S. Chen, "Surface Saliency Detection Based on Curvature
   Co-Occurrence Histograms", IEEE Access, section III-B and Fig. 9.
.. [2] P. J. Besl, N. D. McKay, "A method for registration of 3-D shapes", IEEE TPAMI
   14(2), 1992.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

import cchsal._optional as extras
from cchsal._validate import (
    as_points, as_rng, bbox_diagonal, from_local_transform, local_frame, one_of, positive, positive_int,
    to_local_transform,
)
from cchsal.defaults import REGISTRATION_ANGLE_DEG
from cchsal.sampling import (  # noqa: F401 - re-exported for the module's old users
    SAMPLING_MODES,
    sample_by_saliency,
    sample_count,
    sample_uniform,
    sample_voxel,
    voxel_size_for_fraction,
)
from cchsal import keypoint_detection  # coarse_register through the module: Open3D only inside it
from cchsal.keypoint_detection import point_spacing

#: Named initial guesses of :func:`register`.
REGISTRATION_INITS = ("identity", "keypoints")
#: Default axis of the registration protocol (docs/method.rst, section 'Registration protocol'), normalized where it is used.
REGISTRATION_AXIS = (1.0, 1.0, 1.0)
#: ICP stops when one iteration changes the rotation by less than this (degrees) and the
#: translation by less than ICP_TRANSLATION_EPSILON_FRACTION of the target's bbox diagonal.
#: small_gicp's defaults (0.1 degree, 1e-3 scene units) stop early on small models: on the
#: bunny (diagonal 0.27), a 1 % sample rotated 20 degrees ended 0.65 degrees off with them
#: and exact with these (tests/test_register.py); the absolute 1e-3 was the culprit there.
ICP_ROTATION_EPSILON_DEG = 1e-7
ICP_TRANSLATION_EPSILON_FRACTION = 1e-9
#: Iteration cap of :func:`register`.
ICP_MAX_ITERATIONS = 100
#: Fewest source points ICP takes: with 10 or fewer, nearest-point pairs hardly constrain
#: a rigid motion (small_gicp prints a warning of its own there, past Python).
MIN_ICP_POINTS = 11
#: :func:`register` warns when fewer than this share of the source points end within
#: OVERLAP_SPACINGS point spacings of the target: the transform is then probably wrong.
MIN_OVERLAP = 0.5
OVERLAP_SPACINGS = 3.0
#: Tolerance on R^T R = I and det R = 1 when a matrix is taken as a rotation.
_ROTATION_TOLERANCE = 1e-6


# --------------------------------------------------------------------------- transforms


def _as_transform(transform, name: str) -> np.ndarray:
    """A (4, 4) rigid transform: finite, last row (0, 0, 0, 1), rotation block proper."""
    try:
        arr = np.asarray(transform, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a (4, 4) array of numbers; got {type(transform).__name__}") from exc
    if arr.shape != (4, 4):
        raise ValueError(f"{name} must have shape (4, 4); got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has NaN or infinite entries")
    if not np.allclose(arr[3], [0.0, 0.0, 0.0, 1.0], rtol=0, atol=_ROTATION_TOLERANCE):
        raise ValueError(f"{name} must have last row (0, 0, 0, 1); got {arr[3].tolist()}")
    _as_rotation(arr[:3, :3], name)
    return arr


def _as_rotation(matrix, name: str) -> np.ndarray:
    rotation = np.asarray(matrix, dtype=np.float64)
    deviation = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if deviation > _ROTATION_TOLERANCE:
        raise ValueError(f"{name} must be a rotation (R^T R = I); |R^T R - I| reaches {deviation:.3g}")
    determinant = float(np.linalg.det(rotation))
    if determinant < 0:
        raise ValueError(f"{name} must be a proper rotation (det R = +1); got det {determinant:.6g}")
    return rotation


def apply_transform(transform, points) -> np.ndarray:
    """Apply a (4, 4) rigid transform to points.

    Parameters
    ----------
    transform : (4, 4) float
        Rigid transform, acting on column vectors: ``x' = R x + t``.
    points : (n, 3) float

    Returns
    -------
    (n, 3) float64
        The transformed points, in input order.
    """
    transform = _as_transform(transform, "transform")
    points = as_points(points)
    return points @ transform[:3, :3].T + transform[:3, 3]


def rotation_about_axis(axis, angle_deg, center=None) -> np.ndarray:
    """Rigid transform that rotates by ``angle_deg`` about an axis through ``center``.

    Parameters
    ----------
    axis : (3,) float
        Direction of the axis (any non-zero length; it is normalized). The rotation is
        counter-clockwise seen from the tip of ``axis`` (right-hand rule).
    angle_deg : float
        Angle in degrees.
    center : (3,) float, optional
        A point on the axis; the origin if omitted. The protocol uses the centroid of the
        cloud (docs/method.rst, section 'Registration protocol').

    Returns
    -------
    transform : (4, 4) float64
        ``x' = R (x - c) + c`` as a homogeneous matrix for column vectors.

    Raises
    ------
    ValueError
        If ``axis`` or ``center`` is not three finite numbers, ``axis`` is zero, or the
        angle is not finite.

    Examples
    --------
    >>> import numpy as np
    >>> T = rotation_about_axis((0, 0, 1), 90.0)
    >>> np.round(T[:3, :3] @ [1.0, 0.0, 0.0], 12) + 0.0
    array([0., 1., 0.])
    """
    axis_vector = _as_vector(axis, "axis")
    length = float(np.linalg.norm(axis_vector))
    if length == 0:
        raise ValueError("axis must be a non-zero vector; got (0, 0, 0)")
    unit = axis_vector / length
    center_vector = np.zeros(3) if center is None else _as_vector(center, "center")
    if isinstance(angle_deg, bool) or not isinstance(angle_deg, numbers.Real) or not np.isfinite(angle_deg):
        raise ValueError(f"angle_deg must be a finite number; got {angle_deg!r}")
    angle = np.radians(float(angle_deg))
    cross = np.array([[0.0, -unit[2], unit[1]], [unit[2], 0.0, -unit[0]], [-unit[1], unit[0], 0.0]])
    # Rodrigues: R = I + sin(a) K + (1 - cos(a)) K^2.
    rotation = np.eye(3) + np.sin(angle) * cross + (1.0 - np.cos(angle)) * (cross @ cross)
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = center_vector - rotation @ center_vector
    return transform


def _as_vector(value, name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be three numbers; got {type(value).__name__}") from exc
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,); got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite; got {arr.tolist()}")
    return arr


def rotation_angle_deg(rotation) -> float:
    """Rotation angle, in degrees in [0, 180], of a rotation matrix or rigid transform.

    Parameters
    ----------
    rotation : (3, 3) or (4, 4) float
        A rotation matrix, or a rigid transform whose upper-left block is one.

    Returns
    -------
    float
        The angle θ of the axis-angle form of ``R``.

    Raises
    ------
    ValueError
        If the shape is neither (3, 3) nor (4, 4), or the block is not a proper rotation
        (to 1e-6).

    Notes
    -----
    ``atan2(|R - R^T| / (2 √2), (tr R - 1) / 2)``, i.e. ``atan2(sin θ, cos θ)``, rather
    than ``arccos((tr R - 1) / 2)``, whose rounding error near θ = 0 is about 1e-6°.

    Examples
    --------
    >>> round(rotation_angle_deg(rotation_about_axis((1, 1, 1), 20.0)), 12)
    20.0
    """
    arr = np.asarray(rotation, dtype=np.float64)
    if arr.shape == (4, 4):
        arr = _as_transform(arr, "rotation")[:3, :3]
    elif arr.shape == (3, 3):
        if not np.isfinite(arr).all():
            raise ValueError("rotation has NaN or infinite entries")
        arr = _as_rotation(arr, "rotation")
    else:
        raise ValueError(f"rotation must have shape (3, 3) or (4, 4); got {arr.shape}")
    skew = np.array([arr[2, 1] - arr[1, 2], arr[0, 2] - arr[2, 0], arr[1, 0] - arr[0, 1]])
    sine = 0.5 * float(np.linalg.norm(skew))
    cosine = 0.5 * (float(np.trace(arr)) - 1.0)
    return float(np.degrees(np.arctan2(sine, cosine)))


# --------------------------------------------------------------------------- ICP


@dataclass(frozen=True)
class ICPResult:
    """What one ICP run found.

    Attributes
    ----------
    transform : (4, 4) float64
        Maps the source onto the target: ``target ≈ R source + t``.
    rmse : float
        Root mean square distance, in scene units, from each transformed source point to
        its nearest target point, over the pairs within the correspondence distance
        (``inf`` if there is none).
    n_inliers : int
        Number of those pairs.
    iterations : int
        ICP iterations run.
    converged : bool
        Whether the convergence criteria were met before ``max_iterations``.
    """

    transform: np.ndarray
    rmse: float
    n_inliers: int
    iterations: int
    converged: bool

    def __iter__(self):
        """``transform, rmse = result``: the pair :func:`register` returned before it
        returned the whole result."""
        return iter((self.transform, self.rmse))


class ICPTarget:
    """A target cloud prepared once (k-d tree built) for many point-to-point ICP runs.

    Parameters
    ----------
    target : (n, 3) float
        The fixed cloud (the paper's ``V``).
    num_threads : int
        Threads for the k-d tree and for ICP (default 1, which is also deterministic).

    Raises
    ------
    ImportError
        If small_gicp is not installed (``pip install 'cchsal[register]'``).

    Notes
    -----
    small_gicp is driven through its ``PointCloud`` / ``KdTree`` interface on purpose: its
    plain-array overload of ``align`` voxel-downsamples both clouds first (0.25 scene units
    by default), which would undo the sampling under test.

    Examples
    --------
    >>> import numpy as np
    >>> grid = np.stack(np.meshgrid(*[np.linspace(0, 1, 6)] * 3), -1).reshape(-1, 3)
    >>> moved = apply_transform(rotation_about_axis((0, 0, 1), 5.0, (0.5, 0.5, 0.5)), grid)
    >>> result = ICPTarget(grid).align(moved)
    >>> round(rotation_angle_deg(result.transform), 6), result.rmse < 1e-9
    (5.0, True)
    """

    def __init__(self, target, *, num_threads: int = 1):
        self._small_gicp = extras.require("small_gicp", "Registration")
        self.points = as_points(target, "target")
        self.num_threads = positive_int(num_threads, "num_threads")
        self.diagonal = bbox_diagonal(self.points)
        # ICP on local coordinates: about a far origin (a georeferenced scan, 1e7) each
        # iteration's rotation is mostly translation, and the estimate ended degrees off
        local, self._origin = local_frame(self.points)
        self._cloud = self._small_gicp.PointCloud(local)
        self._tree = self._small_gicp.KdTree(self._cloud, num_threads=self.num_threads)

    def align(self, source, *, init=None, max_iterations: int = ICP_MAX_ITERATIONS, max_correspondence_distance=None,
              rotation_epsilon_deg: float = ICP_ROTATION_EPSILON_DEG, translation_epsilon=None) -> ICPResult:  # fmt: skip
        """Register ``source`` onto the prepared target; see :func:`register`."""
        # Three points fix a rigid transform; small_gicp itself prints a warning (to the
        # console, not through Python) for sources of 10 points or fewer.
        source = _icp_source(source)
        init = np.eye(4) if init is None else _as_transform(init, "init")
        source, source_origin = local_frame(source)
        init = to_local_transform(init, source_origin, self._origin)
        max_iterations = positive_int(max_iterations, "max_iterations")
        distance = positive(max_correspondence_distance, "max_correspondence_distance", allow_none=True)
        distance = np.inf if distance is None else distance
        rotation_epsilon = np.radians(positive(rotation_epsilon_deg, "rotation_epsilon_deg"))
        if translation_epsilon is None:
            # A target of coincident points has no scale; any tiny absolute epsilon will do.
            translation_epsilon = ICP_TRANSLATION_EPSILON_FRACTION * (self.diagonal or 1.0)
        translation_epsilon = positive(translation_epsilon, "translation_epsilon")

        result = self._small_gicp.align(
            self._cloud,
            self._small_gicp.PointCloud(source),
            self._tree,
            init_T_target_source=init,
            registration_type="ICP",
            max_correspondence_distance=distance,
            num_threads=self.num_threads,
            max_iterations=max_iterations,
            rotation_epsilon=rotation_epsilon,
            translation_epsilon=translation_epsilon,
        )
        transform = np.array(result.T_target_source, dtype=np.float64)
        # small_gicp's `error` is its internal cost; measure the RMSE of matched pairs directly.
        moved = source @ transform[:3, :3].T + transform[:3, 3]
        transform = from_local_transform(transform, source_origin, self._origin)
        _, squared = self._tree.batch_nearest_neighbor_search(moved, num_threads=self.num_threads)
        squared = np.asarray(squared, dtype=np.float64)
        inliers = squared <= distance * distance
        rmse = float(np.sqrt(squared[inliers].mean())) if inliers.any() else float("inf")
        return ICPResult(
            transform=transform,
            rmse=rmse,
            n_inliers=int(inliers.sum()),
            iterations=int(result.iterations),
            converged=bool(result.converged),
        )


def register(
    source,
    target,
    *,
    init=None,
    max_iterations: int = ICP_MAX_ITERATIONS,
    max_correspondence_distance=None,
    rotation_epsilon_deg: float = ICP_ROTATION_EPSILON_DEG,
    translation_epsilon=None,
    num_threads: int = 1,
):
    """Point-to-point ICP (Besl and McKay 1992) that registers ``source`` onto ``target`` (paper III-B).

    Parameters
    ----------
    source : (m, 3) float
        The moving cloud (the paper's ``V'``).
    target : (n, 3) float
        The fixed cloud (the paper's ``V``).
    init : (4, 4) float, "identity", "keypoints" or None
        Initial guess of the source-to-target transform. None or ``"identity"``: the
        identity (the paper's protocol). ``"keypoints"``: a global registration from any
        pose first, FPFH descriptors at saliency keypoints matched by RANSAC
        (:func:`cchsal.keypoint_detection.coarse_register`, needs the ``keypoints`` extra), then ICP
        from there; benchmarks/log/keypoints.md measures it.
    max_iterations : int
        Iteration cap (default 100).
    max_correspondence_distance : float, optional
        Pairs farther apart than this (scene units) are ignored. Default: no limit, plain
        ICP, which suits the protocol: every source point has its true partner in the
        target. Set it for clouds that only partly overlap.
    rotation_epsilon_deg : float
        Stop when an iteration changes the rotation by less than this many degrees
        (default 1e-7) ...
    translation_epsilon : float, optional
        ... and the translation by less than this (scene units); default 1e-9 of the
        target's bbox diagonal. small_gicp's own defaults (0.1°, 1e-3 scene units) are
        absolute and stopped a 20° registration of a 1 % bunny sample 0.65° short.
    num_threads : int
        Threads used by small_gicp (default 1).

    Returns
    -------
    ICPResult
        ``transform`` (4, 4) float64, the rigid transform mapping ``source`` onto
        ``target`` (``target ≈ R source + t``); ``rmse``, the final root mean square
        distance, in scene units, of the matched pairs (each transformed source point and
        its nearest target point within the correspondence distance; ``inf`` if no pair
        is within it); ``n_inliers``, ``iterations``, ``converged``. It unpacks as
        ``transform, rmse = register(...)``.

    Raises
    ------
    ImportError
        If small_gicp is not installed, or Open3D for ``init="keypoints"``.
    ValueError
        On malformed clouds (the source needs at least 3 points), a non-rigid or unknown
        ``init`` or non-positive tolerances.

    See Also
    --------
    ICPTarget : the same with the target's k-d tree built once.

    Examples
    --------
    >>> import numpy as np
    >>> grid = np.stack(np.meshgrid(*[np.linspace(0, 1, 6)] * 3), -1).reshape(-1, 3)
    >>> moved = grid + [0.02, 0.0, 0.01]
    >>> T, rmse = register(moved, grid)
    >>> np.round(T[:3, 3], 9) + 0.0
    array([-0.02,  0.  , -0.01])
    """
    # the tolerances and sizes checked before the coarse step, which takes seconds
    positive(max_correspondence_distance, "max_correspondence_distance", allow_none=True)
    source = _icp_source(source)
    target = as_points(target, "target", min_count=MIN_ICP_POINTS)
    if isinstance(init, str):
        one_of(init, "init", REGISTRATION_INITS)
        if init == "identity":
            init = None
        else:
            init = keypoint_detection.coarse_register(source, target).transform
    result = ICPTarget(target, num_threads=num_threads).align(
        source,
        init=init,
        max_iterations=max_iterations,
        max_correspondence_distance=max_correspondence_distance,
        rotation_epsilon_deg=rotation_epsilon_deg,
        translation_epsilon=translation_epsilon,
    )
    _warn_on_poor_overlap(source, target, result.transform)
    return result


def _icp_source(source):
    source = as_points(source, "source", min_count=3)
    if len(source) < MIN_ICP_POINTS:
        raise ValueError(
            f"source holds {len(source)} points; ICP needs at least {MIN_ICP_POINTS}: with fewer, "
            "nearest-point pairs hardly constrain a rigid motion and the transform means little"
        )
    return source


def _warn_on_poor_overlap(source, target, transform) -> None:
    """A :func:`register` result that leaves most of the source away from the target is
    probably wrong (a coarse start outside ICP's basin), unless the scans overlap that little."""
    import warnings

    from scipy.spatial import cKDTree


    try:
        reach = OVERLAP_SPACINGS * point_spacing(target)
    except ValueError:  # a target of coincident points: nothing to measure against
        return
    moved = source @ transform[:3, :3].T + transform[:3, 3]
    distance, _ = cKDTree(target).query(moved, distance_upper_bound=reach)
    share = float(np.mean(np.isfinite(distance)))
    if share < MIN_OVERLAP:
        warnings.warn(
            f"after registration only {share:.0%} of the source points lie within {OVERLAP_SPACINGS:g} point "
            f"spacings ({reach:.3g}) of the target: the transform is probably wrong, unless the scans overlap "
            "that little; try another start (init='identity' from a rough alignment) or denser scans",
            UserWarning,
            stacklevel=3,
        )


# --------------------------------------------------------------------------- protocol


def registration_errors(source_original, transform_true, transform_est, *, source=None, diagonal=None) -> dict:
    """Errors of an estimated registration against the ground truth (docs/method.rst, section 'Registration protocol').

    The protocol moves the kept points ``v_i`` by a known rigid transform ``T``
    (``v'_i = T v_i``, plus noise in the harder variant) and estimates ``T̂`` mapping ``V'``
    back onto ``V``; a perfect estimate is ``T̂ = T^-1``.

    Parameters
    ----------
    source_original : (m, 3) float
        The kept points at their original positions ``v_i`` (``D(V)``).
    transform_true : (4, 4) float
        ``T``, the transform that made the source: ``v'_i = T v_i``.
    transform_est : (4, 4) float
        ``T̂``, the estimated source-to-target transform (what :func:`register` returns).
    source : (m, 3) float, optional
        The source as registered, ``v'_i``, when it differs from ``T v_i`` (noise). By
        default ``v'_i = T v_i``.
    diagonal : float, optional
        Length that the RMSE is divided by; default the bbox diagonal of
        ``source_original``. The protocol passes the diagonal of the whole model.

    Returns
    -------
    dict
        ``rmse``: ``sqrt(mean |T̂ v'_i - v_i|²) / diagonal``, the paper's RMSE over
        ground-truth correspondences (with noise it includes the noise itself);
        ``rmse_transform``: the same with ``v'_i = T v_i`` — the error of the transform
        alone, equal to ``rmse`` without noise;
        ``theta_true_deg``: the angle θ of ``T``; ``theta_est_deg``: the angle θ̂ of ``T̂``;
        ``delta_theta_deg``: ``|θ - θ̂|``, the paper's Δθ;
        ``residual_angle_deg``: the angle of ``R̂ R_θ``, 0 exactly when the rotations
        cancel;
        ``translation_error``: ``|t|`` of ``T̂ T`` (where the origin goes) / ``diagonal``.

    Raises
    ------
    ValueError
        On malformed points or transforms, a ``source`` of another shape, or a zero
        ``diagonal``.

    Notes
    -----
    ``T̂`` undoes ``T``, so its rotation is ``R_θ^-1``, whose angle is θ as well (angles
    are taken in [0°, 180°] and a rotation and its inverse share one): θ̂ is compared with θ
    directly, as the paper does. Δθ only compares magnitudes and is blind to the axis — a
    rotation by θ about a wrong axis gives Δθ = 0 — so the residual angle of ``R̂ R_θ``
    is reported beside it. Always ``Δθ <= residual`` (the triangle inequality on SO(3)).
    """
    original = as_points(source_original, "source_original")
    transform_true = _as_transform(transform_true, "transform_true")
    transform_est = _as_transform(transform_est, "transform_est")
    if diagonal is None:
        diagonal = bbox_diagonal(original)
        if diagonal == 0:
            raise ValueError("source_original has a zero bbox diagonal; pass diagonal=")
    diagonal = positive(diagonal, "diagonal")
    composed = transform_est @ transform_true
    recovered_exact = original @ composed[:3, :3].T + composed[:3, 3]
    rmse_transform = float(np.sqrt(((recovered_exact - original) ** 2).sum(axis=1).mean())) / diagonal
    if source is None:
        rmse = rmse_transform
    else:
        moved = as_points(source, "source")
        if moved.shape != original.shape:
            raise ValueError(f"source must have the shape of source_original {original.shape}; got {moved.shape}")
        recovered = moved @ transform_est[:3, :3].T + transform_est[:3, 3]
        rmse = float(np.sqrt(((recovered - original) ** 2).sum(axis=1).mean())) / diagonal
    theta_true = rotation_angle_deg(transform_true)
    theta_est = rotation_angle_deg(transform_est)
    return {
        "rmse": rmse,
        "rmse_transform": rmse_transform,
        "theta_true_deg": theta_true,
        "theta_est_deg": theta_est,
        "delta_theta_deg": abs(theta_true - theta_est),
        "residual_angle_deg": rotation_angle_deg(composed),
        "translation_error": float(np.linalg.norm(composed[:3, 3])) / diagonal,
    }


def _as_indices(indices, n: int, name: str) -> np.ndarray:
    arr = np.asarray(indices)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty (m,) array of point indices; got shape {arr.shape}")
    if arr.dtype.kind not in "iu":
        raise TypeError(f"{name} must hold integer indices; got dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    if arr.min() < 0 or arr.max() >= n:
        raise ValueError(f"{name} must index points in [0, {n}); got indices from {arr.min()} to {arr.max()}")
    if np.unique(arr).size != arr.size:
        raise ValueError(f"{name} must not repeat a point; got {arr.size - np.unique(arr).size} repeat(s)")
    return arr


def registration_trial(
    points,
    sample_indices,
    *,
    angle_deg: float = REGISTRATION_ANGLE_DEG,
    axis=REGISTRATION_AXIS,
    noise_sigma: float = 0.0,
    rng=None,
    icp_target: ICPTarget | None = None,
    max_iterations: int = ICP_MAX_ITERATIONS,
    max_correspondence_distance=None,
) -> dict:
    """One run of the paper's registration protocol (eq. 6, docs/method.rst, section 'Registration protocol').

    ``V' = R_θ · D(V)`` (+ Gaussian noise): the kept points are rotated by ``angle_deg``
    about ``axis`` through the centroid of all points, then ICP registers ``V'`` onto the
    whole cloud ``V``, starting from the identity, and :func:`registration_errors` scores
    the estimate.

    Parameters
    ----------
    points : (n, 3) float
        The model ``V``, the target.
    sample_indices : (m,) int
        The kept points ``D(V)``, e.g. from :func:`sample_by_saliency`; distinct, in
        ``[0, n)``.
    angle_deg : float
        θ, default 20° as in the paper.
    axis : (3,) float
        Rotation axis direction, default (1, 1, 1)/√3.
    noise_sigma : float
        Standard deviation of isotropic Gaussian noise added to every coordinate of ``V'``,
        as a fraction of the bbox diagonal of ``points`` (default 0: the paper's protocol).
    rng : int, numpy.random.Generator or None
        Seed or generator for the noise.
    icp_target : ICPTarget, optional
        ``ICPTarget(points)`` built once, to reuse its k-d tree across trials.
    max_iterations : int
        ICP iteration cap.
    max_correspondence_distance : float, optional
        Passed to ICP (default: no limit).

    Returns
    -------
    dict
        Everything :func:`registration_errors` returns (``rmse`` and ``rmse_transform`` as
        fractions of the bbox diagonal of ``points``, angles in degrees), plus
        ``n_points``, ``n_sampled``, ``angle_deg``, ``noise_sigma``, ``icp_rmse`` (ICP's own
        nearest-neighbor RMSE / diagonal), ``icp_iterations``, ``icp_converged``,
        ``transform_true`` and ``transform_est`` ((4, 4) arrays).

    Raises
    ------
    ValueError
        On malformed input, repeated or out-of-range indices, a negative ``noise_sigma``,
        or an ``icp_target`` built on other points.
    """
    points = as_points(points)
    indices = _as_indices(sample_indices, points.shape[0], "sample_indices")
    if isinstance(noise_sigma, bool) or not isinstance(noise_sigma, numbers.Real):
        raise TypeError(f"noise_sigma must be a number; got {type(noise_sigma).__name__}")
    if not (np.isfinite(noise_sigma) and noise_sigma >= 0):
        raise ValueError(f"noise_sigma must be a finite number >= 0; got {noise_sigma!r}")
    diagonal = bbox_diagonal(points)
    if diagonal == 0:
        raise ValueError("points must not all coincide: the errors are fractions of the bbox diagonal")
    if icp_target is None:
        icp_target = ICPTarget(points)
    elif not isinstance(icp_target, ICPTarget):
        raise TypeError(f"icp_target must be an ICPTarget; got {type(icp_target).__name__}")
    elif icp_target.points.shape != points.shape or not np.array_equal(icp_target.points, points):
        raise ValueError("icp_target must be built on the same points as the trial")

    transform_true = rotation_about_axis(axis, angle_deg, points.mean(axis=0))
    original = points[indices]
    source = original @ transform_true[:3, :3].T + transform_true[:3, 3]
    noisy = noise_sigma > 0
    if noisy:
        source = source + as_rng(rng).normal(scale=noise_sigma * diagonal, size=source.shape)
    result = icp_target.align(
        source, max_iterations=max_iterations, max_correspondence_distance=max_correspondence_distance
    )
    errors = registration_errors(
        original, transform_true, result.transform, source=source if noisy else None, diagonal=diagonal
    )
    return {
        "n_points": int(points.shape[0]),
        "n_sampled": int(indices.size),
        "angle_deg": float(angle_deg),
        "noise_sigma": float(noise_sigma),
        **errors,
        "icp_rmse": result.rmse / diagonal,
        "icp_iterations": result.iterations,
        "icp_converged": result.converged,
        "transform_true": transform_true,
        "transform_est": result.transform,
    }
