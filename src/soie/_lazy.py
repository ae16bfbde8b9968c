"""Packages whose public names are imported on first use (PEP 562).

A package's ``__init__`` lists its names and their modules, and imports nothing else: so
``import soie.session`` or a ``soie`` command that only prints its help or refuses its input
does not pay for scipy, pandas and numba (about 1.5 s) before it needs them.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types
from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = ["LazyPackage", "attach"]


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


def attach(
    package: str, where: Mapping[str, Sequence[str]]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose names load on first use.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    where : mapping of str to sequence of str
        Each defining module (a full dotted name) and the public names taken from it.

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
    names = {name: origin for origin, listed in where.items() for name in listed}
    module.__dict__["_LAZY"] = names

    def __getattr__(name: str) -> Any:
        origin = names.get(name)
        if origin is None:
            # A submodule not imported yet (``import soie; soie.params``), as an eager
            # ``__init__`` that imported it made available.
            if importlib.util.find_spec(f"{package}.{name}") is None:
                raise AttributeError(f"module {package!r} has no attribute {name!r}")
            return importlib.import_module(f"{package}.{name}")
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
