"""Which curvature estimator makes a meaningful CCH? The measurements behind method="auto".

Run from the repository root:

    .venv/bin/python benchmarks/curvature_study.py            # everything, about 10 minutes
    .venv/bin/python benchmarks/curvature_study.py --part models
    .venv/bin/python benchmarks/curvature_study.py --part timing --render bunny.png

Prints Markdown tables (the ones in benchmarks/log/curvature.md):

A. models: on cow, bunny, horse and for each estimator, the curvature distribution
   (min, 1st/50th/99th percentile, max), the share of points in the fullest of
   k = bins_for(N) bins and the share of points with CCH saliency 0, for the paper's
   "uniform" quantization over [min, max] and the "clipped" one over [p1, p99].
B. noise: bumpy sphere (mesh and bare point cloud) with Gaussian noise of 0 / 0.1 / 0.2 /
   0.5 % of the bbox diagonal; precision of the 10 % most salient points on the bumps
   (mean over seeds) against the bumps' share of points (chance).
C. density: the point cloud at several sizes, at 0.2 % noise, to see whether the best
   neighborhood grows with N.
D. accuracy: median and 95th-percentile error of K and H against the analytic torus, with
   and without noise, for every estimator.
E. timing of the default on the bunny and on 1M points.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from cchsal import synthetic  # noqa: E402
import cchsal.data  # noqa: E402
from cchsal.cch import bins_for, cch_paper_saliency, quantize  # noqa: E402
from cchsal.curvature import auto_neighbors, gaussian_curvature, mean_curvature  # noqa: E402

MODELS = ("cow.obj", "stanford-bunny.obj", "horse.ply")
NEIGHBORS = (10, 20, 40, 80, 160)
NOISE = (0.0, 0.001, 0.002, 0.005)
SEEDS = (0, 1, 2, 3, 4)
QUANTIZATIONS = ("uniform", "clipped")


def load(name):
    """io.read when it exists (the file's vertex list, unreferenced vertices kept)."""
    try:
        from cchsal.io import read
    except ImportError:  # cchsal.io not there yet: trimesh drops unreferenced vertices (STACK.md)
        import trimesh

        mesh = trimesh.load(cchsal.data.path(name), process=False)
        return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    surface = read(cchsal.data.path(name))
    return surface.points, surface.faces


def estimators(mesh: bool):
    """(label, function of (points, faces) -> K) for every candidate."""
    out = []
    if mesh:
        out.append(("angle_defect", lambda p, f: gaussian_curvature(p, f, method="angle_defect")))
    for k in NEIGHBORS:
        out.append((f"quadric k={k}", lambda p, f, k=k: gaussian_curvature(p, f, method="quadric", neighbors=k)))
    out.append(("**auto**", lambda p, f: gaussian_curvature(p, f)))
    return out


def fullest_share(curvature, bins, quantization):
    counts = np.bincount(quantize(curvature, bins, quantization=quantization), minlength=bins)
    return counts.max() / len(curvature), int(np.count_nonzero(counts))


def part_models():
    print("## A. Real models: curvature distribution and CCH bin occupancy\n")
    print(
        "| model | N | k bins | estimator | time s | min | p1 | p50 | p99 | max "
        "| fullest bin uniform | fullest bin clipped | bins used uniform / clipped "
        "| S = 0 uniform | S = 0 clipped |"
    )
    print("|---" * 15 + "|")
    import igl

    for name in MODELS:
        points, faces = load(name)
        n = len(points)
        bins = bins_for(n)
        rows = estimators(mesh=True)

        def igl_quadric(p, f):
            # the reference of docs/method.rst, section 'Curvature': libigl's quadric fit over 5 average edge lengths; it
            # returns 0 for the vertices it could not fit (the bunny's unreferenced ones).
            _, _, k1, k2 = igl.principal_curvature(p, f, radius=5)[:4]
            return k1 * k2

        rows.append(("libigl principal_curvature r=5", igl_quadric))
        gaussian_curvature(points[:100], method="quadric")  # compile outside the timings
        for label, function in rows:
            start = time.perf_counter()
            curvature = function(points, faces)
            elapsed = time.perf_counter() - start
            stats = np.percentile(curvature, [0, 1, 50, 99, 100])
            share_u, used_u = fullest_share(curvature, bins, "uniform")
            share_c, used_c = fullest_share(curvature, bins, "clipped")
            zero = []
            for quantization in QUANTIZATIONS:
                saliency = cch_paper_saliency(points, curvature, quantization=quantization)
                zero.append(np.mean(saliency == 0))
            print(
                f"| {name} | {n} | {bins} | {label} | {elapsed:.2f} | "
                + " | ".join(f"{v:.3g}" for v in stats)
                + f" | {100 * share_u:.1f} % | {100 * share_c:.1f} % | {used_u} / {used_c}"
                + f" | {100 * zero[0]:.0f} % | {100 * zero[1]:.0f} % |"
            )
    print()
    from scipy.spatial import cKDTree

    for name in MODELS:
        points, faces = load(name)
        referenced = np.zeros(len(points), dtype=bool)
        referenced[faces.ravel()] = True
        if referenced.all():
            continue
        tree = cKDTree(points[referenced])
        distance, _ = tree.query(points[~referenced])
        spacing, _ = tree.query(points[referenced], k=2)
        print(
            f"{name}: {int((~referenced).sum())} unreferenced vertices; median distance to the nearest "
            f"referenced vertex {np.median(distance):.3g}, median spacing of the referenced ones "
            f"{np.median(spacing[:, 1]):.3g}.\n"
        )


def precision_top(saliency, mask, fraction=0.10):
    top = np.argsort(-saliency, kind="stable")[: max(1, int(round(fraction * len(saliency))))]
    return float(mask[top].mean())


def bumpy(kind, seed, noise, n_cloud=10000, subdivisions=5):
    rng = np.random.default_rng(1000 + seed)
    if kind == "mesh":
        points, faces, mask = synthetic.bumpy_sphere(subdivisions=subdivisions, rng=seed)
    else:
        points, mask = synthetic.bumpy_sphere_cloud(n_cloud, rng=seed)
        faces = None
    if noise > 0:
        points = synthetic.add_noise(points, noise, rng)
    return points, faces, mask


def part_noise():
    print("## B. Noise: precision of the 10 % most salient points on the bumps\n")
    print(
        "Bumpy sphere (4 Gaussian bumps, height 0.15 R, width 0.15 R), mesh = icosphere level 5 "
        "(10242 vertices), cloud = 10000 points on the smooth surface; mean over seeds "
        f"{SEEDS}; CCH with the default radius (4 %) and k = bins_for(N).\n"
    )
    for kind in ("mesh", "cloud"):
        chance = np.mean([bumpy(kind, s, 0.0)[2].mean() for s in SEEDS])
        print(f"### {kind} (chance = bumps' share of points = {100 * chance:.1f} %)\n")
        header = "| estimator | quantization | " + " | ".join(f"noise {100 * s:g} %" for s in NOISE) + " |"
        print(header)
        print("|---" * (2 + len(NOISE)) + "|")
        results = {}
        for noise in NOISE:
            for seed in SEEDS:
                points, faces, mask = bumpy(kind, seed, noise)
                for label, function in estimators(mesh=kind == "mesh"):
                    curvature = function(points, faces)
                    for quantization in QUANTIZATIONS:
                        saliency = cch_paper_saliency(points, curvature, quantization=quantization)
                        results.setdefault((label, quantization), {}).setdefault(noise, []).append(
                            precision_top(saliency, mask)
                        )
        for (label, quantization), by_noise in results.items():
            cells = " | ".join(f"{100 * np.mean(by_noise[s]):.0f} %" for s in NOISE)
            print(f"| {label} | {quantization} | {cells} |")
        print()


def part_density():
    sizes = (5000, 20000, 80000)
    ks = (20, 40, 80, 160, 320)
    noise = 0.002
    print("## C. Density: cloud size against neighborhood size, noise 0.2 %\n")
    print("Precision of the top 10 % on the bumps, mean over seeds (0, 1, 2).\n")
    print("| N | quantization | " + " | ".join(f"k={k}" for k in ks) + " | **auto** (k) |")
    print("|---" * (3 + len(ks)) + "|")
    for n in sizes:
        table = {q: {k: [] for k in ks + ("auto",)} for q in QUANTIZATIONS}
        for seed in (0, 1, 2):
            points, _, mask = bumpy("cloud", seed, noise, n_cloud=n)
            for k in ks + ("auto",):
                options = {} if k == "auto" else {"method": "quadric", "neighbors": k}
                curvature = gaussian_curvature(points, **options)
                for quantization in QUANTIZATIONS:
                    saliency = cch_paper_saliency(points, curvature, quantization=quantization)
                    table[quantization][k].append(precision_top(saliency, mask))
        for quantization in QUANTIZATIONS:
            cells = " | ".join(f"{100 * np.mean(table[quantization][k]):.0f} %" for k in ks + ("auto",))
            print(f"| {n} | {quantization} | {cells} ({auto_neighbors(n)}) |")
    print()


def part_accuracy():
    major, minor = 1.0, 0.3
    print("## D. Accuracy on the torus (R = 1, r = 0.3; 128 x 64 vertices)\n")
    print("Absolute error against the analytic K (range -4.76 .. 2.56) and H; median / 95th percentile.\n")
    print("| noise | estimator | K error median | K error p95 | H error median | H error p95 |")
    print("|---|---|---|---|---|---|")
    clean, faces = synthetic.torus_mesh(major, minor, 128, 64)
    truth_k = synthetic.torus_gaussian_curvature(clean, major, minor)
    truth_h = synthetic.torus_mean_curvature(clean, major, minor)
    for noise in (0.0, 0.001, 0.002):
        points = synthetic.add_noise(clean, noise, 7) if noise else clean
        rows = [("angle_defect / cotangent", "angle_defect", "cotangent", {})]
        rows += [(f"quadric k={k}", "quadric", "quadric", {"neighbors": k}) for k in NEIGHBORS]
        rows += [("**auto**", "auto", "auto", {})]
        for label, k_method, h_method, options in rows:
            error_k = np.abs(gaussian_curvature(points, faces, method=k_method, **options) - truth_k)
            error_h = np.abs(mean_curvature(points, faces, method=h_method, **options) - truth_h)
            print(
                f"| {100 * noise:g} % | {label} | {np.median(error_k):.3g} | {np.percentile(error_k, 95):.3g}"
                f" | {np.median(error_h):.3g} | {np.percentile(error_h, 95):.3g} |"
            )
    print()


def part_convergence():
    major, minor = 1.0, 0.3
    print("### D2. Convergence of the default on the clean torus\n")
    print("| vertices | auto k | K error median | H error median | angle defect K error median |")
    print("|---|---|---|---|---|")
    for n_major in (32, 64, 128, 256):
        points, faces = synthetic.torus_mesh(major, minor, n_major, n_major // 2)
        truth_k = synthetic.torus_gaussian_curvature(points, major, minor)
        truth_h = synthetic.torus_mean_curvature(points, major, minor)
        error_k = np.median(np.abs(gaussian_curvature(points, faces) - truth_k))
        error_h = np.median(np.abs(mean_curvature(points, faces) - truth_h))
        error_a = np.median(np.abs(gaussian_curvature(points, faces, method="angle_defect") - truth_k))
        print(f"| {len(points)} | {auto_neighbors(len(points))} | {error_k:.3g} | {error_h:.3g} | {error_a:.3g} |")
    print()


def part_timing():
    from cchsal.curvature import auto_radius

    print("## E. Time of the default (method='auto')\n")
    print("Wall and CPU seconds (CPU / 2 is the wall time on two idle cores), warm numba cache.\n")
    print("| input | N | ball radius / diagonal | wall s | CPU s |")
    print("|---|---|---|---|---|")
    points, faces = load("stanford-bunny.obj")
    gaussian_curvature(points[:2000])  # load the compiled kernels
    cloud = synthetic.sample_surface(points, faces, 1_000_000, rng=0)
    for label, p, f in (("bunny mesh", points, faces), ("1M points sampled on the bunny", cloud, None)):
        start, cpu = time.perf_counter(), time.process_time()
        gaussian_curvature(p, f)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        fraction = auto_radius(p) / np.linalg.norm(np.ptp(p, axis=0))
        print(f"| {label} | {len(p)} | {100 * fraction:.2f} % | {wall:.2f} | {cpu:.2f} |")
    print()
    import os
    import subprocess
    import tempfile

    script = (
        "import time, numpy as np; t = time.perf_counter(); "
        "from cchsal.curvature import gaussian_curvature as g; p = np.random.default_rng(0).normal(size=(500, 3)); "
        "g(p); g(p, neighbors=10); print(time.perf_counter() - t)"
    )
    for label, cache in (("cold (empty numba cache)", tempfile.mkdtemp()), ("warm (cache filled)", None)):
        environment = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        if cache:
            environment["NUMBA_CACHE_DIR"] = cache
        else:
            cache = environment["NUMBA_CACHE_DIR"] = tempfile.mkdtemp()
            subprocess.run([sys.executable, "-c", script], env=environment, check=True, capture_output=True)
        result = subprocess.run([sys.executable, "-c", script], env=environment, check=True, capture_output=True)
        print(f"First calls in a new process, {label}: {float(result.stdout):.1f} s (import included).\n")


def render(path, model="stanford-bunny.obj"):
    """Saliency on ``model`` for the angle defect, several k and the default; two rows:
    uniform and clipped quantization. Needs pyvista (off-screen, see STACK.md)."""
    import os

    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    points, faces = load(model)
    settings = [("angle defect", {"method": "angle_defect"})]
    settings += [(f"quadric k={k}", {"method": "quadric", "neighbors": k}) for k in (20, 40, 80, 160)]
    settings += [("auto", {})]
    plotter = pv.Plotter(off_screen=True, shape=(2, len(settings)), window_size=(300 * len(settings), 600))
    mesh = pv.PolyData(points, np.hstack([np.full((len(faces), 1), 3), faces]).ravel())
    for column, (label, options) in enumerate(settings):
        curvature = gaussian_curvature(points, faces, **options)
        for row, quantization in enumerate(QUANTIZATIONS):
            saliency = cch_paper_saliency(points, curvature, quantization=quantization)
            plotter.subplot(row, column)
            shown = mesh.copy()
            shown["saliency"] = saliency
            top = float(np.percentile(saliency, 99)) or 1.0
            plotter.add_mesh(shown, scalars="saliency", cmap="jet", clim=[0.0, top], show_scalar_bar=False)
            plotter.add_text(f"{label}, {quantization}", font_size=9)
            plotter.view_xy()
    plotter.screenshot(path)
    print(f"wrote {path}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--part", choices=("all", "models", "noise", "density", "accuracy", "timing"), default="all"
    )
    parser.add_argument("--render", metavar="PNG", help="also render bunny saliency per estimator (pyvista)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    if args.part in ("all", "models"):
        part_models()
    if args.part in ("all", "noise"):
        part_noise()
    if args.part in ("all", "density"):
        part_density()
    if args.part in ("all", "accuracy"):
        part_accuracy()
        part_convergence()
    if args.part in ("all", "timing"):
        part_timing()
    if args.render:
        render(args.render)
    print(f"_study ran in {time.perf_counter() - start:.0f} s_")
    return 0


if __name__ == "__main__":
    sys.exit(main())
