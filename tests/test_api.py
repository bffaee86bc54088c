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
def test_old_module_paths_still_import_and_warn(old, new):
    old_module = importlib.import_module(f"cchsal.{old}")
    # `from cchsal.<old> import <verb>` of older code warns, and the package attribute stays the verb
    with pytest.warns(DeprecationWarning, match=f"the module cchsal.{old} is deprecated.*use cchsal.{new}"):
        assert getattr(old_module, old) is getattr(cchsal, old)
    assert callable(getattr(cchsal, old))


@pytest.mark.parametrize(
    ("old", "new"),
    [
        (lambda: getattr(cchsal, "cch_saliency"), lambda: cchsal.cch_paper_saliency),
        (lambda: importlib.import_module("cchsal.cch").cch_saliency, lambda: cchsal.cch_paper_saliency),
        (lambda: importlib.import_module("cchsal.methods").cch, lambda: cchsal.methods.cch_method),
        (lambda: importlib.import_module("cchsal.methods").lee, lambda: cchsal.methods.lee_method),
        (lambda: importlib.import_module("cchsal.baselines.surface_variation").surface_variation,
         lambda: cchsal.baselines.surface_variation_by_scale),
    ],
)  # fmt: skip
def test_deprecated_names_warn_and_are_the_new_ones(old, new):
    with pytest.warns(DeprecationWarning, match="is deprecated and will be removed in cchsal"):
        assert old() is new()


def test_every_alias_is_listed_for_removal():
    from pathlib import Path

    from cchsal._deprecation import ALIASES, REMOVAL

    importlib.import_module("cchsal.baselines.surface_variation")
    design = (Path(__file__).parent.parent / "docs" / "design.md").read_text()
    changelog = (Path(__file__).parent.parent / "CHANGELOG.md").read_text()
    assert len(ALIASES) >= 15 and f"removed in {REMOVAL}" in design
    for old in ALIASES:
        listed = old.removeprefix("module ").removeprefix("cchsal.")
        assert f"`{listed}`" in design and f"`{listed}`" in changelog, old


def test_the_former_keypoints_argument_order_warns():
    import numpy as np

    points, field = np.random.default_rng(0).random((300, 3)), np.random.default_rng(1).random(300)
    with pytest.warns(DeprecationWarning, match=r"keypoints\(points, saliency\) is deprecated"):
        old = cchsal.keypoints(points, field, count=5)
    assert np.array_equal(old, cchsal.keypoints(points, None, field, count=5))


def test_no_alias_is_used_inside_the_package_or_its_tests():
    """An AST scan: no import of a former name, no attribute read of one (the tests that check
    that an alias warns reach it through importlib, as above)."""
    import ast
    from pathlib import Path

    from cchsal._deprecation import ALIASES

    old_modules = {old.removeprefix("module ") for old in ALIASES if old.startswith("module ")}
    old_names = {tuple(old.rsplit(".", 1)) for old in ALIASES if not old.startswith(("module ", "keypoints("))}
    root = Path(__file__).parent.parent
    found = []
    for path in [*(root / "src" / "cchsal").rglob("*.py"), *(root / "tests").glob("*.py"), *(root / "benchmarks").glob("*.py")]:
        tree = ast.parse(path.read_text())
        expected = set()  # the lines under `with pytest.warns(DeprecationWarning, ...)` use one on purpose
        for node in ast.walk(tree):
            if isinstance(node, ast.With) and any(
                isinstance(item.context_expr, ast.Call) and getattr(item.context_expr.func, "attr", "") == "warns"
                for item in node.items
            ):
                expected.update(range(node.lineno, node.end_lineno + 1))
        for node in ast.walk(tree):
            if getattr(node, "lineno", 0) in expected:
                continue
            if isinstance(node, ast.ImportFrom) and node.module:
                if node.module in old_modules:
                    found.append(f"{path.name}:{node.lineno}: from {node.module}")
                found.extend(f"{path.name}:{node.lineno}: {node.module}.{a.name}" for a in node.names
                             if (node.module, a.name) in old_names)  # fmt: skip
            elif isinstance(node, ast.Import):
                found.extend(f"{path.name}:{node.lineno}: import {a.name}" for a in node.names if a.name in old_modules)
            elif isinstance(node, ast.Attribute):
                chain, value = [node.attr], node.value
                while isinstance(value, ast.Attribute):
                    chain.append(value.attr)
                    value = value.value
                if isinstance(value, ast.Name):
                    dotted = ".".join([value.id, *reversed(chain)])
                    found.extend(f"{path.name}:{node.lineno}: {dotted}" for module, name in old_names
                                 if dotted == f"{module}.{name}" or dotted == f"{module.rsplit('.', 1)[-1]}.{name}")  # fmt: skip
    assert not found, found


