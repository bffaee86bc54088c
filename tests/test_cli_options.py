"""Every command checks every option before it reads the input's geometry (red-team class 4),
and says what is wrong in the command line's words, in one line (class 5).

The readers are replaced by one that raises an exception no handler catches: a command
that reads before it has checked its options fails the test instead of answering late
(``render --cmap notacmap`` used to compute the whole saliency first).
"""

import re

import pytest

import cchsal.data
from cchsal.cli import main

COW = str(cchsal.data.path("cow.obj"))


class GeometryRead(BaseException):
    """Raised by the stand-in readers; BaseException, so that no handler of the CLI catches it."""


@pytest.fixture
def no_geometry(monkeypatch):
    import cchsal.evaluate
    import cchsal.io.formats as formats
    import cchsal.tiling.engine as engine
    import cchsal.tiling.files as files

    def refuse(*_, **__):
        raise GeometryRead("the input was read before the options were checked")

    for suffix in list(formats._READERS):
        monkeypatch.setitem(formats._READERS, suffix, refuse)
    for module in (engine, files):
        monkeypatch.setattr(module, "open_source", refuse)
    monkeypatch.setattr(cchsal.evaluate, "load_values", refuse)


def _cases(tmp):
    out = f"{tmp}/o.ply"
    ply, npy, png = out, f"{tmp}/o.npy", f"{tmp}/o.png"
    return [
        # saliency, in memory and tiled
        (["saliency", COW, "-o", ply, "--radius", "-1"], "--radius must be a finite number > 0"),
        (["saliency", COW, "-o", ply, "--radius-frac", "nan"], "--radius-frac must be a finite number > 0"),
        (["saliency", COW, "-o", ply, "--spread", "-1"], "--spread must be a finite number >= 0"),
        (["saliency", COW, "-o", ply, "--method", "lee", "--spread", "1"], "--spread applies to --method cch"),
        (["saliency", COW, "-o", ply, "--method", "lee", "--curvature", "angle_defect"], "--curvature"),
        (["saliency", COW, "-o", npy, "--tiles", "2", "--radius", "0"], "--radius must be a finite number > 0"),
        (["saliency", COW, "-o", npy, "--tiles", "2", "--workers", "0"], "--workers must be an integer >= 1"),
        (["saliency", COW, "-o", npy, "--workers", "1000"], "--workers=1000 local workers on"),
        (["saliency", COW, "-o", npy, "--tiles", "2", "--work-dir", f"{tmp}/none"], "--work-dir .*does not exist"),
        (["saliency", COW, "-o", npy, "--tiles", "2", "--work-dir", COW], "--work-dir .*is not a folder"),
        (["saliency", COW, "-o", ply, "--tiles", "2"], "tiled saliency writes .las, .laz or .npy"),
        (["saliency", COW, "-o", npy, "--scheduler", "bogus"], "--scheduler bogus: expected an address like tcp://host"),
        (["saliency", COW, "-o", ply, "--method", "lee", "--neighbors", "8"], "--neighbors applies to --method cch"),
        (["saliency", COW, "-o", npy, "--tiles", "2", "--method", "cch-paper", "--neighbors", "8"],
         "--neighbors applies to --method cch"),
        # info
        (["info", COW, "--radius", "-1"], "--radius must be a finite number > 0"),
        (["info", COW, "--radius-frac", "0"], "--radius-frac must be a finite number > 0"),
        # sample
        (["sample", COW, "-o", ply, "--keep", "150%"], r"--keep must be in \(0, 1\]; got 1.5"),
        (["sample", COW, "-o", ply, "--keep", "10%", "--seed", "-1"], "--seed must be a seed >= 0"),
        (["sample", COW, "-o", ply, "--keep", "10%", "--radius", "inf"], "--radius must be a finite number > 0"),
        # simplify
        (["simplify", COW, "-o", ply, "--faces", "0"], "--faces must be an integer >= 1"),
        (["simplify", COW, "-o", ply, "--faces", "10", "--cap", "0.5"], "--cap must be >= 1"),
        (["simplify", COW, "-o", ply, "--faces", "10", "--max-normal-turn", "100"], r"--max-normal-turn must be in \(0, 90\]"),
        (["simplify", COW, "-o", ply, "--faces", "10", "--weights", f"{tmp}/w.npy"], "--weights .*no such file"),
        (["simplify", COW, "-o", ply, "--faces", "10", "--weights", "lee", "--curvature", "angle_defect"],
         "--curvature must be one of 'auto', 'cotangent', 'quadric' for method 'lee'"),
        # metro
        (["metro", COW, COW, "--samples", "0"], "--samples must be an integer >= 1"),
        (["metro", COW, COW, "--seed", "-1"], "--seed must be a seed >= 0"),
        # keypoints
        (["keypoints", COW, "-o", npy, "--count", "0"], "--count must be an integer >= 1"),
        (["keypoints", COW, "-o", npy, "--fraction", "2"], r"--fraction must be in \(0, 1\]"),
        (["keypoints", COW, "-o", npy, "--radius", "-1"], "--radius must be a finite number > 0"),
        (["keypoints", COW, "-o", npy, "--threshold", "nan"], "--threshold must be finite"),
        (["keypoints", COW, "-o", npy, "--smoothing", "-1"], "--smoothing must be a finite number > 0"),
        # register
        (["register", COW, COW, "--max-distance", "-1"], "--max-distance must be a finite number > 0"),
        (["register", COW, COW, "--max-distance", "nan"], "--max-distance must be a finite number > 0"),
        # render
        (["render", COW, "-o", png, "--cmap", "notacmap"], "--cmap .*notacmap"),
        (["render", COW, "-o", png, "--size", "10x10"], "--size width must be an integer >= 16"),
        (["render", COW, "-o", png, "--size", "99999x800"], "--size width must be at most 8192"),
        (["render", COW, "-o", png, "--scalar", f"{tmp}/s.npy"], "--scalar .*no such file"),
        # evaluate
        (["evaluate", npy, npy, "--top", "0"], r"--top must be in \(0, 1\)"),
        (["evaluate", npy, npy, "--top", "2"], r"--top must be in \(0, 1\)"),
        (["evaluate", npy, npy, "--mask", f"{tmp}/m.npy"], "--mask .*no such file"),
        (["evaluate", npy, npy, "--on", "faces"], "--on needs a mesh"),
        (["evaluate", npy, npy, "--mesh", f"{tmp}/none.ply"], "--mesh .*no such file"),
        # experiments
        (["experiment", "registration", "--trials", "0", "--out", f"{tmp}/r"], "--trials must be an integer >= 1"),
        (["experiment", "simplification", "--targets", "0", "--out", f"{tmp}/s"], "--targets"),
        (["experiment", "registration", "--seed", "-1", "--out", f"{tmp}/r"], "--seed must be a seed >= 0"),
        (["experiment", "simplification", "--seed", "-1", "--out", f"{tmp}/s"], "--seed must be a seed >= 0"),
        (["experiment", "methods", "--out", COW], "--out .*not a folder"),
        (["reproduce", "--out", COW], "--out .*not a folder"),
        (["demo", "-o", f"{tmp}/d.jpg"], "unsupported output extension"),
    ]


