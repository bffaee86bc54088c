"""Spectral mesh saliency of Song, Liu, Martin and Rosin (2014).

The saliency lives in the spectrum of the mesh Laplacian. With the graph weights
``W_ij = 1 / |v_i - v_j|^2`` on the mesh edges and ``D = diag(sum_j W_ij)``, the Laplacian
``L = D - W = B Lambda B^T`` has eigenvalues ``lambda_f`` (frequencies) and orthonormal
eigenvectors ``B``. The paper's steps:

1. the *log-Laplacian spectrum* ``L(f) = log |lambda_f|``;
2. the *spectral irregularity* ``R(f) = |L(f) - (h_n * L)(f)|``, the deviation of the
   log spectrum from its local average ``h_n`` over ``n = 9`` neighboring frequencies;
3. back to the spatial domain: ``S = B diag(exp R) B^T``, weighted element-wise by ``W``;
   the saliency of vertex ``i`` is the row sum ``s_i = sum_j W_ij S_ij``.

For efficiency the paper simplifies large meshes to about 3500 vertices first and computes
on the simplified mesh; here QEM (:func:`cchsal.simplification.simplify`) does that, the
``eigenvalues`` lowest frequencies come from ``scipy.sparse.linalg.eigsh`` (shift-invert),
and the result comes back to every input vertex by inverse-distance interpolation from
the 4 nearest simplified vertices.

Choices where the public description is silent (documented, testable):

- the zero eigenvalue of each connected component (``log 0``) is left out of the spectrum;
- only the ``eigenvalues`` lowest frequencies are used (default 100: the cost of the
  eigensolver grows with their number); since ``W_ii = 0`` only the off-diagonal ``S_ij``
  count, where ``B B^T = I`` adds nothing over the whole spectrum, so ``exp(R) - 1`` is
  used in place of ``exp(R)``: the same over the whole spectrum, and without the low-pass
  projector ``B_k B_k^T`` a truncated spectrum would add (on the simplified bumpy sphere
  the 10 % most salient vertices lie on the bumps 99.7 % of the time with ``exp(R) - 1``,
  86 % with ``exp(R)``, 200 frequencies);
- ``s_i`` can have either sign; the saliency is ``|s_i|``;
- the paper then considers the spectral saliency "at multiple spatial scales"; with
  ``smoothing=True`` (default) the field is Gaussian-smoothed on the simplified mesh at
  Lee et al.'s five scales ``sigma = (2, 3, 4, 5, 6) x 0.3 %`` of the bounding-box
  diagonal, and the five smoothed fields are averaged (``smoothing=False`` gives the
  spectral field of step 3 alone).

References
----------
R. Song, Y. Liu, R. R. Martin, P. L. Rosin, "Mesh saliency via spectral processing",
ACM Transactions on Graphics 33(1), article 6, 2014.

C. H. Lee, A. Varshney, D. W. Jacobs, "Mesh saliency", ACM SIGGRAPH 2005 (the scales).
"""

from __future__ import annotations

import numpy as np

from cchsal._validate import as_faces, as_points, as_rng, bbox_diagonal, positive_int
from cchsal.baselines._geometry import referenced
from cchsal.defaults import LEE_EPS_FRACTION, LEE_SCALES
from cchsal.simplification import simplify

__all__ = [
    "DEFAULT_EIGENVALUES",
    "DEFAULT_TARGET_VERTICES",
    "FILTER_SIZE",
    "laplacian",
    "spectral_irregularity",
    "spectral_saliency",
]

#: Vertices of the simplified mesh the saliency is computed on (the paper: about 3500).
DEFAULT_TARGET_VERTICES = 3500
#: Lowest frequencies used.
DEFAULT_EIGENVALUES = 100
#: Width of the local average of the log spectrum (the paper's n = 9).
FILTER_SIZE = 9
#: Laplacians up to this size are solved densely (LAPACK), larger ones with eigsh
#: (shift-invert): 100 eigenpairs of the 2,562-vertex bumpy sphere took 8 s against 48 s
#: for LAPACK's subset solver on the loaded 2-core machine.
DENSE_LIMIT = 1000
#: Input vertices interpolate the simplified mesh's values from this many nearest vertices.
INTERPOLATION_NEIGHBORS = 4


