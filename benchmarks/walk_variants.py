"""The score and smoothing walks of the regional CCH taken apart, and variants of their inner
loops, in one run, one thread, CPU seconds (medians), beside the histogram walk.

"before" rows are the loops of commit 97e8fbe; rows marked "(kept)" are what
cchsal.regional and cchsal.smooth run now.

Bunny-surface samples (as bench_cch.py), r = 4 % of the bounding-box diagonal, the spread
of the default (sigma = r / 2, ball 2 sigma = r): every row is the forward self-join walk
of ``cchsal.neighbors.forward_candidate_ranges`` over the same grid, each unordered pair
once. Variants that produce sums check them equal to the loop of 97e8fbe ("before").

    .venv/bin/python benchmarks/walk_variants.py [--n 300000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import time

import numba
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from bench_cch import make_cloud
from cchsal.cch import bins_for, default_radius, quantize, self_histogram
from cchsal.neighbors import build_grid, forward_candidate_ranges
from cchsal.regional import pair_information
from cchsal.smooth import fixed_point_bits

CHUNK = 512
#: 1 / k!, k = 0..11: the Taylor coefficients of cchsal.smooth's exp
_EXP_TAYLOR = tuple(1.0 / math.factorial(k) for k in range(12))
(T0, T1, T2, T3, T4, T5, T6, T7, T8, T9, T10, T11) = _EXP_TAYLOR


S = tuple(c * 0.125 ** k for k, c in enumerate(_EXP_TAYLOR))
(S0, S1, S2, S3, S4, S5, S6, S7, S8, S9, S10, S11) = S


@intrinsic
def fma(typingctx, a, b, c):
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        double = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(double, [double] * 3), "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@njit(cache=True, inline="always")
def exp_small(x):
    y = x * 0.125
    p = T11
    p = p * y + T10
    p = p * y + T9
    p = p * y + T8
    p = p * y + T7
    p = p * y + T6
    p = p * y + T5
    p = p * y + T4
    p = p * y + T3
    p = p * y + T2
    p = p * y + T1
    p = p * y + T0
    p = p * p
    p = p * p
    return p * p


@njit(cache=True, inline="always")
def exp_small_fma(x):
    # the 1/8 folded into the coefficients (exact)
    p = S11
    p = fma(p, x, S10)
    p = fma(p, x, S9)
    p = fma(p, x, S8)
    p = fma(p, x, S7)
    p = fma(p, x, S6)
    p = fma(p, x, S5)
    p = fma(p, x, S4)
    p = fma(p, x, S3)
    p = fma(p, x, S2)
    p = fma(p, x, S1)
    p = fma(p, x, S0)
    p = p * p
    p = p * p
    return p * p


@njit(cache=True, inline="always")
def exp_small_estrin(x):
    y = x * 0.125
    y2 = y * y
    y4 = y2 * y2
    y8 = y4 * y4
    a0 = fma(T1, y, T0)
    a1 = fma(T3, y, T2)
    a2 = fma(T5, y, T4)
    a3 = fma(T7, y, T6)
    a4 = fma(T9, y, T8)
    a5 = fma(T11, y, T10)
    b0 = fma(a1, y2, a0)
    b1 = fma(a3, y2, a2)
    b2 = fma(a5, y2, a4)
    p = fma(b2, y8, fma(b1, y4, b0))
    p = p * p
    p = p * p
    return p * p


#: near-minimax exp(y) - 1 = y q(y) on [-1/4, 0], q of degree 7 (cchsal.smooth's _EXP_FIT),
#: times 8**-k for the powers of x = 8 y
M = tuple(c * 0.125 ** (k + 1) for k, c in enumerate((
    0.9999999999999641, 0.499999999995494, 0.16666666647128514, 0.04166666254411418,
    0.008333284978031685, 0.0013885568044851102, 0.00019708139840969685, 2.1896081218521734e-05)))
(M1, M2, M3, M4, M5, M6, M7, M8) = M


@njit(cache=True, inline="always")
def exp_small_fma8(x):
    p = M8
    p = fma(p, x, M7)
    p = fma(p, x, M6)
    p = fma(p, x, M5)
    p = fma(p, x, M4)
    p = fma(p, x, M3)
    p = fma(p, x, M2)
    p = fma(p, x, M1)
    p = fma(p, x, 1.0)
    p = p * p
    p = p * p
    return p * p


@njit(cache=True, inline="always")
def exp_lean(x):
    p = S11
    p = p * x + S10
    p = p * x + S9
    p = p * x + S8
    p = p * x + S7
    p = p * x + S6
    p = p * x + S5
    p = p * x + S4
    p = p * x + S3
    p = p * x + S2
    p = p * x + S1
    p = p * x + S0
    p = p * p
    p = p * p
    return p * p


@njit(cache=True, inline="always")
def weight(d2, neg_inv2, r2):
    x = d2 * neg_inv2 if d2 > 0.0 else 0.0
    w = exp_small(max(x, -2.0))
    return w if d2 <= r2 else 0.0


SMOOTH = {
    "smooth: before": "weights of a chunk into a buffer (Horner, degree 11, 3 squarings), then 3 rint + sums",
    "smooth: walk + tests": "the distance tests and a sum of the 0/1s (what the histogram walk does before its scatter)",
    "smooth: weights only": "the weights of every chunk and their float sum, no rounding, no side arrays",
    "smooth: fma": "the Taylor polynomial's Horner steps as fused multiply-adds, the 1/8 folded into the coefficients (changes the weights in the last bits)",
    "smooth: d2 buffer": "|d|^2 into a buffer first, then the weights from it",
    "smooth: fma estrin": "the polynomial by Estrin's scheme in fused multiply-adds (changes the weights in the last bits)",
    "smooth: compacted": "|d|^2 of the candidates inside compacted (branch-free), weights for those only, put back",
    "smooth: fma, degree 8 (kept)": "exp(x/8) - 1 = x q(x) with q a near-minimax polynomial of degree 7, Horner in fused multiply-adds",
    "smooth: lean": "the same operations without the clamps (x < -2 outside the ball overflows to inf, then 0) and the 1/8 folded into the coefficients (exact)",
}


@njit(cache=True)
def smooth_pass(variant, side_num, side_den, scaled, weight_scale, radius, neg_inv2, xs, ys, zs, row_keys,
                row_start, dense_rows, origin_y, origin_z, cell, ny, nz, max_ranges, num_out, den_out):
    n = xs.shape[0]
    r2 = radius * radius
    lo_buf = np.empty(max_ranges, dtype=np.int64)
    hi_buf = np.empty(max_ranges, dtype=np.int64)
    weights = np.empty(CHUNK, dtype=np.float64)
    buf = np.empty(CHUNK, dtype=np.float64)
    inside = np.empty(CHUNK, dtype=np.int64)
    fsum = 0.0
    for i in range(n):
        px = xs[i]
        py = ys[i]
        pz = zs[i]
        own_scaled = scaled[i]
        n_ranges = forward_candidate_ranges(i, px, py, pz, radius, xs, ys, zs, row_keys, row_start, dense_rows,
                                            origin_y, origin_z, cell, ny, nz, lo_buf, hi_buf)
        num = 0
        den = 0
        for t in range(n_ranges):
            start = lo_buf[t]
            stop = hi_buf[t]
            while start < stop:
                m = min(stop - start, CHUNK)
                x = xs[start:start + m]
                y = ys[start:start + m]
                z = zs[start:start + m]
                if variant == 1:
                    for q in range(m):
                        dx = x[q] - px
                        dy = y[q] - py
                        dz = z[q] - pz
                        inside[q] = dx * dx + dy * dy + dz * dz <= r2
                    s = 0
                    for q in range(m):
                        s += inside[q]
                    den += s
                    start += m
                    continue
                if variant == 3:
                    for q in range(m):
                        dx = x[q] - px
                        dy = y[q] - py
                        dz = z[q] - pz
                        d2 = dx * dx + dy * dy + dz * dz
                        w = exp_small_fma(d2 * neg_inv2)
                        weights[q] = w if d2 <= r2 else 0.0
                elif variant == 5:
                    for q in range(m):
                        dx = x[q] - px
                        dy = y[q] - py
                        dz = z[q] - pz
                        d2 = dx * dx + dy * dy + dz * dz
                        xx = d2 * neg_inv2 if d2 > 0.0 else 0.0
                        w = exp_small_estrin(max(xx, -2.0))
                        weights[q] = w if d2 <= r2 else 0.0
                elif variant == 7:
                    for q in range(m):
                        dx = x[q] - px
                        dy = y[q] - py
                        dz = z[q] - pz
                        d2 = dx * dx + dy * dy + dz * dz
                        w = exp_small_fma8(d2 * neg_inv2)
                        weights[q] = w if d2 <= r2 else 0.0
                elif variant == 8:
                    for q in range(m):
                        dx = x[q] - px
                        dy = y[q] - py
                        dz = z[q] - pz
                        d2 = dx * dx + dy * dy + dz * dz
                        w = exp_lean(d2 * neg_inv2)
                        weights[q] = w if d2 <= r2 else 0.0
                elif variant == 6:
                    c = 0
                    for q in range(m):
                        dx = x[q] - px
                        dy = y[q] - py
                        dz = z[q] - pz
                        d2 = dx * dx + dy * dy + dz * dz
                        buf[c] = d2
                        inside[c] = q
                        c += d2 <= r2
                    for q in range(c):
                        buf[q] = weight(buf[q], neg_inv2, r2)
                    for q in range(m):
                        weights[q] = 0.0
                    for q in range(c):
                        weights[inside[q]] = buf[q]
                elif variant == 4:
                    for q in range(m):
                        dx = x[q] - px
                        dy = y[q] - py
                        dz = z[q] - pz
                        buf[q] = dx * dx + dy * dy + dz * dz
                    for q in range(m):
                        weights[q] = weight(buf[q], neg_inv2, r2)
                else:
                    for q in range(m):
                        dx = x[q] - px
                        dy = y[q] - py
                        dz = z[q] - pz
                        weights[q] = weight(dx * dx + dy * dy + dz * dz, neg_inv2, r2)
                if variant == 2:
                    for q in range(m):
                        fsum += weights[q]
                    start += m
                    continue
                v = scaled[start:start + m]
                sn = side_num[start:start + m]
                sd = side_den[start:start + m]
                for q in range(m):
                    w = weights[q]
                    d = np.int64(np.rint(w * weight_scale))
                    num += np.int64(np.rint(w * v[q]))
                    den += d
                    sn[q] += np.int64(np.rint(w * own_scaled))
                    sd[q] += d
                start += m
        num_out[i] = num
        den_out[i] = den
    return fsum


SCORE = {
    "score: before": "0/1 tests of a chunk into a buffer, then one loop: gather, center sums, two side arrays",
    "score: split count": "the 0/1s summed into the center count and the side counts in a loop of their own",
    "score: unsigned": "the gather indexed by an unsigned bin (no negative-index wraparound)",
    "score: split + unsigned (kept)": "both",
}


@njit(cache=True)
def score_pass(variant, side_sum, side_count, table, radius, xs, ys, zs, row_keys, row_start, dense_rows,
               origin_y, origin_z, cell, ny, nz, max_ranges, sorted_bins, sums, counts):
    n = xs.shape[0]
    r2 = radius * radius
    lo_buf = np.empty(max_ranges, dtype=np.int64)
    hi_buf = np.empty(max_ranges, dtype=np.int64)
    inside = np.empty(CHUNK, dtype=np.int64)
    for i in range(n):
        px = xs[i]
        py = ys[i]
        pz = zs[i]
        own = sorted_bins[i]
        row = table[own]
        n_ranges = forward_candidate_ranges(i, px, py, pz, radius, xs, ys, zs, row_keys, row_start, dense_rows,
                                            origin_y, origin_z, cell, ny, nz, lo_buf, hi_buf)
        total = 0
        count = 0
        for t in range(n_ranges):
            start = lo_buf[t]
            stop = hi_buf[t]
            while start < stop:
                m = min(stop - start, CHUNK)
                x = xs[start:start + m]
                y = ys[start:start + m]
                z = zs[start:start + m]
                for q in range(m):
                    dx = x[q] - px
                    dy = y[q] - py
                    dz = z[q] - pz
                    inside[q] = dx * dx + dy * dy + dz * dz <= r2
                b = sorted_bins[start:start + m]
                ss = side_sum[start:start + m]
                sc = side_count[start:start + m]
                if variant == 3:
                    for q in range(m):
                        e = inside[q]
                        count += e
                        sc[q] += e
                    for q in range(m):
                        v = row[np.uint32(b[q])] * inside[q]
                        total += v
                        ss[q] += v
                elif variant == 1:
                    for q in range(m):
                        e = inside[q]
                        count += e
                        sc[q] += e
                    for q in range(m):
                        v = row[b[q]] * inside[q]
                        total += v
                        ss[q] += v
                elif variant == 2:
                    for q in range(m):
                        e = inside[q]
                        v = row[np.uint32(b[q])] * e
                        total += v
                        count += e
                        ss[q] += v
                        sc[q] += e
                else:
                    for q in range(m):
                        e = inside[q]
                        v = row[b[q]] * e
                        total += v
                        count += e
                        ss[q] += v
                        sc[q] += e
                start += m
        sums[i] = total + row[own]
        counts[i] = count + 1
    return 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=300_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rows", type=int, default=0, help="rows per radius of the grid (default: the library's)")
    args = parser.parse_args()
    if args.rows:
        import cchsal.neighbors
        cchsal.neighbors.ROWS_PER_RADIUS = args.rows
    numba.set_num_threads(1)
    points, curvature = make_cloud(args.n)
    n = args.n
    radius = default_radius(points)
    bins = bins_for(n)
    grid = build_grid(points, radius)
    print(f"rows of {radius / grid.cell:.2f} per radius")
    point_bins = quantize(curvature, bins)
    sorted_bins = np.ascontiguousarray(point_bins[grid.order], dtype=np.int32)
    table = pair_information(self_histogram(grid, point_bins, bins))
    bits = fixed_point_bits(float(table.max()), n)
    fixed = np.rint(np.ldexp(table, bits)).astype(np.int64)
    sigma = 0.5 * radius
    neg_inv2 = -0.5 / (sigma * sigma)
    values = np.random.default_rng(1).random(n) * 10
    scaled = np.ldexp(values[grid.order], fixed_point_bits(10.0, n))
    weight_scale = float(2 ** fixed_point_bits(1.0, n))
    geometry = (grid.xs, grid.ys, grid.zs, grid.row_keys, grid.row_start, grid.dense_rows, grid.origin_y,
                grid.origin_z, grid.cell, grid.ny, grid.nz, grid.max_ranges())
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    load = " / ".join(f"{v:.2f}" for v in os.getloadavg())

    def run_smooth(variant):
        side_num, side_den = np.zeros(n, np.int64), np.zeros(n, np.int64)
        num, den = np.zeros(n, np.int64), np.zeros(n, np.int64)
        t0 = time.process_time()
        smooth_pass(variant, side_num, side_den, scaled, weight_scale, radius, neg_inv2, *geometry, num, den)
        return time.process_time() - t0, (num + side_num, den + side_den)

    def run_score(variant):
        side_sum, side_count = np.zeros(n, np.int64), np.zeros(n, np.int64)
        sums, counts = np.zeros(n, np.int64), np.zeros(n, np.int64)
        t0 = time.process_time()
        score_pass(variant, side_sum, side_count, fixed, radius, *geometry, sorted_bins, sums, counts)
        return time.process_time() - t0, (sums + side_sum, counts + side_count)

    def run_histogram(_):
        t0 = time.process_time()
        self_histogram(grid, point_bins, bins)
        return time.process_time() - t0, None

    def run_walk(_):
        side_num, side_den = np.zeros(n, np.int64), np.zeros(n, np.int64)
        num, den = np.zeros(n, np.int64), np.zeros(n, np.int64)
        t0 = time.process_time()
        smooth_pass(1, side_num, side_den, scaled, weight_scale, radius, neg_inv2, *geometry, num, den)
        return time.process_time() - t0, None

    rows = [("histogram: self_histogram", "the histogram walk of cchsal.cch (reference)", run_histogram, 0)]
    rows += [("walk + tests", "forward walk and the 0/1 tests, no sums", run_walk, 0)]
    rows += [(name, text, run_smooth, v) for v, (name, text) in enumerate(SMOOTH.items()) if v != 1]
    rows += [(name, text, run_score, v) for v, (name, text) in enumerate(SCORE.items())]
    references = {run_smooth: run_smooth(0)[1], run_score: run_score(0)[1]}
    checks = {}
    for name, _, run, variant in rows:
        out = run(variant)[1]
        if out is None or (run is run_smooth and variant == 2):
            checks[name] = "-"
        else:
            same = all(np.array_equal(a, b) for a, b in zip(out, references[run]))
            checks[name] = "yes" if same else "NO"
    times = {name: [] for name, *_ in rows}
    for _ in range(args.repeats):
        for name, _, run, variant in rows:
            times[name].append(run(variant)[0])
    print(f"commit {commit}, N = {n:,}, one thread, median of {args.repeats}, load at start {load}\n")
    print("| variant | CPU s | vs histogram walk | same sums | what |")
    print("|---|---|---|---|---|")
    base = float(np.median(times[rows[0][0]]))
    for name, text, *_ in rows:
        median = float(np.median(times[name]))
        print(f"| {name} | {median:.3f} | {median / base:.2f} | {checks[name]} | {text} |")
    print(f"\nload at end {' / '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
