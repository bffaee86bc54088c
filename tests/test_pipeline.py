"""cchsal.pipeline and the method table (cchsal.methods): every input form, every raise path."""

import re
from pathlib import Path

import numpy as np
import pytest

import cchsal
import cchsal.data
from cchsal import methods
from cchsal.ball_sampling import AUTO_NEIGHBORS
from cchsal.regional import sampled_regional_cch_saliency
from cchsal.cch import bins_for, cch_paper_saliency
from cchsal.regional import regional_cch_saliency
from cchsal.curvature import gaussian_curvature, mean_curvature
from cchsal.errors import InputError
from cchsal.io import Surface, read
from cchsal.lee import lee_saliency
from cchsal.methods import METHODS, Method, SaliencyResult
from cchsal.pipeline import as_geometry, saliency, saliency_details
from cchsal.settings import resolve_cch_settings
from cchsal.synthetic import sphere_mesh

ROOT = Path(__file__).parents[1]
COW = cchsal.data.path("cow.obj")


@pytest.fixture(scope="module")
def sphere():
    points, faces = sphere_mesh(1.0, subdivisions=2)
    # a bump so that the saliency is not uniform
    points = points * (1.0 + 0.3 * (points[:, 2:] > 0.8))
    return points, faces


# --------------------------------------------------------------------------- inputs


def test_cch_paper_equals_the_kernel_with_the_spec_settings(sphere):
    points, faces = sphere
    k = gaussian_curvature(points, faces)
    diagonal = np.linalg.norm(points.max(axis=0) - points.min(axis=0))
    expected = cch_paper_saliency(points, k, radius=0.04 * diagonal, bins=bins_for(len(points)), quantization="uniform")
    result = saliency_details(points, faces, method="cch-paper")
    np.testing.assert_array_equal(result.saliency, expected)
    np.testing.assert_array_equal(result.curvature, k)
    assert result.method == "cch-paper" and result.curvature_method == "auto"
    assert result.parameters == {"radius": pytest.approx(0.04 * diagonal), "bins": bins_for(len(points)),
                                 "quantization": "uniform"}  # fmt: skip
    assert (result.radius, result.bins, result.quantization) == tuple(result.parameters.values())
    assert set(result.timings) == {"curvature", "saliency"} and min(result.timings.values()) >= 0
    assert result.saliency.max() > result.saliency.min()


def test_cch_paper_is_spec_1_on_the_shipped_cow():
    # docs/method.rst, section 'CCH saliency' settings spelled out: quadric K, r = 4 % of the bbox diagonal, bins_for(N), uniform bins
    cow = read(COW)
    k = gaussian_curvature(cow.points, cow.faces, method="auto")
    radius = 0.04 * np.linalg.norm(cow.points.max(axis=0) - cow.points.min(axis=0))
    expected = cch_paper_saliency(cow.points, k, radius=radius, bins=bins_for(len(cow.points)), quantization="uniform")
    np.testing.assert_array_equal(saliency(COW, method="cch-paper"), expected)
    assert (expected == 0).mean() > 0.1  # the paper's zero floor, which the default removes
    assert saliency(COW).min() > 0


def test_default_is_the_regional_cch_with_the_paper_histogram(sphere):
    points, faces = sphere
    k = gaussian_curvature(points, faces)
    diagonal = np.linalg.norm(points.max(axis=0) - points.min(axis=0))
    exact = regional_cch_saliency(points, k, radius=0.04 * diagonal, bins=bins_for(len(points)), spread=0.5)
    # the default samples the balls (neighbors="auto"); these are smaller than its bound, so
    # it is the exact regional CCH up to the rounding of -log P, and --neighbors all is it
    settings = resolve_cch_settings(points, neighbors="auto")
    expected = sampled_regional_cch_saliency(points, k, settings=settings, neighbors=AUTO_NEIGHBORS)
    np.testing.assert_allclose(expected, exact, rtol=0, atol=1e-12 * exact.max())
    np.testing.assert_array_equal(saliency_details(points, faces, neighbors="all").saliency, exact)
    result = saliency_details(points, faces)
    np.testing.assert_array_equal(result.saliency, expected)
    np.testing.assert_array_equal(result.curvature, k)
    assert result.method == "cch" and result.curvature_method == "auto"
    assert result.parameters == {"radius": pytest.approx(0.04 * diagonal), "bins": bins_for(len(points)),
                                 "quantization": "uniform", "spread": 0.5, "neighbors": AUTO_NEIGHBORS}  # fmt: skip
    np.testing.assert_array_equal(
        saliency(points, faces, spread=0.0, quantization="clipped", neighbors="all"),
        regional_cch_saliency(points, k, bins=bins_for(len(points)), quantization="clipped", spread=0.0),
    )
    assert (result.radius, result.bins, result.quantization) == tuple(result.parameters.values())[:3]
    assert set(result.timings) == {"curvature", "saliency"} and min(result.timings.values()) >= 0
    assert result.saliency.min() > 0.0 and result.saliency.max() > result.saliency.min()


