"""Keypoint repeatability, Tombari et al. 2013's protocol: cchsal's detector, Open3D ISS, random.

For each model (the shipped cow, bunny and horse, and synthetic shapes): two independent
area-uniform samplings of its surface (``--points``, 30k), the second moved by a random
rigid motion and perturbed by isotropic Gaussian noise of ``--noise`` × the bounding-box
diagonal. Each detector picks ``--count`` keypoints (300) on each cloud, from the points
alone (no faces). The second cloud's keypoints are moved back with the true motion; the
relative repeatability at ε is the fraction of the first cloud's keypoints with a
keypoint of the second within ε, for ε = 2 and 4 point spacings (``point_spacing``, the
median nearest-neighbor distance of the first cloud).

Detectors, all in one run on the same clouds:

- ``cchsal:<method>``: :func:`cchsal.keypoints` on each saliency method of the
  package that runs on point clouds, at each ``--nms`` radius (in spacings);
- ``iss``: Open3D's ISS (salient radius 6 spacings, Tombari's setting), its
  non-maximum radius bisected until it returns the same count;
- ``random``: ``count`` points drawn uniformly (seeded).

``spread`` is the median distance from a keypoint to its nearest other keypoint, in
spacings: how far apart the keypoints are (random ≈ 9, ISS ≈ 13 at 300 per 30k).

    .venv/bin/python benchmarks/bench_keypoints.py [--models cow bunny horse bumpy neck]
        [--noise 0 0.002 0.005 0.01] [--nms 3 6] [--points 30000] [--count 300] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ("cow", "bunny", "horse")
SYNTHETIC = ("bumpy", "neck")
#: ISS salient radius in point spacings (Tombari et al. 2013)
ISS_SALIENT_SPACINGS = 6.0


def load_model(name: str):
    import cchsal
    from cchsal import data, synthetic

    if name in SHIPPED:
        surface = cchsal.read(data.path(name))
        return surface.points, surface.faces
    if name == "bumpy":
        points, faces, _ = synthetic.bumpy_sphere(n_bumps=8, subdivisions=6, rng=1)
        return points, faces
    if name == "neck":
        points, faces, _ = synthetic.neck_sphere(subdivisions=6)
        return points, faces
    raise SystemExit(f"unknown model {name!r}")


def random_motion(rng, diagonal):
    from scipy.spatial.transform import Rotation

    rotation = Rotation.random(random_state=rng).as_matrix()
    translation = rng.normal(size=3) * diagonal
    return rotation, translation


def cloud_pair(points, faces, n, noise, rng):
    from cchsal.synthetic import sample_surface

    first = sample_surface(points, faces, n, rng)
    second = sample_surface(points, faces, n, rng)
    diagonal = float(np.linalg.norm(points.max(0) - points.min(0)))
    if noise > 0:
        second = second + rng.normal(0.0, noise * diagonal, second.shape)
    rotation, translation = random_motion(rng, diagonal)
    return first, second @ rotation.T + translation, rotation, translation


def saliency_methods():
    """Names of the package's saliency methods that run without faces."""
    from cchsal.methods import METHODS

    return [name for name, row in METHODS.items() if not row.needs_faces]


