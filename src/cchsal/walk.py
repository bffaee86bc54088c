"""The walk layer: how every pair kernel of cchsal visits the balls of a row grid.

A :class:`cchsal.neighbors.RadiusGrid` is built in NumPy; what its kernels read of it
travels as one argument, a :class:`Grid` (a ``typing.NamedTuple``, which numba types by
its fields and caches across processes like any array argument). On it this module gives
the pieces that every walk shares, and nothing else:

* :func:`ball_ranges` / :func:`forward_ranges`: the sorted-position ranges that hold
  every neighbor of a center within a radius (all of them, or only those after the
  center in the grid's order: a self-join then visits every unordered pair once);
* :func:`inside_chunk`: the exact ball test of the candidates of one chunk of a range
  (``CHUNK`` candidates at most) into a 0/1 buffer, a loop that vectorizes;
  :func:`weights_chunk` is its weighted twin (the Gaussian weight of
  :mod:`cchsal.smooth`, 0 outside the ball);
* :func:`range_buffers`: the two range buffers a kernel allocates once;
* :func:`fixed_point_round`: a fixed-point term rounded to int64 as ``np.rint`` does, in
  operations that vectorize (the Gaussian sums round one term per pair).

Each algorithm (a histogram, a table sum, a Gaussian sum, a fit, a count) keeps only its
own accumulator: a loop over the ranges, each cut into chunks, the chunk tested by one of
the helpers and added to the accumulator. The helpers are ``inline="always"`` (compiled
into each kernel, so the chunk loops vectorize as if written there); the row walk is an
ordinary function compiled once. Private functions that only kernels call
(``_ranges_in_rows``, ``_find_row``, the curvature fit's helpers) are compiled without
numba's Python and C entry points (``no_cpython_wrapper``, ``no_cfunc_wrapper``), which
a first run would otherwise compile for each: calling one from Python would crash the
interpreter, so only jitted code may call them (the public functions here keep the
Python entry point). A function cannot be handed to a kernel instead: a
function passed as an argument, or captured in a closure, makes numba compile the kernel
again in every process (docs/design.md, "The walk layer", has the experiment).

The grid need not hold every point: a kernel reads centers from their own coordinate
arrays and neighbors from the grid, whose ``order`` maps its sorted positions back to the
rows it was built from; a grid of a subset (a random level of the cloud, a tile plus its
halo) is walked the same way.

Row layout (:mod:`cchsal.neighbors`): points binned into square rows of side ``cell`` in
the (y, z) plane, sorted by (row, x). For one center the rows whose square comes within
the radius are looked up and, inside each, the x-interval the ball allows is found by
binary search.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = [
    "CHUNK", "GRID_FIELDS", "SLACK", "Grid", "GridFields", "ball_chunks", "ball_ranges", "chunk_buffers", "fixed_point_round", "forward_chunks", "forward_ranges", "gaussian_weight",
    "inside_chunk", "point", "range_buffers", "squared_distance", "weights_chunk",
]

#: Candidates per chunk of the two-step inner loops (the 0/1 or weight buffer stays in L1).
CHUNK = 512
#: Relative slack on the pruning bounds so that rounding in the row assignment never
#: drops a true neighbor; the exact distance test of each kernel has the last word.
SLACK = 1e-9


class Grid(NamedTuple):
    """What the kernels read of a :class:`cchsal.neighbors.RadiusGrid`, as one argument."""

    xs: np.ndarray
    ys: np.ndarray
    zs: np.ndarray
    row_keys: np.ndarray
    row_start: np.ndarray
    dense_rows: np.ndarray
    origin_y: float
    origin_z: float
    cell: float
    ny: int
    nz: int


#: The names of :class:`Grid`'s fields, in order.
GRID_FIELDS = Grid._fields


class GridFields:
    """Mixin: the fields of the :class:`Grid` held in the attribute named ``GRID_ATTRIBUTE``
    read as attributes of the holder (``holder.xs`` is ``holder.<GRID_ATTRIBUTE>.xs``)."""

    GRID_ATTRIBUTE = "grid"

    def __getattr__(self, name):
        if name in GRID_FIELDS:
            return getattr(getattr(self, self.GRID_ATTRIBUTE), name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


@njit(cache=True, inline="always")
def _lower_bound(values, lo, hi, target):
    # first position in values[lo:hi] with values[pos] >= target
    while lo < hi:
        mid = (lo + hi) >> 1
        if values[mid] < target:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def _upper_bound(values, lo, hi, target):
    # first position in values[lo:hi] with values[pos] > target
    while lo < hi:
        mid = (lo + hi) >> 1
        if values[mid] <= target:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def _gap(p, lo, cell):
    # distance from p to the interval [lo, lo + cell] of a row
    if p < lo:
        return lo - p
    if p > lo + cell:
        return p - (lo + cell)
    return 0.0


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _find_row(key, row_keys, dense_rows):
    if dense_rows.shape[0] > 0:
        return dense_rows[key]
    pos = _lower_bound(row_keys, 0, row_keys.shape[0], key)
    if pos < row_keys.shape[0] and row_keys[pos] == key:
        return pos
    return -1


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _ranges_in_rows(first, own_row, own_iz, own_iy, px, py, pz, radius, grid, out_lo, out_hi):
    # The one row walk behind ball_ranges (first = 0, own_row = -1: every row in reach)
    # and forward_ranges (only sorted positions >= first; rows before the point's own
    # row, (own_iz, own_iy), hold none of them and are skipped without a lookup).
    # Compiled once, not inlined: numba's inlining copies a function's IR block by block
    # into every caller (a third of a second of a first run for this one), and the warm
    # walks run as fast (benchmarks/log/benchmarks.md, "First run").
    xs = grid.xs
    row_keys = grid.row_keys
    row_start = grid.row_start
    dense_rows = grid.dense_rows
    origin_y = grid.origin_y
    origin_z = grid.origin_z
    cell = grid.cell
    ny = grid.ny
    nz = grid.nz
    r2 = radius * radius
    reach = radius * (1.0 + SLACK) + cell * SLACK
    iy0 = int(np.floor((py - reach - origin_y) / cell))
    iy1 = int(np.floor((py + reach - origin_y) / cell))
    iz0 = int(np.floor((pz - reach - origin_z) / cell))
    iz1 = int(np.floor((pz + reach - origin_z) / cell))
    if iy0 < 0:
        iy0 = 0
    if iz0 < own_iz:
        iz0 = own_iz
    if iy1 > ny - 1:
        iy1 = ny - 1
    if iz1 > nz - 1:
        iz1 = nz - 1
    own_key = own_iz * ny + own_iy if own_row >= 0 else -1
    count = 0
    for iz in range(iz0, iz1 + 1):
        dz = _gap(pz, origin_z + iz * cell, cell)
        iy_first = iy0
        if iz == own_iz and iy_first < own_iy:
            iy_first = own_iy
        for iy in range(iy_first, iy1 + 1):
            dy = _gap(py, origin_y + iy * cell, cell)
            d2 = dy * dy + dz * dz
            if d2 > r2 * (1.0 + 4.0 * SLACK) + (cell * SLACK) ** 2:
                continue
            key = iz * ny + iy
            row = own_row if key == own_key else _find_row(key, row_keys, dense_rows)
            if row < 0:
                continue
            rest = r2 - d2
            half = np.sqrt(rest) if rest > 0.0 else 0.0
            # slack covers points whose (y, z) rounds into this row from just outside it
            half = half * (1.0 + SLACK) + (radius + cell) * 1e-7
            start = row_start[row]
            stop = row_start[row + 1]
            if start < first:
                start = first
            if start >= stop:
                continue
            lo = _lower_bound(xs, start, stop, px - half)
            hi = _upper_bound(xs, lo, stop, px + half)
            if hi > lo:
                out_lo[count] = lo
                out_hi[count] = hi
                count += 1
    return count


@njit(cache=True, inline="always")
def ball_ranges(grid, px, py, pz, radius, out_lo, out_hi):
    """Fill ``out_lo/out_hi`` with sorted-position ranges that hold every neighbor of p.

    Returns the number of ranges. Every grid point ``q`` with ``|p - q| <= radius`` lies
    in one of them (any radius: a larger one only visits more rows); a caller still tests
    the exact distance. The buffers need :meth:`cchsal.neighbors.RadiusGrid.max_ranges`
    entries for the grid's own radius.
    """
    return _ranges_in_rows(0, -1, 0, -1, px, py, pz, radius, grid, out_lo, out_hi)


@njit(cache=True, no_cfunc_wrapper=True)
def forward_ranges(grid, position, radius, out_lo, out_hi):
    """Like :func:`ball_ranges` for the grid's own point at sorted ``position``, but only
    the neighbors *after* it in the sorted order (positions > ``position``).

    A self-join visits every unordered pair once this way. Points are sorted by row key,
    so rows with a smaller key than the point's own lie wholly before it and are skipped
    without a lookup (about half of the rows), and the ranges are clipped at
    ``position + 1``. Returns the number of ranges.
    """
    row_start = grid.row_start
    own_row = _upper_bound(row_start, 0, row_start.shape[0], position) - 1
    own_key = grid.row_keys[own_row]
    own_iz = own_key // grid.ny
    return _ranges_in_rows(
        position + 1, own_row, own_iz, own_key - own_iz * grid.ny,
        grid.xs[position], grid.ys[position], grid.zs[position], radius, grid, out_lo, out_hi,
    )


@njit(cache=True, inline="always")
def range_buffers(capacity):
    """The two buffers (``lo``, ``hi``) of :func:`ball_ranges` or :func:`ball_chunks`,
    ``capacity`` entries each (:meth:`cchsal.neighbors.RadiusGrid.max_ranges` or
    :meth:`~cchsal.neighbors.RadiusGrid.max_chunks`)."""
    return np.empty(capacity, dtype=np.int64), np.empty(capacity, dtype=np.int64)


@njit(cache=True, inline="always")
def chunk_buffers(capacity, dtype):
    """The buffers of a chunked walk: ``lo``, ``hi`` of :func:`ball_chunks` (``capacity``
    entries each: :meth:`cchsal.neighbors.RadiusGrid.max_chunks`) and one chunk's worth
    (``CHUNK``) of ``dtype`` for :func:`inside_chunk` or :func:`weights_chunk`."""
    return np.empty(capacity, dtype=np.int64), np.empty(capacity, dtype=np.int64), np.empty(CHUNK, dtype=dtype)


@njit(cache=True, inline="always")
def _split(count, out_lo, out_hi):
    # the ranges out_lo/out_hi[:count] cut in place into chunks of at most CHUNK
    # candidates, in the same order; from the last range back, so that no chunk is
    # written over a range not yet read (chunk w of range t has w >= t)
    total = 0
    for t in range(count):
        total += (out_hi[t] - out_lo[t] + CHUNK - 1) // CHUNK
    w = total
    for t in range(count - 1, -1, -1):
        lo = out_lo[t]
        hi = out_hi[t]
        for c in range((hi - lo - 1) // CHUNK, -1, -1):
            w -= 1
            out_lo[w] = lo + c * CHUNK
            out_hi[w] = min(hi, lo + (c + 1) * CHUNK)
    return total


@njit(cache=True, inline="always")
def ball_chunks(grid, px, py, pz, radius, out_lo, out_hi):
    """:func:`ball_ranges` cut into chunks of at most ``CHUNK`` candidates (the buffers need
    :meth:`cchsal.neighbors.RadiusGrid.max_chunks` entries); returns their number."""
    return _split(ball_ranges(grid, px, py, pz, radius, out_lo, out_hi), out_lo, out_hi)


@njit(cache=True, inline="always")
def forward_chunks(grid, position, radius, out_lo, out_hi):
    """:func:`forward_ranges` cut into chunks of at most ``CHUNK`` candidates."""
    return _split(forward_ranges(grid, position, radius, out_lo, out_hi), out_lo, out_hi)


@njit(cache=True, inline="always")
def point(grid, i):
    """The coordinates of the grid's point at sorted position ``i``."""
    return grid.xs[i], grid.ys[i], grid.zs[i]