def test_lee_equals_the_kernel(sphere):
    points, faces = sphere
    h = mean_curvature(points, faces, method="cotangent")
    result = saliency_details(points, faces, method="lee", curvature="cotangent", scales=(2, 3))
    np.testing.assert_array_equal(result.saliency, lee_saliency(points, h, scales=(2, 3)))
    assert result.curvature_method == "cotangent" and result.radius is None
    assert result.parameters["scales"] == (2, 3)
    assert result.parameters["eps"] == pytest.approx(0.003 * np.linalg.norm(np.ptp(points, axis=0)))


def test_path_surface_trimesh_and_arrays_agree():
    trimesh = pytest.importorskip("trimesh")
    surface = read(COW)
    from_arrays = saliency(surface.points, surface.faces)
    np.testing.assert_array_equal(saliency(COW), from_arrays)
    np.testing.assert_array_equal(saliency(str(COW)), from_arrays)
    np.testing.assert_array_equal(saliency(surface), from_arrays)
    mesh = trimesh.Trimesh(surface.points, surface.faces, process=False)
    np.testing.assert_array_equal(saliency(mesh), from_arrays)
    # faces given beside a Surface (here a point cloud) are used: the mesh-only estimator runs
    cloud = Surface(surface.points)
    with pytest.raises(ValueError, match="angle_defect"):
        saliency(cloud, curvature="angle_defect")
    np.testing.assert_array_equal(
        saliency(cloud, surface.faces, curvature="angle_defect"),
        saliency(surface.points, surface.faces, curvature="angle_defect"),
    )


def test_given_curvature_is_used_as_is(sphere):
    points, faces = sphere
    values = np.linspace(-1.0, 1.0, len(points))
    result = saliency_details(points, faces, curvature=values, radius=0.5, bins=8, neighbors="all")
    assert result.curvature_method == "given"
    np.testing.assert_array_equal(result.curvature, values)
    np.testing.assert_array_equal(result.saliency, regional_cch_saliency(points, values, radius=0.5, bins=8))
    paper = saliency_details(points, faces, method="cch-paper", curvature=values, radius=0.5, bins=8)
    np.testing.assert_array_equal(paper.saliency, cch_paper_saliency(points, values, radius=0.5, bins=8))


def test_empty_faces_mean_a_point_cloud(sphere):
    points, faces = sphere
    p, f = as_geometry(points, np.zeros((0, 3), dtype=int))
    assert f is None and p.shape == points.shape
    np.testing.assert_array_equal(saliency(points, np.zeros((0, 3), dtype=int)), saliency(points))


def test_top_level_names_are_the_pipeline():
    assert cchsal.saliency is saliency and cchsal.saliency_details is saliency_details


# --------------------------------------------------------------------------- raise paths


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (dict(method="nope"), ValueError, r"method must be one of 'cch', 'cch-paper', 'lee'.*got 'nope'"),
        (dict(eps=0.1), TypeError, r"method 'cch' takes radius, radius_fraction.*got 'eps'"),
        (dict(method="lee", radius=0.1), TypeError, r"method 'lee' takes eps, scales; got 'radius'"),
        (dict(radius=0.1, radius_fraction=0.1), ValueError, "give radius or radius_fraction, not both"),
        (dict(radius_fraction=0.0), ValueError, "radius_fraction must be a finite number > 0; got 0.0"),
        (dict(radius_fraction="big"), TypeError, "radius_fraction must be a positive number; got str"),
        (dict(radius=-1.0), ValueError, "radius"),
        (dict(bins=0), ValueError, "bins"),
        (dict(quantization="log"), ValueError, "quantization must be one of"),
        (dict(curvature="cotangent"), ValueError, r"CCH saliency uses gaussian curvature: .*got 'cotangent'"),
        (dict(method="lee", curvature="angle_defect"), ValueError,
         r"Lee saliency uses mean curvature: curvature must be one of 'auto', 'cotangent', 'quadric'"),
        (dict(curvature=np.zeros(5)), ValueError, r"curvature must have shape \(162,\)"),
        (dict(curvature=np.full(162, np.nan)), ValueError, "curvature has 162 NaN"),
        (dict(method="lee", eps=-1.0), ValueError, "eps must be a finite number > 0"),
    ],
)  # fmt: skip
def test_bad_options_raise(sphere, kwargs, error, match):
    points, faces = sphere
    with pytest.raises(error, match=match):
        saliency(points, faces, **kwargs)


