"""The simplification experiment (Figs. 10 and 11) and the CLI commands simplify, metro and
experiment simplification."""

import csv
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cchsal.data
from cchsal.cli import main
from cchsal.errors import InputError
from cchsal.experiments import simplification
from cchsal.experiments.simplification import (
    COLUMNS,
    WEIGHT_MODES,
    _binary_weights,
    SimplificationExperiment,
    run_simplification_experiment,
    tables_markdown,
    variant_ranking,
)
from cchsal.io import read, write

COW = cchsal.data.path("cow.obj")

TEXT_COLUMNS = {"model", "method", "label", "saliency", "curvature", "quantization", "weights", "file"}


def edge_face_counts(faces):
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return counts


def euler_characteristic(points, faces):
    return len(np.unique(faces)) - len(edge_face_counts(faces)) + len(faces)


def pinched_vertices(faces):
    """Vertices whose link (one edge per incident face) is not one connected path or cycle."""
    from collections import defaultdict

    links = defaultdict(list)
    for a, b, c in faces:
        links[a].append((b, c))
        links[b].append((c, a))
        links[c].append((a, b))
    pinched = 0
    for edges in links.values():
        neighbors = defaultdict(set)
        for u, v in edges:
            neighbors[u].add(v)
            neighbors[v].add(u)
        if any(len(n) > 2 for n in neighbors.values()):
            pinched += 1
            continue
        start = next(iter(neighbors))
        seen, stack = {start}, [start]
        while stack:
            for w in neighbors[stack.pop()] - seen:
                seen.add(w)
                stack.append(w)
        pinched += len(seen) != len(neighbors)
    return pinched


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("simplification")
    return out, run_simplification_experiment(out_dir=out, quick=True)


# ----------------------------------------------------------------- the quick experiment


def test_quick_run_returns_what_reproduce_reads(quick):
    out, result = quick
    for key in ("images", "markdown", "parameters", "notes", "files", "seconds", "rows"):
        assert hasattr(result, key)
    assert result.images and all(Path(p).is_file() and str(p).endswith(".png") for p in result.images)
    names = {Path(p).name for p in result.images}
    assert {"fig10_simplified.png", "fig10_closeups.png", "fig11_metro.png", "simplification_zero_saliency.png"} <= names
    assert Path(result.files["csv"]).is_file() and Path(result.files["tables"]).is_file()
    assert result.parameters["models"] == ["cow"] and result.parameters["targets"] == [1000]
    assert result.parameters["default_weight_mode"] in WEIGHT_MODES
    assert "| cow | QEM |" in result.markdown
    assert result.seconds > 0
    from cchsal.experiments import ExperimentResult

    assert isinstance(result, ExperimentResult) and result["notes"] is result.notes  # one type, old dict access


def test_quick_run_csv_has_the_columns_and_finite_values(quick):
    out, result = quick
    with open(result.files["csv"], newline="") as handle:
        reader = csv.DictReader(handle)
        assert tuple(reader.fieldnames) == COLUMNS
        rows = list(reader)
    assert len(rows) == len(result.rows)
    labels = {row["label"] for row in rows}
    expected = {"QEM"} | {f"{m} {w}" for m in ("Lee-QEM", "CCH-QEM") for w in WEIGHT_MODES}
    expected |= {f"CCH-QEM[angle_defect,uniform] {w}" for w in WEIGHT_MODES}
    assert labels == expected
    for row in rows:
        for column in COLUMNS:
            if column in TEXT_COLUMNS or (row["method"] == "QEM" and column in ("saliency_zero_fraction", "alpha")):
                continue
            value = float(row[column])
            assert math.isfinite(value), (row["label"], column)
        assert float(row["hausdorff"]) == max(float(row["max_ab"]), float(row["max_ba"]))
        np.testing.assert_allclose(float(row["mean_ab"]) * float(row["diagonal"]), float(row["mean_ab_abs"]), rtol=1e-12)
        assert (out / row["file"]).is_file()


