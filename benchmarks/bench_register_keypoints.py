"""Global registration from arbitrary poses: FPFH + RANSAC at which points, then ICP.

For each model (the shipped cow, bunny and horse) and each of ``--poses`` trials: two
independent area-uniform samplings of its surface (``--points`` each), the second with
Gaussian noise of ``--noise`` × the bbox diagonal and moved by a uniformly random rotation
(any angle) and a translation of about one diagonal. The first is registered onto the
second by :func:`cchsal.keypoint_detection.coarse_register` (normals over 6 spacings, FPFH over 25,
RANSAC inliers within 6, seeded) at the points each sampler picks on each cloud, then by
:func:`cchsal.register.register` (point-to-point ICP, small_gicp) from that estimate, with
every point. A trial succeeds when the final rotation error is below 5°.

Samplers, all on the same clouds and poses:

- ``cchsal:<method>``: :func:`cchsal.keypoints`, ``--count`` per cloud;
- ``iss``: Open3D ISS, salient radius 6 spacings, its non-maximum radius bisected once per
  model to give ``--count`` keypoints and reused for every pose (ISS does not depend on the pose);
- ``uniform``: ``--count`` points drawn uniformly;
- ``all``: every point.

Times are medians per trial, detection (both clouds) and registration (FPFH, RANSAC, ICP)
apart; ``identity`` is ICP alone from the identity, the baseline every sampler must beat.

    .venv/bin/python benchmarks/bench_register_keypoints.py [--models cow bunny horse] [--poses 10]
        [--points 10000] [--count 500] [--noise 0.002] [--methods cch]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_keypoints import ISS_SALIENT_SPACINGS, SHIPPED, cloud_pair, load_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SUCCESS_DEG = 5.0


def iss_radius(points, spacing, count):
    """Non-maximum radius that gives ``count`` ISS keypoints (log bisection)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    low, high = 0.5 * spacing, 60.0 * spacing
    best, best_gap = high, np.inf
    for _ in range(16):
        middle = float(np.sqrt(low * high))
        found = len(
            o3d.geometry.keypoint.compute_iss_keypoints(
                cloud, salient_radius=ISS_SALIENT_SPACINGS * spacing, non_max_radius=middle
            ).points
        )
        if abs(found - count) < best_gap:
            best, best_gap = middle, abs(found - count)
        if found == count:
            break
        if found > count:
            low = middle
        else:
            high = middle
    return best


def iss_indices(points, spacing, radius):
    import open3d as o3d
    from scipy.spatial import cKDTree

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    found = np.asarray(
        o3d.geometry.keypoint.compute_iss_keypoints(
            cloud, salient_radius=ISS_SALIENT_SPACINGS * spacing, non_max_radius=radius
        ).points
    )
    return cKDTree(points).query(found)[1].astype(np.int64)


def rotation_error_deg(estimate, rotation):
    cosine = (np.trace(estimate[:3, :3].T @ rotation) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", nargs="+", default=list(SHIPPED))
    parser.add_argument("--poses", type=int, default=10)
    parser.add_argument("--points", type=int, default=10000)
    parser.add_argument("--count", type=int, default=500)
    parser.add_argument("--noise", type=float, default=0.002)
    parser.add_argument("--methods", nargs="+", default=["cch"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    from cchsal.keypoint_detection import coarse_register, keypoints, point_spacing
    from cchsal.registration import register

    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    print(
        f"# bench_register_keypoints: commit {commit.stdout.strip() or '?'}, {args.points} points per cloud, "
        f"{args.count} per sampler, noise {100 * args.noise:g} % of the diagonal, {args.poses} poses per model, "
        f"load average at start {' '.join(f'{v:.2f}' for v in os.getloadavg())}"
    )
    samplers = [f"cchsal:{m}" for m in args.methods] + ["iss", "uniform", "all", "identity"]
    results = {name: [] for name in samplers}
    for model in args.models:
        points, faces = load_model(model)
        rng = np.random.default_rng([args.seed, len(model)])
        radius_iss = None
        for pose in range(args.poses):
            first, second, rotation, _ = cloud_pair(points, faces, args.points, args.noise, rng)
            spacing_first, spacing_second = point_spacing(first), point_spacing(second)
            if radius_iss is None:
                radius_iss = iss_radius(first, spacing_first, args.count)
            for name in samplers:
                t0 = time.perf_counter()
                if name.startswith("cchsal:"):
                    method = name.split(":", 1)[1]
                    picked = (keypoints(first, count=args.count, method=method),
                              keypoints(second, count=args.count, method=method))  # fmt: skip
                elif name == "iss":
                    picked = (iss_indices(first, spacing_first, radius_iss),
                              iss_indices(second, spacing_second, radius_iss))  # fmt: skip
                elif name == "uniform":
                    picked = (rng.choice(len(first), args.count, replace=False),
                              rng.choice(len(second), args.count, replace=False))  # fmt: skip
                else:
                    picked = (np.arange(len(first)), np.arange(len(second)))
                t1 = time.perf_counter()
                if name == "identity":
                    init = np.eye(4)
                else:
                    init = coarse_register(
                        first, second, source_indices=picked[0], target_indices=picked[1], rng=pose
                    ).transform
                transform, _ = register(first, second, init=init)
                t2 = time.perf_counter()
                error = rotation_error_deg(transform, rotation)
                results[name].append((model, error, t1 - t0 if name != "identity" else 0.0, t2 - t1))
                print(f"# {model} pose {pose} {name}: {error:.2f} deg, detect {t1 - t0:.2f} s, register {t2 - t1:.2f} s",
                      flush=True)  # fmt: skip
    print()
    header = " | ".join(f"{m} success" for m in args.models)
    print(f"| sampler | {header} | all success | median error ° | detect s | register s |")
    print("|---|" + "---:|" * (len(args.models) + 4))
    for name in samplers:
        rows = results[name]
        per_model = []
        for model in args.models:
            errors = [e for m, e, _, _ in rows if m == model]
            per_model.append(f"{sum(e < SUCCESS_DEG for e in errors)}/{len(errors)}")
        errors = np.array([e for _, e, _, _ in rows])
        print(
            f"| {name} | {' | '.join(per_model)} | {np.mean(errors < SUCCESS_DEG):.0%} | {np.median(errors):.2f} | "
            f"{np.median([d for _, _, d, _ in rows]):.2f} | {np.median([r for _, _, _, r in rows]):.2f} |"
        )
    print(f"# load average at end {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
