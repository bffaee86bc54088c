"""The package's public surface: verbs at the top level, modules named by what they hold."""

import importlib

import pytest

import cchsal


@pytest.mark.parametrize(
    ("verb", "module"),
    [("simplify", "simplification"), ("metro", "distance"), ("register", "registration"),
     ("render", "rendering"), ("sample_by_saliency", "sampling"), ("saliency", "pipeline"),
     ("keypoints", "keypoint_detection"), ("coarse_register", "keypoint_detection")],
)  # fmt: skip
def test_verbs_are_the_functions_of_their_modules(verb, module):
    function = getattr(cchsal, verb)
    assert callable(function) and not isinstance(function, type(cchsal))
    assert function is getattr(importlib.import_module(f"cchsal.{module}"), verb)
    assert verb in cchsal.__all__


@pytest.mark.parametrize(("old", "new"), [("simplify", "simplification"), ("metro", "distance"),
                                          ("register", "registration"), ("render", "rendering"),
                                          ("keypoints", "keypoint_detection")])  # fmt: skip
def test_old_module_paths_still_import(old, new):
    old_module = importlib.import_module(f"cchsal.{old}")
    assert old_module is importlib.import_module(f"cchsal.{new}")
    # `from cchsal.<old> import <verb>` of older code, and the package attribute stays the verb
    assert getattr(old_module, old) is getattr(cchsal, old)
    assert callable(getattr(cchsal, old))


def test_sampling_is_reexported_where_it_used_to_live():
    from cchsal import registration, sampling

    assert registration.sample_by_saliency is sampling.sample_by_saliency


def test_every_public_name_exists():
    for name in cchsal.__all__:
        assert hasattr(cchsal, name), name


def test_weight_mode_defaults_are_named_once():
    import inspect

    from cchsal import defaults

    mode = inspect.signature(cchsal.saliency_weights).parameters["mode"].default
    assert mode == defaults.QEM_WEIGHT_MODE_LIBRARY == "paper"
    from cchsal.cli import build_parser

    args = build_parser().parse_args(["simplify", "x.obj", "-o", "y.ply", "--faces", "10"])
    assert args.weight_mode == defaults.QEM_WEIGHT_MODE_CLI != defaults.QEM_WEIGHT_MODE_LIBRARY


def test_keypoint_helpers_import_from_the_old_and_the_new_module():
    from cchsal.keypoint_detection import local_maxima
    from cchsal.keypoints import CoarseResult, local_maxima as old_local_maxima

    assert old_local_maxima is local_maxima and CoarseResult is cchsal.CoarseResult
    assert cchsal.keypoint_detection.point_spacing is cchsal.point_spacing


def test_the_cli_is_a_package_with_one_entry_point():
    import tomllib
    from pathlib import Path

    import cchsal.__main__  # noqa: F401  (python -m cchsal)
    from cchsal import cli

    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert project["project"]["scripts"]["cchsal"] == "cchsal.cli:main"
    assert cli.main is cchsal.__main__.main
    parser = cli.build_parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    assert len(commands) == len(cli.COMMANDS) == 13
    for name, sub in commands.items():  # every command's --help has an example
        assert "cchsal " in (sub.epilog or ""), name


def test_defaults_that_differ_on_purpose_are_both_named():
    import inspect

    from cchsal import defaults, evaluate, keypoint_detection
    from cchsal.cli import build_parser

    def default(function, name):
        return inspect.signature(function).parameters[name].default

    assert default(cchsal.register, "init") is defaults.REGISTRATION_INIT_LIBRARY is None
    assert default(cchsal.simplify, "weights") is defaults.SIMPLIFY_WEIGHTS_LIBRARY is None
    assert default(cchsal.render, "scalar") is defaults.RENDER_SCALAR_LIBRARY is None
    parser = build_parser()
    assert parser.parse_args(["register", "a.ply", "b.ply"]).init == defaults.REGISTRATION_INIT_CLI == "keypoints"
    simplify = parser.parse_args(["simplify", "a.obj", "-o", "b.ply", "--faces", "9"])
    assert simplify.weights == defaults.SIMPLIFY_WEIGHTS_CLI == defaults.DEFAULT_METHOD
    assert parser.parse_args(["render", "a.obj", "-o", "b.png"]).scalar == defaults.RENDER_SCALAR_CLI
    # and the defaults the two share live once
    assert keypoint_detection.NMS_RADIUS_SPACINGS is defaults.NMS_RADIUS_SPACINGS
    assert evaluate.DEFAULT_TOP is defaults.EVALUATE_TOP
    assert parser.parse_args(["evaluate", "s.npy", "g.npy"]).top == defaults.EVALUATE_TOP
    assert default(cchsal.saliency, "method") == parser.parse_args(["saliency", "a.obj"]).method == defaults.DEFAULT_METHOD


def test_every_top_level_function_has_a_raises_section():
    import inspect

    functions = [name for name in cchsal.__all__ if inspect.isfunction(getattr(cchsal, name))]
    assert len(functions) > 30
    missing = [name for name in functions if "\n    Raises\n    ------\n" not in (getattr(cchsal, name).__doc__ or "")]
    assert not missing, missing