def test_quick_run_meshes_hit_the_target_and_stay_manifold(quick):
    out, result = quick
    original = read(COW)
    chi = euler_characteristic(original.points, original.faces)
    # the shipped cow has one vertex where two fans of faces meet; simplify keeps such
    # vertices fixed, so the output may have it too, and no other
    pinched = pinched_vertices(original.faces)
    assert pinched == 1
    checked = 0
    for row in result.rows:
        mesh = read(out / row["file"])
        assert len(mesh.faces) in (1000, 999)
        assert row["faces"] == len(mesh.faces)
        if row["method"] != "CCH-QEM":
            continue
        checked += 1
        assert len(mesh.faces) == 1000  # the cow is closed and 1000 is even
        assert (edge_face_counts(mesh.faces) == 2).all()
        assert pinched_vertices(mesh.faces) <= pinched
        assert euler_characteristic(mesh.points, mesh.faces) == chi
    assert checked == 2 * len(WEIGHT_MODES)  # the default CCH and one variant, every weight mode


def test_quick_run_zero_weights_only_in_paper_mode(quick):
    _, result = quick
    for row in result.rows:
        if row["weights"] == "paper" and row["saliency"] == "cch":
            # eq. 7 as written: W = S (or lam S) is 0 exactly where S is 0
            assert row["zero_weight_fraction"] == row["saliency_zero_fraction"] > 0
        else:
            assert row["zero_weight_fraction"] == 0.0


def point_triangle_distances(queries, a, b, c):
    """(q, t) distances from each query to each triangle, brute force (Ericson, RTCD 5.1.5)."""
    p = queries[:, None, :]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denominator = 1.0 / (va + vb + vc)
        v, w = vb * denominator, vc * denominator
        closest = a + ab * v[..., None] + ac * w[..., None]  # inside the face
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    regions = [
        ((d1 <= 0) & (d2 <= 0), a + 0 * p),
        ((d3 >= 0) & (d4 <= d3), b + 0 * p),
        ((d6 >= 0) & (d5 <= d6), c + 0 * p),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * t_ab[..., None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * t_ac[..., None]),
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + (c - b) * t_bc[..., None]),
    ]
    done = np.zeros(closest.shape[:2], bool)
    for mask, point in regions:
        use = mask & ~done
        closest[use] = point[use]
        done |= mask
    return np.linalg.norm(closest - p, axis=-1)


def test_point_triangle_twin_on_a_known_triangle():
    a, b, c = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    queries = np.array([[0.2, 0.2, 0.5], [-1.0, -1.0, 0.0], [2.0, 0.0, 1.0], [0.5, -2.0, 0.0], [1.0, 1.0, 0.0]])
    expected = [0.5, np.sqrt(2.0), np.sqrt(2.0), 2.0, np.sqrt(0.5)]
    np.testing.assert_allclose(point_triangle_distances(queries, a, b, c)[:, 0], expected, rtol=1e-12)


def test_detail_error_matches_an_independent_distance(quick):
    out, result = quick
    from cchsal.pipeline import saliency

    original = read(COW)
    lee = saliency(original.points, original.faces, method="lee")
    count = int(round(0.10 * len(original.points)))
    top = np.argsort(lee, kind="stable")[-count:]
    row = next(r for r in result.rows if r["label"] == "QEM")
    mesh = read(out / row["file"])
    corners = mesh.points[mesh.faces]
    distance = point_triangle_distances(original.points[top], corners[:, 0], corners[:, 1], corners[:, 2]).min(axis=1)
    np.testing.assert_allclose(row["detail_lee"], distance.mean() / row["diagonal"], rtol=1e-9)


# ----------------------------------------------------------------- pieces


def test_binary_weights_by_hand():
    s = np.array([0.0, 0.0, 1.0, 2.0, 3.0])  # 30th percentile: 0.2 * 1 -> between 0 and 1: 0.2
    np.testing.assert_array_equal(_binary_weights(s, lam=10), [1, 1, 10, 10, 10])
    # more than 30 % zeros: alpha = 0, and zero saliency is still not salient
    np.testing.assert_array_equal(_binary_weights(np.array([0.0, 0.0, 0.0, 5.0]), lam=10), [1, 1, 1, 10])