@njit(cache=True, inline="always")
def squared_distance(grid, j, px, py, pz):
    """``|q_j - p|^2`` for the grid's point at sorted position ``j``, summed as
    ``(dx^2 + dy^2) + dz^2`` (scipy's cKDTree sums it so too)."""
    return _offset_squared(grid.xs[j], grid.ys[j], grid.zs[j], px, py, pz)


@njit(cache=True, inline="always")
def inside_chunk(grid, start, stop, px, py, pz, r2, inside):
    """The ball test of the chunk ``start:stop`` (at most ``CHUNK`` candidates, from
    :func:`ball_chunks` / :func:`forward_chunks`) into ``inside`` (1 inside, else 0);
    returns the chunk's length ``m``.

    The first of the two steps of a chunk: the tests as one loop that the compiler
    vectorizes, no branch (which mispredicts often with a third of the candidates outside
    the ball); the caller's second step adds each 0/1, or its product with a table entry,
    to its own accumulator. Measured on bunny samples, N = 100k, one thread (the CCH
    histogram): 0.19 s with the test as a branch, 0.14 s branch-free in one loop, 0.12 s
    in two steps.
    """
    x, y, z = grid.xs[start:stop], grid.ys[start:stop], grid.zs[start:stop]
    for q in range(stop - start):
        inside[q] = _offset_squared(x[q], y[q], z[q], px, py, pz) <= r2
    return stop - start