def test_every_command_checks_its_options_before_reading(no_geometry, capsys, tmp_path):
    (tmp_path / "o.npy").write_bytes(b"")  # evaluate's inputs exist (their content is never read)
    failures = []
    for argv, message in _cases(tmp_path):
        try:
            code = main(argv)
        except GeometryRead:
            code = "read the input first"
        err = capsys.readouterr().err
        if code != 1 or not re.search(message, err) or err.count("\n") != 1 or not err.startswith("cchsal: error: "):
            failures.append((" ".join(argv[:1] + argv[2:]), code, err.strip()))
    assert not failures, "\n".join(map(str, failures))
    assert not any(p.name.startswith("o.") and p.stat().st_size for p in tmp_path.iterdir())


def test_every_command_is_covered():
    from cchsal.cli import build_parser

    commands = build_parser()._subparsers._group_actions[0].choices
    covered = {argv[0] for argv, _ in _cases("/tmp")}
    # a command none of whose options takes a value has nothing to check (compile: --all, --quiet)
    valueless = {name for name, sub in commands.items()
                 if all(action.nargs == 0 for action in sub._actions if action.option_strings)}  # fmt: skip
    assert "compile" in valueless
    assert set(commands) - covered <= valueless, set(commands) - covered - valueless


#: Names the library uses for its arguments, never the command line's (class 5).
LIBRARY_WORDS = re.compile(
    r"target_faces|radius_fraction|max_normal_turn|\brng\b|ground_truth_points|max_correspondence_distance|n_workers"
    r"|work_dir|start_percentile|alpha_percentile|n_faces|method='|File exists|about 0 min|^usage:", re.MULTILINE
)


def test_option_messages_use_the_command_lines_words(no_geometry, capsys, tmp_path):
    (tmp_path / "o.npy").write_bytes(b"")
    for argv, _ in _cases(tmp_path):
        try:
            main(argv)
        except GeometryRead:
            continue
        err = capsys.readouterr().err.replace(str(tmp_path), "TMP").replace(COW, "COW")
        assert not LIBRARY_WORDS.search(err), (argv, err)