def _edges(faces):
    pairs = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    pairs = np.sort(pairs, axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(pairs, axis=0)


def laplacian(points, faces):
    """The paper's Laplacian ``L = D - W`` with ``W_ij = 1/|v_i - v_j|^2`` on mesh edges.

    Edges of zero length (coincident vertices) are left out.

    Parameters
    ----------
    points, faces : the mesh, (n, 3) float and (f, 3) int

    Returns
    -------
    laplacian : (n, n) scipy.sparse.csr_matrix
    edges : (e, 2) int64
        The undirected edges, ``i < j``, that carry a weight.
    weights : (e,) float64

    Raises
    ------
    ValueError
        Bad shapes or indices.

    Examples
    --------
    >>> import numpy as np
    >>> L, edges, w = laplacian(np.eye(3), np.array([[0, 1, 2]]))
    >>> np.allclose(L.toarray().sum(axis=1), 0), w.tolist()
    (True, [0.5, 0.5, 0.5])
    """
    from scipy import sparse

    points = as_points(points)
    faces = as_faces(faces, len(points))
    edges = _edges(faces)
    length2 = np.sum((points[edges[:, 0]] - points[edges[:, 1]]) ** 2, axis=1)
    keep = length2 > 0
    edges, weights = edges[keep], 1.0 / length2[keep]
    n = len(points)
    w = sparse.coo_matrix(
        (np.concatenate([weights, weights]), (np.concatenate([edges[:, 0], edges[:, 1]]),
                                              np.concatenate([edges[:, 1], edges[:, 0]]))),
        shape=(n, n),
    ).tocsr()
    degree = np.asarray(w.sum(axis=1)).ravel()
    return (sparse.diags(degree) - w).tocsr(), edges, weights


def spectral_irregularity(eigenvalues, filter_size: int = FILTER_SIZE) -> np.ndarray:
    """``R(f) = |log|lambda_f| - (h_n * log|lambda|)(f)|`` with a moving average of width n.

    The ends are padded by repeating the first and last value (so a linear log spectrum
    has zero irregularity away from nothing but its own curvature).

    Parameters
    ----------
    eigenvalues : (m,) float
        Non-zero, in increasing order.
    filter_size : int
        Odd width ``n`` of the moving average.

    Returns
    -------
    (m,) float64, >= 0

    Raises
    ------
    ValueError
        A zero eigenvalue; an even or non-positive filter size.

    Examples
    --------
    >>> import numpy as np
    >>> r = spectral_irregularity(np.exp(np.arange(1.0, 30.0)))
    >>> float(r[5:-5].max()) < 1e-12
    True
    """
    eigenvalues = np.asarray(eigenvalues, dtype=np.float64)
    filter_size = positive_int(filter_size, "filter_size")
    if filter_size % 2 == 0:
        raise ValueError(f"filter_size must be odd; got {filter_size}")
    if np.any(eigenvalues == 0) or not np.all(np.isfinite(eigenvalues)):
        raise ValueError("eigenvalues must be finite and non-zero (leave out the zero frequency)")
    log_spectrum = np.log(np.abs(eigenvalues))
    half = filter_size // 2
    padded = np.concatenate([np.full(half, log_spectrum[0]), log_spectrum, np.full(half, log_spectrum[-1])])
    average = np.convolve(padded, np.full(filter_size, 1.0 / filter_size), mode="valid")
    return np.abs(log_spectrum - average)


def _spectrum(lap, k, rng):
    """The k + 1 lowest eigenpairs of the PSD sparse Laplacian ``lap``."""
    m = lap.shape[0]
    if m <= DENSE_LIMIT:
        from scipy.linalg import eigh

        # only the wanted eigenpairs (LAPACK's MRRR): far cheaper than the whole spectrum
        return eigh(lap.toarray(), subset_by_index=[0, min(k, m - 1)], driver="evr")
    from scipy.sparse.linalg import eigsh

    scale = float(lap.diagonal().mean())
    # shift-invert just below 0: the PSD matrix minus a negative shift is positive definite
    values, vectors = eigsh(lap, k=k + 1, sigma=-1e-3 * scale, which="LM", v0=rng.random(m))
    order = np.argsort(values)
    return values[order], vectors[:, order]


def _spectral_field(points, faces, eigenvalues, filter_size, rng):
    lap, edges, weights = laplacian(points, faces)
    values, vectors = _spectrum(lap, min(eigenvalues, len(points) - 1), rng)
    tolerance = 1e-9 * max(float(np.abs(values).max()), 1e-300)
    nonzero = values > tolerance
    values, vectors = values[nonzero], vectors[:, nonzero]
    if len(values) < filter_size:
        raise ValueError(
            f"the mesh has only {len(values)} non-zero Laplacian frequencies; spectral saliency needs at least "
            f"{filter_size} (a mesh of at least {filter_size + 2} connected vertices)"
        )
    # S_ij = sum_f B_if exp(R_f) B_jf is needed on the edges only (W is zero elsewhere), where
    # i != j: there B B^T = I contributes nothing, so exp(R) - 1 gives the same S_ij over the
    # whole spectrum and keeps a truncated one from adding its low-pass projector B_k B_k^T
    boost = np.expm1(spectral_irregularity(values, filter_size))
    on_edges = np.einsum("ef,f,ef->e", vectors[edges[:, 0]], boost, vectors[edges[:, 1]])
    field = np.bincount(edges[:, 0], weights=weights * on_edges, minlength=len(points))
    field += np.bincount(edges[:, 1], weights=weights * on_edges, minlength=len(points))
    return np.abs(field)


def _smooth(points, values, sigmas):
    """Mean over ``sigmas`` of the Gaussian-weighted average of ``values`` within 2 sigma."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    out = np.zeros(len(points))
    for sigma in sigmas:
        pairs = tree.sparse_distance_matrix(tree, 2.0 * sigma, output_type="coo_matrix")
        weight = np.exp(-(pairs.data**2) / (2.0 * sigma**2))
        # the diagonal (distance 0) is not stored by sparse_distance_matrix: add it
        numerator = values + np.bincount(pairs.row, weights=weight * values[pairs.col], minlength=len(points))
        denominator = 1.0 + np.bincount(pairs.row, weights=weight, minlength=len(points))
        out += numerator / denominator
    return out / len(sigmas)


def spectral_saliency(
    points,
    faces,
    *,
    target_vertices: int = DEFAULT_TARGET_VERTICES,
    eigenvalues: int = DEFAULT_EIGENVALUES,
    filter_size: int = FILTER_SIZE,
    smoothing: bool = True,
    rng=0,
) -> np.ndarray:
    """Spectral mesh saliency (Song et al. 2014) at every input vertex.

    Parameters
    ----------
    points : (n, 3) float
    faces : (f, 3) int
        Required: the method works on the mesh's Laplacian.
    target_vertices : int
        Meshes with more vertices are simplified (QEM) to about this many first.
    eigenvalues : int
        Number of lowest non-zero frequencies used (default 100).
    filter_size : int
        Width of the local average of the log spectrum (odd).
    smoothing : bool
        Average the field over Lee's five Gaussian scales (see the module docstring).
    rng : int | numpy.random.Generator | None
        Start vector of the eigensolver (the result does not depend on it beyond its
        convergence tolerance).

    Returns
    -------
    (n,) float64, >= 0

    Raises
    ------
    ValueError
        No faces (a point cloud): the method needs a triangle mesh; bad shapes; too few
        connected vertices for ``filter_size`` frequencies.

    Examples
    --------
    >>> from cchsal.synthetic import bumpy_sphere
    >>> points, faces, on_bump = bumpy_sphere(subdivisions=3, rng=0)
    >>> s = spectral_saliency(points, faces)
    >>> s.shape
    (642,)
    """
    from scipy.spatial import cKDTree


    points = as_points(points)
    if faces is None:
        raise ValueError(
            "spectral saliency needs a triangle mesh (faces): it works on the mesh Laplacian; for a point cloud "
            "use absh, absk, surface-variation, cluster, cch or lee"
        )
    faces = as_faces(faces, len(points))
    if len(faces) == 0:
        raise ValueError("spectral saliency needs a triangle mesh; faces is empty")
    target_vertices = positive_int(target_vertices, "target_vertices", minimum=filter_size + 2)
    eigenvalues = positive_int(eigenvalues, "eigenvalues", minimum=filter_size)
    rng = as_rng(rng)
    used = referenced(faces, len(points))
    index = np.cumsum(used) - 1
    mesh_points, mesh_faces = points[used], index[faces]
    if len(mesh_points) > target_vertices:
        target_faces = max(4, int(round(len(mesh_faces) * target_vertices / len(mesh_points))))
        mesh_points, mesh_faces = simplify(mesh_points, mesh_faces, target_faces=target_faces)
    field = _spectral_field(mesh_points, mesh_faces, eigenvalues, filter_size, rng)
    if smoothing:
        eps = LEE_EPS_FRACTION * bbox_diagonal(points)
        if eps > 0:
            field = _smooth(mesh_points, field, [s * eps for s in LEE_SCALES])
    if len(mesh_points) == len(points) and used.all():
        return field
    k = min(INTERPOLATION_NEIGHBORS, len(mesh_points))
    distance, nearest = cKDTree(mesh_points).query(points, k=k)
    distance, nearest = distance.reshape(len(points), k), nearest.reshape(len(points), k)
    weight = 1.0 / np.maximum(distance, 1e-12 * max(bbox_diagonal(points), 1e-300))
    return np.sum(weight * field[nearest], axis=1) / weight.sum(axis=1)