#: exp(y) - 1 = y q(y) on [-1/4, 0] with q the degree-7 polynomial of these coefficients (a
#: near-minimax least-squares fit at 400 Chebyshev nodes, in long double, of the relative
#: error): exp(x) = (1 + y q(y)) ** 8 with y = x / 8 covers [-2, 0], every weight of a ball
#: of 2 sigma (SMOOTH_CUTOFF) within 1.9e-15 of the exact exp, relative (the Taylor
#: polynomial of degree 11 of 97e8fbe: 2.5e-15), and is exactly 1 at x = 0.
_EXP_FIT = (
    0.9999999999999641, 0.499999999995494, 0.16666666647128514, 0.04166666254411418,
    0.008333284978031685, 0.0013885568044851102, 0.00019708139840969685, 2.1896081218521734e-05,
)
#: The coefficients of x**k, k = 1..8, of 1 + y q(y): times 8**-k (exact, powers of two), so
#: that the polynomial is evaluated at x itself without the division.
(_E1, _E2, _E3, _E4, _E5, _E6, _E7, _E8) = (c * 0.125 ** (k + 1) for k, c in enumerate(_EXP_FIT))


@intrinsic
def _fma(typing_context, a, b, c):
    # a * b + c rounded once (LLVM's llvm.fma: one vfmadd per lane): the same IEEE result in
    # a SIMD lane and in the scalar tail of a loop, so a pair's weight does not depend on
    # where a kernel computes it
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, arguments):
        double = ir.DoubleType()
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(double, [double, double, double]), "llvm.fma.f64"
        )
        return builder.call(function, arguments)

    return signature, codegen