@pytest.mark.parametrize(
    ("points", "faces", "error", "match"),
    [
        (np.zeros((4, 2)), None, ValueError, r"points must have shape \(n, 3\); got \(4, 2\)"),
        (np.array([[0.0, 0, np.nan]] * 4), None, ValueError, "NaN or infinite"),
        ([["a", "b", "c"]], None, TypeError, "points must be an"),
        (np.eye(3), [[0, 1, 3]], ValueError, r"faces index vertices in \[0, 3\)"),
        (np.eye(3), [[0.5, 1, 2]], TypeError, "faces must hold integer vertex indices"),
        (np.ones((10, 3)), None, ValueError, "all points are equal, so the default radius"),
    ],
)  # fmt: skip
def test_bad_geometry_raises(points, faces, error, match):
    with pytest.raises(error, match=match):
        saliency(points, faces)


def test_lee_all_points_equal_raises():
    with pytest.raises(ValueError, match="all points are equal"):
        saliency(np.ones((10, 3)), method="lee", curvature=np.zeros(10))


def test_missing_file_raises_input_error(tmp_path):
    with pytest.raises(InputError, match="no-such.obj"):
        saliency(tmp_path / "no-such.obj")


def _constant(points, faces=None, *, level=1.0):
    return SaliencyResult(np.full(len(points), level), None, "constant", None, {"level": level})


def test_a_new_row_is_one_function(sphere, monkeypatch):
    points, faces = sphere
    monkeypatch.setitem(METHODS, "constant", Method("constant", _constant, "every point the same"))
    assert METHODS["constant"].options == ("level",)
    np.testing.assert_array_equal(saliency(points, method="constant", level=2.0), np.full(len(points), 2.0))
    with pytest.raises(ValueError, match="method 'constant' uses no curvature; got curvature='quadric'"):
        saliency(points, method="constant", curvature="quadric")
    with pytest.raises(TypeError, match="method 'constant' takes level; got 'bins'"):
        saliency(points, method="constant", bins=3)


def test_needs_faces_refuses_a_point_cloud(sphere, monkeypatch):
    points, faces = sphere
    monkeypatch.setitem(METHODS, "meshy", Method("meshy", _constant, "mesh only", needs_faces=True))
    assert saliency(points, faces, method="meshy").shape == (len(points),)
    with pytest.raises(ValueError, match="method 'meshy' needs a triangle mesh; got a point cloud"):
        saliency(points, method="meshy")


def test_curvature_values_rejects_a_bad_kind(sphere):
    points, faces = sphere
    with pytest.raises(ValueError, match="kind must be one of 'gaussian', 'mean'"):
        methods.curvature_values(points, faces, "auto", kind="principal")
    with pytest.raises(ValueError, match="method must be one of"):
        methods.get("absent")


# --------------------------------------------------------------------------- the table is read everywhere


def test_every_row_has_the_shared_signature():
    for name, row in METHODS.items():
        assert row.name == name and row.summary
        import inspect

        parameters = list(inspect.signature(row.function).parameters.values())
        assert [p.name for p in parameters[:2]] == ["points", "faces"] and parameters[1].default is None
        assert all(p.kind is p.KEYWORD_ONLY for p in parameters[2:])
        if row.curvature is not None:
            assert "curvature" in [p.name for p in parameters] and row.curvature_methods
        assert row.function.__doc__ and "Raises" in row.function.__doc__


def test_cli_method_choices_are_the_table():
    from cchsal.cli import build_parser

    parser = build_parser()
    for command in ("saliency", "sample", "render"):
        args = parser.parse_args([command, "x.obj", "-o", "y.ply", "--keep", "0.1"] if command == "sample"
                                 else [command, "x.obj", "-o", "y.ply"])  # fmt: skip
        assert args.method == "cch"
    sub = next(a for a in parser._actions if a.dest == "command").choices
    for command in ("saliency", "sample", "render"):
        method = next(a for a in sub[command]._actions if a.dest == "method")
        assert tuple(method.choices) == tuple(METHODS)


def test_readme_and_docstring_list_every_method():
    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("## Saliency methods") :]
    for name, row in METHODS.items():
        assert re.search(rf"^\| `{re.escape(name)}` \|", table, flags=re.M), name
    for name in METHODS:
        assert f"``{name!r}``" in saliency.__doc__


# --------------------------------------------------------------------------- raise paths, every input form