USAGE_ERRORS = [
    (["simplify", COW, "-o", "x.ply", "--faces", "ten"], "--faces: expected an integer; got 'ten'", "simplify"),
    (["simplify", COW], "required but not given: -o/--output, --faces", "simplify"),
    (["saliency", COW, "--method", "nope"], "--method: unknown value 'nope'; choose from 'cch'", "saliency"),
    (["saliency", COW, "--radius", "1", "--radius-frac", "0.1"], "--radius-frac: cannot be given with --radius", "saliency"),
    (["saliency", COW, "--radius"], "--radius: expected a value after it", "saliency"),
    (["saliency", COW, "--bogus"], "unknown option or extra value: --bogus", "saliency"),
    (["render", COW, "-o", "x.png", "--size", "10"], "--size: expected WIDTHxHEIGHT", "render"),
    (["keypoints", COW, "-o", "k.npy", "--count", "3", "--fraction", "1%"], "cannot be given with --count", "keypoints"),
    (["metro", COW], "required but not given: B", "metro"),
    (["register", COW, COW, "--init", "magic"], "--init: unknown value 'magic'", "register"),
    (["evaluate", "s.npy"], "required but not given: ground_truth", "evaluate"),
    (["experiment", "registration", "--fractions"], "--fractions: expected one or more values", "experiment registration"),
    (["experiment", "nope"], "unknown command 'nope'", "experiment"),
    (["reproduce", "--only", "fig99"], "--only: unknown value 'fig99'", "reproduce"),
    (["info"], "required but not given: input", "info"),
    (["demo", "--bogus"], "unknown option or extra value: --bogus", "demo"),
    (["sample", COW, "-o", "x.ply", "--keep", "ten"], "--keep: expected a fraction like 0.1", "sample"),
    (["nope"], "unknown command 'nope'", ""),
]  # fmt: skip


@pytest.mark.parametrize("argv, message, command", USAGE_ERRORS, ids=[" ".join(c[0][:1] + c[0][2:3]) for c in USAGE_ERRORS])
def test_usage_errors_are_one_line(argv, message, command, capsys):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("cchsal: error: ") and "usage:" not in err, err
    assert message in err, err
    assert f"(see 'cchsal {command} --help')".replace("  ", " ") in err.replace("cchsal  ", "cchsal "), err


NEGATIVE_LOOKING = [
    (["sample", COW, "-o", "x.ply", "--keep", "-5%"], r"--keep must be in \(0, 1\]; got -0.05"),
    (["saliency", COW, "--radius", "-1e3"], r"--radius must be a finite number > 0; got -1000.0"),
    (["saliency", COW, "--radius-frac", "-.5"], r"--radius-frac must be a finite number > 0; got -0.5"),
    (["keypoints", COW, "-o", "k.npy", "--threshold", "-inf"], r"--threshold must be finite"),
    (["metro", COW, COW, "--seed", "-3"], r"--seed must be a seed >= 0; got -3"),
    (["simplify", COW, "-o", "x.ply", "--faces", "-5"], r"--faces must be an integer >= 1; got -5"),
]  # fmt: skip


@pytest.mark.parametrize("argv, message", NEGATIVE_LOOKING, ids=[c[0][0] for c in NEGATIVE_LOOKING])
def test_values_that_look_negative_reach_the_check(argv, message, no_geometry, capsys):
    """``--keep -5%`` said "expected one argument": argparse took the value for an option."""
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert re.search(message, err) and err.count("\n") == 1, err


def test_a_value_that_is_an_option_is_not_swallowed(capsys):
    with pytest.raises(SystemExit):
        main(["saliency", COW, "--radius", "--quiet"])
    assert "--radius: expected a value after it" in capsys.readouterr().err


def test_library_advice_is_given_in_the_command_lines_words(tmp_path, capsys, monkeypatch):
    import numpy as np

    cloud = tmp_path / "cloud.xyz"
    rng = np.random.default_rng(0)
    np.savetxt(cloud, rng.normal(size=(300, 3)))
    assert main(["saliency", str(cloud), "-o", str(tmp_path / "s.npy"), "--curvature", "angle_defect"]) == 1
    err = capsys.readouterr().err
    assert "--curvature angle_defect needs a triangle mesh" in err and "use --curvature quadric" in err, err

    np.save(tmp_path / "a.npy", np.ones(10))
    np.save(tmp_path / "b.npy", np.ones(12))
    assert main(["evaluate", str(tmp_path / "a.npy"), str(tmp_path / "b.npy")]) == 1
    err = capsys.readouterr().err
    assert "give --mesh MESH" in err and "ground_truth_points" not in err, err

    monkeypatch.setenv("CCHSAL_MAX_PAIRS", "1000")
    assert main(["info", str(cloud), "--radius-frac", "0.5"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("cchsal: error: --radius-frac 0.5") and "under a second" in err, err
    assert "0 min" not in err and "radius_fraction" not in err, err


def test_the_curvature_help_says_what_auto_does(capsys):
    with pytest.raises(SystemExit):
        main(["saliency", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default auto: the quadric fit, on meshes and point clouds alike" in text


def test_a_library_warning_names_the_options(tmp_path, capsys):
    from cchsal.io import write
    from cchsal.synthetic import sphere_mesh

    mesh = tmp_path / "sphere.ply"
    write(mesh, *sphere_mesh(1.0, subdivisions=2))
    assert main(["simplify", str(mesh), "-o", str(tmp_path / "s.obj"), "--faces", "4", "--weights", "none",
                 "--max-normal-turn", "1", "--quiet"]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert err.startswith("cchsal: warning: simplify stopped at") and "above --faces 4" in err, err
    assert "--max-normal-turn 1 degrees" in err and not LIBRARY_WORDS.search(err), err