def _row(model, label, method, weights, mean, hausdorff, detail, curvature="auto", quantization="uniform"):
    return {"model": model, "target": 1000, "label": label, "method": method, "weights": weights,
            "curvature": curvature, "quantization": quantization, "mean_ab": mean, "mean_ba": mean,
            "hausdorff": hausdorff, "detail_cch": detail, "detail_lee": 2.0 * detail}  # fmt: skip


def test_variant_ranking_by_hand():
    rows = [
        _row("a", "QEM", "QEM", "none", 1.0, 1.0, 1.0),
        _row("b", "QEM", "QEM", "none", 2.0, 4.0, 1.0),
        _row("a", "CCH-QEM paper", "CCH-QEM", "paper", 4.0, 2.0, 0.5),
        _row("b", "CCH-QEM paper", "CCH-QEM", "paper", 2.0, 8.0, 0.5),
        _row("a", "CCH-QEM normalized", "CCH-QEM", "normalized", 2.0, 1.0, 0.8),
        _row("b", "CCH-QEM normalized", "CCH-QEM", "normalized", 2.0, 4.0, 0.2),
        _row("a", "CCH-QEM binary", "CCH-QEM", "binary", 1.0, 1.0, 1.0),  # a candidate: not ranked
    ]
    ranking = variant_ranking(rows)
    assert [e["label"] for e in ranking] == ["CCH-QEM normalized", "CCH-QEM paper"]
    normalized, paper = ranking
    assert normalized["mean_ratio"] == pytest.approx(math.sqrt(2.0 * 1.0))
    assert normalized["hausdorff_ratio"] == pytest.approx(1.0)
    assert normalized["detail_ratio"] == pytest.approx(math.sqrt(0.8 * 0.2))
    assert normalized["detail_lee_ratio"] == pytest.approx(math.sqrt(0.8 * 0.2))
    assert paper["mean_ratio"] == pytest.approx(math.sqrt(4.0 * 1.0))
    assert paper["hausdorff_ratio"] == pytest.approx(2.0)
    assert paper["models"] == 2


def test_tables_markdown_without_rows_is_empty_but_valid():
    assert tables_markdown([]) == ""
    assert "- hello" in tables_markdown([], ["hello"])


def test_target_above_the_face_count_is_skipped(tmp_path):
    from cchsal.synthetic import sphere_mesh

    points, faces = sphere_mesh(1.0, subdivisions=2)  # 320 faces
    path = tmp_path / "ball.ply"
    write(path, points, faces)
    result = run_simplification_experiment(models=[str(path)], out_dir=tmp_path / "out", targets=[100, 5000],
                                           variants=(), renders=False)  # fmt: skip
    assert {row["target"] for row in result.rows} == {100}
    assert {row["model"] for row in result.rows} == {"ball"}
    assert any("target 5000 skipped" in note for note in result.notes)
    # QEM, Lee-QEM and CCH-QEM x every weight mode, but eq. 7 of a saliency 0 everywhere
    # (the sphere's CCH) is skipped, and said
    skipped = [note for note in result.notes if "skipped, the saliency is 0 at every vertex" in note]
    assert len(result.rows) == 1 + 2 * len(WEIGHT_MODES) - len(skipped)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"models": ["dragon"]}, InputError, "dragon: not one of cow, bunny, horse and no such file"),
        ({"targets": [0]}, ValueError, "targets must be an integer >= 1; got 0"),
        ({"targets": [1.5]}, TypeError, "targets must be an integer"),
    ],
)
def test_experiment_errors(tmp_path, kwargs, error, match):
    with pytest.raises(error, match=match):
        run_simplification_experiment(out_dir=tmp_path, **kwargs)