@intrinsic
def _float_bits(typing_context, x):
    # the IEEE bits of a float64 as an int64 (a bitcast, one instruction per SIMD lane)
    signature = types.int64(types.float64)

    def codegen(context, builder, sig, arguments):
        return builder.bitcast(arguments[0], ir.IntType(64))

    return signature, codegen


#: 1.5 x 2^52 and 1.5 x 2^63: a float64 of |y| < 2^51 added to the first is rounded to an
#: integer (the spacing there is 1) held in the low bits of the sum; the second rounds to a
#: multiple of 2^11 the same way (the spacing there is 2^11).
_SHIFT_52 = 6755399441055744.0
_SHIFT_63 = 13835058055282163712.0
_SHIFT_52_BITS = 0x4338000000000000


@njit(cache=True, inline="always")
def fixed_point_round(x):
    """``np.int64(np.rint(x))`` for ``|x| < 2^62`` (every fixed-point term of
    :func:`cchsal.smooth.fixed_point_bits`), in float and integer operations that vectorize.

    x86 before AVX-512 has no SIMD conversion from float64 to int64, so a loop that rounds
    each term with ``np.rint`` and converts it runs one lane at a time. Here ``x = hi + lo``
    with ``hi`` the nearest multiple of 2^11 and ``|lo| <= 2^10`` (both exact), and each is
    turned into an integer by adding 1.5 x 2^52 and reading the low bits of the sum: the
    same integer as ``np.rint`` (ties to even, as ``hi`` is even), checked on a million
    values in tests/test_walk_rounding.py. Only for kernels without ``fastmath``: reassociation
    would fold ``(x + c) - c`` into ``x``.
    """
    hi = (x + _SHIFT_63) - _SHIFT_63
    lo = x - hi
    high = _float_bits(hi * 0.00048828125 + _SHIFT_52) - _SHIFT_52_BITS  # hi / 2^11, exact
    return (high << 11) + (_float_bits(lo + _SHIFT_52) - _SHIFT_52_BITS)