def _forms(points, faces, tmp_path):
    """The same mesh as a path, a Surface, a trimesh object and arrays."""
    trimesh = pytest.importorskip("trimesh")
    path = tmp_path / "mesh.ply"
    cchsal.write_ply(path, points, faces)
    return {
        "path": ((path,), {}),
        "str": ((str(path),), {}),
        "surface": ((Surface(points, faces),), {}),
        "trimesh": ((trimesh.Trimesh(points, faces, process=False),), {}),
        "arrays": ((points, faces), {}),
    }


@pytest.mark.parametrize("form", ["path", "str", "surface", "trimesh", "arrays"])
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (dict(method="nope"), ValueError, "method must be one of"),
        (dict(bins=3, eps=0.1), TypeError, r"method 'cch' takes radius, .*got 'eps'"),
        (dict(radius=0.0), ValueError, "radius must be a finite number > 0; got 0.0"),
        (dict(radius_fraction=-1.0), ValueError, "radius_fraction must be a finite number > 0"),
        (dict(radius=1.0, radius_fraction=0.1), ValueError, "give radius or radius_fraction, not both"),
        (dict(bins=0), ValueError, "bins must be an integer >= 1; got 0"),
        (dict(bins=2.5), TypeError, "bins must be an integer; got float"),
        (dict(quantization="log"), ValueError, "quantization must be one of 'uniform', 'clipped'; got 'log'"),
        (dict(spread=-0.5), ValueError, "spread must be a finite number >= 0; got -0.5"),
        (dict(method="cch-paper", spread=0.5), TypeError, r"method 'cch-paper' takes .*got 'spread'"),
        (dict(method="lee", eps=0.0), ValueError, "eps must be a finite number > 0; got 0.0"),
        (dict(method="lee", curvature="angle_defect"), ValueError, "Lee saliency uses mean curvature"),
        (dict(curvature="nope"), ValueError, "CCH saliency uses gaussian curvature"),
    ],
)  # fmt: skip
def test_bad_options_raise_before_any_curvature_for_every_input_form(
    sphere, tmp_path, monkeypatch, form, kwargs, error, match
):
    args, extra = _forms(*sphere, tmp_path)[form]
    if "curvature" not in kwargs:  # a bad option is refused before the (slow) curvature runs
        def no_curvature(*_, **__):
            raise AssertionError("the curvature ran before the options were checked")

        monkeypatch.setattr(methods, "curvature_values", no_curvature)
    with pytest.raises(error, match=match):
        saliency(*args, **extra, **kwargs)


@pytest.mark.parametrize("form", ["path", "surface", "trimesh", "arrays"])
def test_degenerate_geometry_raises_for_every_input_form(tmp_path, form):
    points = np.ones((12, 3))  # all points equal: no relative radius
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    if form == "path":
        np.savetxt(tmp_path / "same.xyz", points)
        args = (tmp_path / "same.xyz",)
    elif form == "surface":
        args = (Surface(points),)
    elif form == "trimesh":
        trimesh = pytest.importorskip("trimesh")
        args = (trimesh.Trimesh(points, faces, process=False),)
    else:
        args = (points,)
    with pytest.raises(ValueError, match="all points are equal"):
        saliency(*args, curvature=np.zeros(12))


def test_bad_files_raise_input_error_naming_the_file(tmp_path):
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    with pytest.raises(InputError, match=r"bad\.obj: 1 face\(s\) refer to vertices that do not exist"):
        saliency(tmp_path / "bad.obj")
    (tmp_path / "bad.xyz").write_text("0 0 nan\n1 0 0\n")
    with pytest.raises(InputError, match=r"bad\.xyz: 1 point has NaN or infinite coordinates"):
        saliency(str(tmp_path / "bad.xyz"))
    with pytest.raises(InputError, match=r"bad\.docx: "):
        saliency(tmp_path / "bad.docx")


def test_trimesh_with_bad_vertices_raises():
    trimesh = pytest.importorskip("trimesh")
    points, faces = sphere_mesh(1.0, subdivisions=1)
    points[3] = np.nan
    with pytest.raises(ValueError, match="NaN or infinite"):
        saliency(trimesh.Trimesh(points, faces, process=False))

    class Mesh:  # anything with trimesh's two attributes
        vertices = sphere_mesh(1.0, subdivisions=1)[0]
        faces = np.array([[0, 1, 42]])

    with pytest.raises(ValueError, match=r"faces index vertices in \[0, 42\)"):
        saliency(Mesh())


def test_a_surface_refuses_bad_geometry_when_it_is_made():
    with pytest.raises(ValueError, match=r"faces index vertices in \[0, 3\)"):
        Surface(np.eye(3), np.array([[0, 1, 3]]))
    with pytest.raises(ValueError, match="attribute 'quality' must hold one row per point"):
        Surface(np.eye(3), None, {"quality": np.zeros(2)})