def test_missing_model_file_names_the_folder(tmp_path):
    with pytest.raises(InputError, match="model 'cow' not found at"):
        run_simplification_experiment(models=["cow"], out_dir=tmp_path / "o", data_dir=tmp_path)


# ----------------------------------------------------------------- CLI


def run(*args, cwd=None):
    env = dict(os.environ)
    env.pop("CCHSAL_DEBUG", None)
    return subprocess.run(
        [sys.executable, "-m", "cchsal", *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env
    )


def test_cli_simplify_end_to_end_writes_a_ply(tmp_path):
    out = tmp_path / "cow-1k.ply"
    proc = run("simplify", COW, "-o", out, "--faces", 1000)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "faces" in proc.stdout and str(out) in proc.stdout
    mesh = read(out)
    assert mesh.faces.shape == (1000, 3)
    assert (edge_face_counts(mesh.faces) == 2).all()


def test_cli_simplify_matches_the_library(tmp_path):
    from cchsal.defaults import MAX_NORMAL_TURN_CLI, MAX_NORMAL_TURN_EQ7
    from cchsal.pipeline import saliency
    from cchsal.simplification import saliency_weights, simplify

    cow = read(COW)
    values = saliency(cow.points, cow.faces, method="cch")
    np.save(tmp_path / "s.npy", values)
    reduction = 1 - 800 / len(cow.faces)
    cases = {
        "none": (["--weights", "none"], None, "weighted"),
        # the paper's plain QEM: no weights, the 90-degree flip test
        "none-paper": (["--weights", "none", "--weight-mode", "paper"], None, "weighted"),
        "none-turn": (["--weights", "none", "--max-normal-turn", "60"], None, "weighted"),
        "file": (["--weights", str(tmp_path / "s.npy")], saliency_weights(values, mode="rank", reduction=reduction),
                 "plain"),
        "paper": (["--weights", "cch", "--weight-mode", "paper", "--curvature", "auto", "--quantization", "uniform"],
                  saliency_weights(values, mode="paper"), "weighted"),
        "normalized": (["--weight-mode", "normalized"], saliency_weights(values, mode="normalized"), "weighted"),
        # the default: rank weights from the default saliency, plain placement with the default hold
        "cch-default": (["--weights", "cch"], saliency_weights(values, mode="rank", reduction=reduction), "plain"),
        "rank-weighted": (["--placement", "weighted"], saliency_weights(values, mode="rank", reduction=reduction),
                          "weighted"),
        "rank-options": (["--cap", "3", "--rank-start", "50", "--placement", "plain"],
                         saliency_weights(values, mode="rank", cap=3, start_percentile=50, reduction=reduction),
                         "plain"),
        "lee": (["--weights", "lee", "--weight-mode", "normalized", "--lam", "10", "--alpha-percentile", "50"],
                saliency_weights(saliency(cow.points, cow.faces, method="lee"), lam=10, alpha_percentile=50,
                                 mode="normalized"), "weighted"),
    }  # fmt: skip
    for name, (options, weights, placement) in cases.items():
        out = tmp_path / f"{name}.ply"
        assert main(["simplify", str(COW), "-o", str(out), "--faces", "800", "--quiet", *options]) == 0
        # --weight-mode paper keeps the paper's flip test; everything else the measured bound
        turn = 60.0 if name == "none-turn" else MAX_NORMAL_TURN_EQ7 if "paper" in name else MAX_NORMAL_TURN_CLI
        expected_points, expected_faces = simplify(cow.points, cow.faces, target_faces=800, weights=weights,
                                                   placement=placement, max_normal_turn=turn)  # fmt: skip
        got = read(out)
        np.testing.assert_array_equal(got.faces, expected_faces)
        np.testing.assert_array_equal(got.points, expected_points)


def test_cli_metro_prints_both_ways_and_matches_the_library(tmp_path, capsys):
    from cchsal.distance import metro
    from cchsal.simplification import simplify

    cow = read(COW)
    points, faces = simplify(cow.points, cow.faces, target_faces=500)
    path = tmp_path / "cow-500.ply"
    write(path, points, faces)
    assert main(["metro", str(COW), str(path), "--samples", "20000", "--seed", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    expected = metro(cow.points, cow.faces, points, faces, samples=20000, rng=3)
    by_label = {line[:10].strip(): line[10:].split() for line in lines}
    ab, ba, hausdorff = by_label["A -> B"], by_label["B -> A"], by_label["Hausdorff"]
    diagonal = expected.diagonal
    for cells, key in ((ab, "ab"), (ba, "ba")):
        values = [float(c) for c in cells]
        np.testing.assert_allclose(values[:3], [getattr(expected, f"{m}_{key}") for m in ("max", "mean", "rms")], rtol=1e-4)
        np.testing.assert_allclose(values[3:], [getattr(expected, f"{m}_{key}") / diagonal for m in ("max", "mean", "rms")],
                                   rtol=1e-4)  # fmt: skip
    np.testing.assert_allclose([float(c) for c in hausdorff], [expected.hausdorff, expected.hausdorff / diagonal],
                               rtol=1e-4)  # fmt: skip
    assert f"{diagonal:.6g}" in lines[0]


@pytest.mark.parametrize("command", [["simplify"], ["metro"], ["experiment", "simplification"]])
def test_cli_help_has_an_example(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*command, "--help"])
    assert exit_info.value.code == 0
    assert "example" in capsys.readouterr().out


def _npy(tmp_path, name, values):
    path = tmp_path / name
    np.save(path, values)
    return str(path)


def _bad_cases(tmp_path):
    cloud = tmp_path / "cloud.xyz"
    cloud.write_text("0 0 0\n1 0 0\n0 1 0\n0 0 1\n")
    text = tmp_path / "s.txt"
    text.write_text("1\n")
    good = tmp_path / "good.ply"
    out = str(tmp_path / "out.ply")
    c = str(COW)
    return [
        (["simplify", c, "-o", out, "--faces", "0"], "--faces must be an integer >= 1; got 0"),
        (["simplify", c, "-o", out, "--faces", "6000"], r"--faces must be <= the number of faces \(5804\); got 6000"),
        (["simplify", c, "-o", str(tmp_path / "out.vtk"), "--faces", "10"], "written as .ply, .obj, .off or .stl; got '.vtk'"),
        (["simplify", c, "-o", str(tmp_path / "out.npy"), "--faces", "10"], "written as .ply, .obj, .off or .stl; got '.npy'"),
        (["simplify", c, "-o", c, "--faces", "10"], "would overwrite the input"),
        (["simplify", str(cloud), "-o", out, "--faces", "1"], r"is a point cloud \(no faces\)"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights", "missing.npy"], "missing.npy: no such file"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights", str(text)], r"expected cch, cch-paper, lee, .*none or a \.npy"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights", _npy(tmp_path, "short.npy", np.ones(10))],
         "holds 10 values but"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights", _npy(tmp_path, "2d.npy", np.ones((2903, 2)))],
         r"expected one value per vertex, shape \(2903,\); got \(2903, 2\)"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights",
          _npy(tmp_path, "nan.npy", np.r_[np.nan, np.ones(2902)])], "1 NaN or infinite"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights",
          _npy(tmp_path, "neg.npy", np.r_[-1.0, np.ones(2902)])], "must be >= 0; got 1 negative"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights",
          _npy(tmp_path, "str.npy", np.array(["a"] * 2903))], "expected real numbers"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights", "none", "--curvature", "quadric"],
         r"--curvature applies to --weights cch or cch-paper or lee( or \S+)* only"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights", "lee", "--quantization", "clipped"],
         r"--quantization applies to --weights cch( or \S+)* only"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights", "lee", "--curvature", "angle_defect"],
         "--curvature must be one of 'auto', 'cotangent', 'quadric' for method 'lee'"),
        (["simplify", c, "-o", out, "--faces", "10", "--weight-mode", "paper", "--lam", "0"],
         "--lam must be a finite number > 0"),
        (["simplify", c, "-o", out, "--faces", "10", "--lam", "10"],
         r"--lam applies to eq. 7 \(--weight-mode 'paper' or 'normalized'\), not to --weight-mode 'rank'"),
        (["simplify", c, "-o", out, "--faces", "10", "--weight-mode", "paper", "--cap", "3"],
         "--cap applies to --weight-mode 'rank' only; got --weight-mode 'paper'"),
        (["simplify", c, "-o", out, "--faces", "10", "--cap", "0.5"], r"--cap must be >= 1 \(the plain QEM weight\); got 0.5"),
        (["simplify", c, "-o", out, "--faces", "10", "--rank-start", "100"], r"--rank-start must be in \[0, 100\); got 100.0"),
        (["simplify", c, "-o", out, "--faces", "10", "--weight-mode", "normalized", "--alpha-percentile", "101"],
         r"--alpha-percentile must be in \[0, 100\]; got 101.0"),
        (["simplify", c, "-o", out, "--faces", "ten"], "--faces: expected an integer; got 'ten'"),
        (["simplify", c, "-o", out, "--faces", "10", "--max-normal-turn", "0"],
         r"--max-normal-turn must be in \(0, 90\] degrees .*; got 0"),
        (["simplify", c, "-o", out, "--faces", "10", "--weights", "none", "--max-normal-turn", "120"],
         r"--max-normal-turn must be in \(0, 90\] degrees .*; got 120"),
        (["simplify", c, "-o", out, "--faces", "10", "--max-normal-turn", "nan"],
         "--max-normal-turn must be a finite number of degrees"),
        (["simplify", c, "-o", out, "--faces", "10", "--max-normal-turn", "steep"], "--max-normal-turn: expected a number; got 'steep'"),
        (["metro", c, str(cloud)], r"is a point cloud \(no faces\)"),
        (["metro", c, str(good), "--samples", "0"], "--samples must be an integer >= 1; got 0"),
        (["metro", c, str(tmp_path / "nothing.ply")], "no such file"),
        (["experiment", "simplification", "--models", "dragon", "--out", str(tmp_path)], "dragon: not one of"),
        (["experiment", "simplification", "--targets", "0", "--out", str(tmp_path)], "--targets must be an integer >= 1; got 0"),
    ]


