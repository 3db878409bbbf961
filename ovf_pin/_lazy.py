"""Module attributes imported on first access: one table per package ``__init__``."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(
    package: str,
    table: Mapping[str, tuple[str, ...]],
    namespace: Mapping[str, Any],
    *,
    submodules: bool,
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package's module ``__getattr__`` and ``__dir__`` for the names of ``table``.

    Args:
        package: The package's ``__name__``.
        table: Module -> the public names it defines, each imported on first access.
        namespace: The package's ``globals()`` (what ``__dir__`` lists besides the table).
        submodules: Also give a submodule as an attribute (``ovf_pin.study`` after
            ``import ovf_pin``).

    Returns:
        (``__getattr__``, ``__dir__``) to assign in the package.
    """
    home = {name: module for module, names in table.items() for name in names}

    def __getattr__(name: str) -> Any:
        if name in home:
            return getattr(importlib.import_module(home[name]), name)
        if submodules and not name.startswith("__"):
            try:
                return importlib.import_module(f"{package}.{name}")
            except ModuleNotFoundError as exc:
                if exc.name != f"{package}.{name}":
                    raise
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted({*namespace, *home})

    return __getattr__, __dir__