def test_no_cchsal_import_inside_a_function_and_no_cycle():
    """docs/design.md, "Layout": every import of a cchsal module at the top of its module."""
    import ast
    import subprocess
    import sys
    from pathlib import Path

    root = Path(cchsal.__file__).parent
    inside = []
    for path in root.rglob("*.py"):
        for function in ast.walk(ast.parse(path.read_text())):
            if isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(function):
                    module = getattr(node, "module", None) or ""
                    names = [a.name for a in getattr(node, "names", [])] if isinstance(node, ast.Import) else []
                    if (isinstance(node, ast.ImportFrom) and (module.startswith("cchsal") or node.level)) or any(
                        name.startswith("cchsal") for name in names
                    ):
                        inside.append(f"{path.relative_to(root)}:{node.lineno}")
    assert not inside, inside
    # each module imports alone, first in a fresh interpreter (a cycle fails one of them)
    modules = sorted(".".join(("cchsal", *p.relative_to(root).with_suffix("").parts)).removesuffix(".__init__")
                     for p in root.rglob("*.py") if p.name != "__main__.py")  # fmt: skip
    script = "import importlib, sys\nfor m in sys.argv[1:]:\n    importlib.import_module(m)"
    for module in modules[::8] + ["cchsal.cli", "cchsal.registration", "cchsal.tiling.engine"]:
        subprocess.run([sys.executable, "-c", script, module], check=True)
    assert len(modules) >= 80


def test_method_names_follow_one_rule():
    """docs/design.md, "Names": row function = key in snake case + _method; an array-level
    function spelled <key in snake case>_saliency computes that key's method."""
    from cchsal.baselines import __all__ as baseline_names
    from cchsal.methods import METHODS

    snake = {key: key.replace("-", "_") for key in METHODS}
    for key, row in METHODS.items():
        assert row.function.__name__ == f"{snake[key]}_method" and row.function.__module__ == "cchsal.methods"
        module, _, name = row.computes.rpartition(".")
        assert callable(getattr(importlib.import_module(module), name)), row.computes
    array_functions = {name: f"cchsal.{name}" for name in cchsal.__all__ if name.endswith("_saliency")}
    array_functions.update({name: f"cchsal.baselines.{name}" for name in baseline_names if name.endswith("_saliency")})
    for name in array_functions:
        key = next((k for k, v in snake.items() if f"{v}_saliency" == name), None)
        if key is not None:
            assert METHODS[key].computes.rsplit(".", 1)[-1] == name, name
    for module in ("cch", "lee", "regional", "baselines", "curvature"):  # no row function shares a module's name
        assert module not in vars(cchsal.methods)


def test_sampling_is_reexported_where_it_used_to_live():
    from cchsal import registration, sampling

    assert registration.sample_by_saliency is sampling.sample_by_saliency


def test_every_public_name_exists():
    for name in cchsal.__all__:
        assert hasattr(cchsal, name), name


def test_the_library_and_the_cli_share_the_weight_mode():
    import inspect

    from cchsal import defaults
    from cchsal.cli import build_parser

    mode = inspect.signature(cchsal.saliency_weights).parameters["mode"].default
    args = build_parser().parse_args(["simplify", "x.obj", "-o", "y.ply", "--faces", "10"])
    assert mode == args.weight_mode == defaults.QEM_WEIGHT_MODE == "rank"


def test_every_default_that_differs_is_a_named_pair_with_one_line_of_reason():
    """docs/design.md, "Defaults": the pairs are the only differences, and the library and the
    CLI read them from cchsal.defaults."""
    import inspect
    from pathlib import Path

    from cchsal import defaults
    from cchsal.cli import build_parser

    source = Path(defaults.__file__).read_text().splitlines()
    pairs = sorted(name[: -len("_LIBRARY")] for name in vars(defaults) if name.endswith("_LIBRARY"))
    assert pairs == ["MAX_NORMAL_TURN", "QEM_PLACEMENT", "REGISTRATION_INIT", "RENDER_CLIM", "RENDER_SCALAR",
                     "SEED", "SIMPLIFY_WEIGHTS"]  # fmt: skip
    for pair in pairs:
        line = next(i for i, text in enumerate(source) if text.startswith(f"{pair}_LIBRARY") or f" {pair}_LIBRARY" in text
                    and not text.startswith("#"))  # fmt: skip
        assert source[line - 1].startswith("#: ") and not source[line - 2].startswith("#:"), pair
    parse = build_parser().parse_args
    library = {
        "render": inspect.signature(cchsal.render).parameters,
        "register": inspect.signature(cchsal.register).parameters,
        "simplify": inspect.signature(cchsal.simplify).parameters,
    }
    assert library["render"]["clim"].default == defaults.RENDER_CLIM_LIBRARY
    assert library["render"]["scalar"].default == defaults.RENDER_SCALAR_LIBRARY
    assert library["register"]["init"].default == defaults.REGISTRATION_INIT_LIBRARY
    assert library["simplify"]["weights"].default == defaults.SIMPLIFY_WEIGHTS_LIBRARY
    assert library["simplify"]["placement"].default == defaults.QEM_PLACEMENT_LIBRARY
    assert parse(["render", "a.obj", "-o", "a.png"]).clim == defaults.RENDER_CLIM_CLI
    assert parse(["render", "a.obj", "-o", "a.png"]).scalar == defaults.RENDER_SCALAR_CLI
    assert parse(["register", "a.ply", "b.ply"]).init == defaults.REGISTRATION_INIT_CLI
    assert parse(["simplify", "a.obj", "-o", "b.ply", "--faces", "10"]).weights == defaults.SIMPLIFY_WEIGHTS_CLI
    assert parse(["sample", "a.obj", "-o", "b.ply", "--keep", "0.1"]).seed == defaults.SEED_CLI


def test_keypoint_helpers_import_from_the_old_module_with_a_warning():
    from cchsal.keypoint_detection import local_maxima

    with pytest.warns(DeprecationWarning, match="the module cchsal.keypoints is deprecated"):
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
