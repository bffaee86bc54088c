"""`cchsal evaluate`: end to end on small files, and its error paths."""

import json

import numpy as np
import pytest

from cchsal.cli import main
from cchsal.evaluate import evaluate
from cchsal.io import write_ply
from cchsal.synthetic import sphere_mesh
from cchsal.transfer import vertex_to_face


@pytest.fixture
def sphere_files(tmp_path):
    points, faces = sphere_mesh(1.0, subdivisions=2)
    mesh = tmp_path / "sphere.ply"
    write_ply(mesh, points, faces)
    saliency = points[:, 2] ** 2 + 0.1 * points[:, 0]
    truth = vertex_to_face(points[:, 2] ** 2, faces)
    np.save(tmp_path / "saliency.npy", saliency)
    np.save(tmp_path / "truth.npy", truth)
    return tmp_path, points, faces, saliency, truth


def test_evaluate_json_matches_library(sphere_files, capsys):
    folder, points, faces, saliency, truth = sphere_files
    code = main(["evaluate", str(folder / "saliency.npy"), str(folder / "truth.npy"),
                 "--mesh", str(folder / "sphere.ply"), "--json"])
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    expected = evaluate(saliency, truth, points=points, faces=faces)
    assert printed["on"] == "faces" and printed["elements"] == len(faces)
    for name in ("cc", "sim", "kld", "auc", "nss"):
        assert printed[name] == pytest.approx(getattr(expected, name), rel=1e-12)


def test_evaluate_ply_saliency_on_vertices_with_mask_and_top(sphere_files, capsys):
    folder, points, faces, saliency, truth = sphere_files
    write_ply(folder / "saliency.ply", points, faces, quality=saliency)
    mask = points[:, 1] > 0
    np.save(folder / "mask.npy", mask)
    code = main(["evaluate", str(folder / "saliency.ply"), str(folder / "truth.npy"), "--on", "vertices",
                 "--top", "10%", "--mask", str(folder / "mask.npy")])
    assert code == 0
    out = capsys.readouterr().out
    # the PLY stores quality as float32
    expected = evaluate(saliency.astype(np.float32).astype(float), truth, points=points, faces=faces,
                        on="vertices", top=0.1, mask=mask)
    assert f"scored     {int(mask.sum()):,} vertices" in out
    assert f"AUC        {expected.auc:.4f}" in out


def test_evaluate_csv_values(tmp_path, capsys):
    (tmp_path / "s.csv").write_text("saliency\n1\n2\n3\n4\n5\n")
    (tmp_path / "g.txt").write_text("0\n0\n0\n1\n2\n")
    assert main(["evaluate", str(tmp_path / "s.csv"), str(tmp_path / "g.txt")]) == 0
    assert "CC" in capsys.readouterr().out


def test_evaluate_errors(sphere_files, capsys):
    folder, *_ = sphere_files
    assert main(["evaluate", str(folder / "missing.npy"), str(folder / "truth.npy")]) == 1
    assert "missing.npy: no such file" in capsys.readouterr().err
    # per-vertex saliency and per-face truth without a mesh
    assert main(["evaluate", str(folder / "saliency.npy"), str(folder / "truth.npy")]) == 1
    assert "must match element for element" in capsys.readouterr().err
    assert main(["evaluate", str(folder / "saliency.npy"), str(folder / "truth.npy"), "--on", "faces"]) == 1
    assert "--on needs a mesh" in capsys.readouterr().err
    assert main(["evaluate", str(folder / "saliency.npy"), str(folder / "truth.npy"),
                 "--mesh", str(folder / "sphere.ply"), "--top", "2"]) == 1
    assert "top must be in (0, 1)" in capsys.readouterr().err
    assert main(["evaluate", str(folder / "sphere.ply"), str(folder / "truth.npy")]) == 1
    assert "no per-vertex 'quality' property" in capsys.readouterr().err
    np.save(folder / "bad.npy", np.array([1.0, np.nan]))
    assert main(["evaluate", str(folder / "bad.npy"), str(folder / "bad.npy")]) == 1
    assert "NaN or infinite" in capsys.readouterr().err
    (folder / "mask.npy").write_text("not numpy")
    assert main(["evaluate", str(folder / "saliency.npy"), str(folder / "truth.npy"),
                 "--mesh", str(folder / "sphere.ply"), "--mask", str(folder / "mask.npy")]) == 1
    assert "--mask" in capsys.readouterr().err


def test_evaluate_help_has_an_example(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["evaluate", "--help"])
    assert stop.value.code == 0
    assert "cchsal evaluate bunny.npy fixations.npy --mesh bunny.obj" in capsys.readouterr().out


def test_mask_file_is_read_and_checked_by_the_library(sphere_files, capsys):
    from cchsal.errors import InputError
    from cchsal.evaluate import load_mask

    folder = sphere_files[0]
    np.save(folder / "indices.npy", np.arange(5))
    np.testing.assert_array_equal(load_mask(folder / "indices.npy"), np.arange(5))
    np.save(folder / "floats.npy", np.linspace(0, 1, 5))
    with pytest.raises(InputError, match=r"floats\.npy: expected booleans or integer indices; got dtype float64"):
        load_mask(folder / "floats.npy")
    with pytest.raises(InputError, match=r"none\.npy: no such file"):
        load_mask(folder / "none.npy")
    np.save(folder / "short.npy", np.ones(3, dtype=bool))
    assert main(["evaluate", str(folder / "saliency.npy"), str(folder / "truth.npy"),
                 "--mesh", str(folder / "sphere.ply"), "--mask", str(folder / "short.npy")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("cchsal: error: --mask must have shape") and err.count("\n") == 1