def iss_keypoints(points, spacing, count):
    """Open3D ISS with the non-maximum radius bisected (log scale) to give ``count`` points."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    tree = None
    low, high = 0.5 * spacing, 60.0 * spacing
    best = None
    for _ in range(16):
        middle = float(np.sqrt(low * high))
        found = np.asarray(
            o3d.geometry.keypoint.compute_iss_keypoints(
                cloud, salient_radius=ISS_SALIENT_SPACINGS * spacing, non_max_radius=middle
            ).points
        )
        if best is None or abs(len(found) - count) < abs(len(best) - count):
            best = found
        if len(found) == count:
            break
        if len(found) > count:
            low = middle
        else:
            high = middle
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    return tree.query(best)[1]  # ISS returns coordinates of input points: back to indices


def repeatability(first, kp_first, second_back, kp_second, epsilon):
    from scipy.spatial import cKDTree

    distance, _ = cKDTree(second_back[kp_second]).query(first[kp_first])
    return float(np.mean(distance <= epsilon))


def spread(points, indices, spacing):
    from scipy.spatial import cKDTree

    if len(indices) < 2:
        return float("nan")
    distance, _ = cKDTree(points[indices]).query(points[indices], k=2)
    return float(np.median(distance[:, 1]) / spacing)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", nargs="+", default=[*SHIPPED, *SYNTHETIC])
    parser.add_argument("--noise", nargs="+", type=float, default=[0.0, 0.002, 0.005, 0.01])
    parser.add_argument("--nms", nargs="+", type=float, default=[3.0, 6.0], help="NMS radii in spacings")
    parser.add_argument("--methods", nargs="+", default=None, help="saliency methods (default: all for clouds)")
    parser.add_argument("--no-iss", action="store_true", help="leave Open3D's ISS out (minutes per cloud on a busy machine)")
    parser.add_argument("--points", type=int, default=30000)
    parser.add_argument("--count", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    import numba

    from cchsal.keypoint_detection import keypoints, point_spacing
    from cchsal.pipeline import saliency

    methods = args.methods or saliency_methods()
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    print(
        f"# bench_keypoints: commit {commit.stdout.strip() or '?'}, numba threads {numba.get_num_threads()}, "
        f"load average at start {' '.join(f'{v:.2f}' for v in os.getloadavg())}"
    )
    print(f"# {args.points} points per sampling, {args.count} keypoints, seed {args.seed}, methods {methods}")
    print("| model | noise % | detector | rep@2 | rep@4 | count | spread | seconds |")
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    rows = []
    for model in args.models:
        points, faces = load_model(model)
        for noise in args.noise:
            rng = np.random.default_rng([args.seed, zlib.crc32(model.encode()) % 1000, int(noise * 1e6)])
            first, second, rotation, translation = cloud_pair(points, faces, args.points, noise, rng)
            second_back = (second - translation) @ rotation
            spacing = point_spacing(first)
            spacing_second = point_spacing(second)

            def report(name, kp_first, kp_second, seconds):
                row = {
                    "model": model, "noise": noise, "detector": name,
                    "rep2": repeatability(first, kp_first, second_back, kp_second, 2 * spacing),
                    "rep4": repeatability(first, kp_first, second_back, kp_second, 4 * spacing),
                    "count": f"{len(kp_first)}/{len(kp_second)}",
                    "spread": spread(first, kp_first, spacing), "seconds": seconds,
                }
                rows.append(row)
                print(
                    f"| {model} | {100 * noise:.1f} | {name} | {row['rep2']:.3f} | {row['rep4']:.3f} | "
                    f"{row['count']} | {row['spread']:.1f} | {seconds:.2f} |",
                    flush=True,
                )

            for method in methods:
                t0 = time.perf_counter()
                field_first = saliency(first, method=method)
                field_second = saliency(second, method=method)
                t_field = time.perf_counter() - t0
                for nms in args.nms:
                    t0 = time.perf_counter()
                    kp_first = keypoints(first, saliency=field_first, count=args.count, radius=nms * spacing)
                    kp_second = keypoints(second, saliency=field_second, count=args.count, radius=nms * spacing_second)
                    report(f"cchsal:{method} nms {nms:g}", kp_first, kp_second, t_field + time.perf_counter() - t0)
            if not args.no_iss:
                t0 = time.perf_counter()
                kp_first = iss_keypoints(first, spacing, args.count)
                kp_second = iss_keypoints(second, spacing_second, args.count)
                report("iss", kp_first, kp_second, time.perf_counter() - t0)
            draw = np.random.default_rng(args.seed)
            report(
                "random",
                draw.choice(len(first), args.count, replace=False),
                draw.choice(len(second), args.count, replace=False),
                0.0,
            )
    print()
    print("## at 0.2 % noise: rep@4 of each detector / ISS's and / random's")
    print("| model | detector | rep@4 | × ISS | × random |")
    print("|---|---|---:|---:|---:|")
    for model in args.models:
        chosen = [r for r in rows if r["model"] == model and abs(r["noise"] - 0.002) < 1e-12]
        base = {r["detector"]: r["rep4"] for r in chosen}
        for r in chosen:
            if r["detector"] in ("iss", "random"):
                continue
            iss, rnd = base.get("iss", np.nan), base.get("random", np.nan)
            print(
                f"| {model} | {r['detector']} | {r['rep4']:.3f} | {r['rep4'] / iss if iss else np.inf:.2f} | "
                f"{r['rep4'] / rnd if rnd else np.inf:.2f} |"
            )
    print(f"# load average at end {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
