"""Packages whose public names are imported on first use (PEP 562).

A package's ``__init__`` imports its public names under ``if TYPE_CHECKING:`` (what mypy
and a reader see) and calls :func:`attach`, which reads those imports from the package's
source and performs each on first use: so ``import soie.session``, or a ``soie`` command
that only prints its help or refuses its input, does not pay for scipy, pandas and numba
(about 1.5 s) before it needs them.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import sys
import types
from collections.abc import Callable
from typing import Any

__all__ = ["LazyPackage", "attach", "typed_imports"]


class LazyPackage(types.ModuleType):
    """A package's module type: a public name keeps its value over a submodule's.

    Importing a submodule binds it on its package, where it would hide a public function of
    the same name (the module ``soie.impedance_map`` and the function
    ``soie.impedance_map``); the public name is kept, as an eager ``from ... import`` did.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and name in self.__dict__.get("_LAZY", {}):
            return
        super().__setattr__(name, value)


def typed_imports(source: str) -> dict[str, str]:
    """The names a module imports under ``if TYPE_CHECKING:``, each with its module.

    Parameters
    ----------
    source : str
        The module's source code.

    Returns
    -------
    dict of str to str
        Name (as bound, after ``as``) -> the full dotted name of the module it comes from.
    """
    tree = ast.parse(source)
    return {
        alias.asname or alias.name: str(node.module)
        for block in tree.body
        if isinstance(block, ast.If) and ast.unparse(block.test) == "TYPE_CHECKING"
        for node in block.body
        if isinstance(node, ast.ImportFrom) and node.level == 0
        for alias in node.names
    }


def attach(package: str) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose names load on first use.

    Parameters
    ----------
    package : str
        The package's ``__name__``; its ``__init__`` imports the public names under
        ``if TYPE_CHECKING:`` (absolute imports), read by :func:`typed_imports`.

    Returns
    -------
    getattr : callable
        ``__getattr__(name)``: the name's object, imported from its module and then kept in
        the package; a submodule of that name otherwise; :class:`AttributeError` for
        neither. An :class:`AttributeError` raised while the defining module is imported
        comes out as :class:`ImportError` (``from package import name`` would hide it).
    dir : callable
        ``__dir__()``: the package's own names and the listed ones.
    """
    module = sys.modules[package]
    spec = module.__spec__
    loader: Any = getattr(spec, "loader", None)
    # The loader's source: a plain file, or a file inside a zip archive (zipimport).
    get_source = getattr(loader, "get_source", None)
    source = get_source(package) if get_source is not None else None
    if source is None:
        raise ImportError(
            f"{package} needs its Python source to list its names: install soie from a "
            "wheel or a source tree, not as compiled files alone"
        )
    names = typed_imports(source)
    module.__dict__["_LAZY"] = names

    def __getattr__(name: str) -> Any:
        origin = names.get(name)
        if origin is None:
            # A submodule not imported yet (``import soie; soie.params``), as an eager
            # ``__init__`` that imported it made available; never ``__main__`` (it runs a
            # program) nor a dotted name, and a failed import reads as a missing attribute
            # (hasattr() probes must not raise).
            missing = AttributeError(f"module {package!r} has no attribute {name!r}")
            if name.startswith("__") or "." in name:
                raise missing
            try:
                if importlib.util.find_spec(f"{package}.{name}") is None:
                    raise missing
                return importlib.import_module(f"{package}.{name}")
            except ImportError as exc:
                raise missing from exc
        try:
            defining = importlib.import_module(origin)
        except AttributeError as exc:
            # hasattr() (which ``from package import name`` uses) would swallow it and
            # leave only "cannot import name"; the defining module's own error is shown.
            raise ImportError(f"importing {origin} for {package}.{name} failed: {exc}") from exc
        value = getattr(defining, name)
        module.__dict__[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*module.__dict__, *names})

    module.__class__ = LazyPackage
    return __getattr__, __dir__