@njit(cache=True, inline="always")
def _exp_small(x):
    # exp(x) for x in [-2, 0] without a call into libm, so that the loops below vectorize:
    # Horner in fused multiply-adds, 8 of them, then three squarings (the Taylor polynomial
    # of degree 11 in separate products and sums of 97e8fbe took 25 operations; the
    # smoothing walk is 0.71x at 300k points, one thread). Finite for any x <= 0 (+inf far
    # below -2, where the caller's ball test gives the weight 0 anyway)
    p = _E8
    p = _fma(p, x, _E7)
    p = _fma(p, x, _E6)
    p = _fma(p, x, _E5)
    p = _fma(p, x, _E4)
    p = _fma(p, x, _E3)
    p = _fma(p, x, _E2)
    p = _fma(p, x, _E1)
    p = _fma(p, x, 1.0)
    p = p * p
    p = p * p
    return p * p


@njit(cache=True, inline="always")
def gaussian_weight(d2, neg_inv2, r2, polynomial):
    """``exp(d2 * neg_inv2)`` inside the ball ``d2 <= r2``, else 0 (the weight of :mod:`cchsal.smooth`)."""
    # ``polynomial`` (cutoff <= 2 and a finite -1 / (2 sigma^2)): every exponent inside the
    # ball is in [-2, 0], where _exp_small is exact to rounding; outside it the weight is 0
    # whatever the polynomial gives there (branch-free, so the loops vectorize). Else
    # numpy's exp, with d2 = 0 giving weight 1 even when sigma^2 underflows (neg_inv2 = -inf)
    if polynomial:
        w = _exp_small(d2 * neg_inv2)
    else:
        w = np.exp(d2 * neg_inv2 if d2 > 0.0 else 0.0)
    return w if d2 <= r2 else 0.0


@njit(cache=True, inline="always")
def weights_chunk(grid, start, stop, px, py, pz, r2, neg_inv2, polynomial, weights):
    """The weighted twin of :func:`inside_chunk`: ``weights[q]`` = the Gaussian weight
    :func:`gaussian_weight` of candidate ``start + q`` (0 outside the ball of ``r2``)."""
    x, y, z = grid.xs[start:stop], grid.ys[start:stop], grid.zs[start:stop]
    for q in range(stop - start):
        weights[q] = gaussian_weight(_offset_squared(x[q], y[q], z[q], px, py, pz), neg_inv2, r2, polynomial)
    return stop - start


@njit(cache=True, inline="always")
def _offset_squared(x, y, z, px, py, pz):
    dx = x - px
    dy = y - py
    dz = z - pz
    return dx * dx + dy * dy + dz * dz