def test_cli_bad_inputs_exit_1_with_one_line(tmp_path, capsys):
    import re

    write(tmp_path / "good.ply", *(lambda m: (m.points, m.faces))(read(COW)))
    for argv, message in _bad_cases(tmp_path):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse usage errors
            code = exc.code
        captured = capsys.readouterr()
        assert code == 1, (argv, captured.err)
        error_lines = [line for line in captured.err.splitlines() if "error" in line]
        assert len(error_lines) == 1, (argv, captured.err)
        assert re.search(message, error_lines[0]), (argv, captured.err)
        assert "Traceback" not in captured.err
    assert not (tmp_path / "out.ply").exists()


def test_cli_bad_input_through_a_subprocess_is_one_line(tmp_path):
    np.save(tmp_path / "short.npy", np.ones(3))
    proc = run("simplify", COW, "-o", tmp_path / "o.ply", "--faces", 10, "--weights", tmp_path / "short.npy")
    assert proc.returncode == 1
    assert proc.stderr.strip().count("\n") == 0 and "holds 3 values but" in proc.stderr


def test_cli_experiment_quick_runs(tmp_path, monkeypatch):
    calls = {}

    def fake(**kwargs):
        calls.update(kwargs)
        return SimplificationExperiment(notes=["a note"], files={"csv": tmp_path / "x.csv"}, seconds=1.0)

    monkeypatch.setattr(simplification, "run_simplification_experiment", fake)
    assert main(["experiment", "simplification", "--quick", "--out", str(tmp_path), "--targets", "1000", "--quiet",
                 "--no-renders"]) == 0  # fmt: skip
    assert calls["quick"] is True and calls["targets"] == [1000] and calls["renders"] is False
    assert calls["out_dir"] == str(tmp_path)
