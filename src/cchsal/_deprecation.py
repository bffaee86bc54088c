"""Deprecated names: each warns (``DeprecationWarning``) where it is used and is removed in :data:`REMOVAL`.

Every alias of the package is a row of :data:`ALIASES` (old name -> new name), which
docs/design.md and CHANGELOG.md list and ``tests/test_api.py`` checks: each warns, and
nothing inside the package or its tests uses one.
"""

from __future__ import annotations

import importlib
import sys
import types
import warnings

#: The release that removes the aliases.
REMOVAL = "0.4"

#: Old name -> new name, for every deprecated alias (filled by the modules that keep one).
ALIASES: dict[str, str] = {}


def warn(old: str, new: str, *, stacklevel: int = 3) -> None:
    """The one deprecation message: ``old`` is deprecated, use ``new``."""
    warnings.warn(
        f"{old} is deprecated and will be removed in cchsal {REMOVAL}; use {new}", DeprecationWarning,
        stacklevel=stacklevel,
    )  # fmt: skip


def module_getattr(module: str, aliases: dict):
    """A module ``__getattr__`` that resolves ``aliases`` (old attribute -> new dotted name) with a warning."""
    for old, new in aliases.items():
        ALIASES[f"{module}.{old}"] = new

    def __getattr__(name):
        if name in aliases:
            new = aliases[name]
            warn(f"{module}.{name}", new)
            owner, _, attribute = new.rpartition(".")
            return getattr(importlib.import_module(owner), attribute)
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__


class AliasModule(types.ModuleType):
    """A former module name kept in ``sys.modules``: every attribute read warns and comes from ``target``."""

    def __init__(self, name: str, target: str):
        super().__init__(name, f"Deprecated alias of :mod:`{target}`.")
        self.__dict__["_target"] = target
        ALIASES[f"module {name}"] = f"module {target}"

    def __getattr__(self, attribute):
        if attribute.startswith("__") and attribute.endswith("__"):
            raise AttributeError(attribute)
        target = self.__dict__["_target"]
        warn(f"the module {self.__name__}", f"{target} ({self.__name__}.{attribute} is {target}.{attribute})")
        return getattr(importlib.import_module(target), attribute)


def alias_modules(package: str, aliases: dict) -> None:
    """Register ``package.old`` -> ``package.new`` module aliases that warn on use."""
    for old, new in aliases.items():
        sys.modules.setdefault(f"{package}.{old}", AliasModule(f"{package}.{old}", f"{package}.{new}"))
