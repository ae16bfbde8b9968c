"""Every public object of soie has a docstring and documents its parameters (numpydoc).

In the spirit of python-control's docstring test. For every module under ``soie`` that
defines ``__all__`` (``soie.cli.*`` command modules and private ``_`` modules left out),
every function and class named in ``__all__``, and every public method and property of
those classes:

- has a docstring of its own (a dataclass's generated ``Name(field=...)`` does not count);
- documents each parameter of its signature (``self``/``cls``, ``*args`` and ``**kwargs``
  excepted) in a numpydoc ``Parameters`` (or ``Other Parameters``) section, and documents
  no parameter that the signature does not have; a function without parameters may have
  a one-line docstring;
- a class documents its constructor's parameters in the class (or ``__init__``)
  docstring; a dataclass or named tuple lists its public fields in an ``Attributes``
  section.

An object re-exported by a package (``soie.optimal_impedance``) is checked once, under the
module that defines it. ``test_units_and_shapes`` (slow) only reports: float and array
parameters whose name carries no unit and whose description names neither a unit nor a
shape.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import inspect
import pkgutil
import re
import types
import warnings
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import Any

import pytest

import soie

docscrape = pytest.importorskip(
    "numpydoc.docscrape",
    reason="numpydoc is not installed: pip install numpydoc (the docs extra) to check docstrings",
)

# numpydoc's ClassDoc fills an empty Attributes section with the class's properties when
# show_class_members is on: off, so that only what the docstring says counts.
_NUMPYDOC_CONFIG = {"show_class_members": False}


def _module_names() -> list[str]:
    """soie and its public submodules, without the command-line command modules."""
    names = ["soie"]
    for info in pkgutil.walk_packages(soie.__path__, "soie.", onerror=lambda _name: None):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts[1:]):
            continue  # private modules, __main__
        if parts[1] == "cli" and len(parts) > 2:
            continue  # soie.cli.*_commands: argparse glue, documented by --help
        names.append(info.name)
    return sorted(names)


def _modules_with_all() -> list[Any]:
    """Modules that define __all__; a module that fails to import is kept, to fail."""
    out: list[Any] = []
    for name in _module_names():
        try:
            module = importlib.import_module(name)
        except Exception:  # reported by the test itself, with its traceback
            out.append(name)
            continue
        if hasattr(module, "__all__"):
            out.append(name)
    return out


MODULES = _modules_with_all()
_MODULE_SET = set(_module_names())


# ------------------------------------------------------------- reading docstrings


def _own_doc(obj: Any) -> str | None:
    """The docstring written for ``obj`` itself (not inherited, not generated)."""
    if inspect.isclass(obj):
        doc = obj.__dict__.get("__doc__")
        generated = f"{obj.__name__}("
        if doc and (dataclasses.is_dataclass(obj) or _is_namedtuple(obj)):
            if doc.startswith(generated):
                return None
        if doc and issubclass(obj, enum.Enum) and doc.strip() == "An enumeration.":
            return None
        return doc if doc and doc.strip() else None
    doc = getattr(obj, "__doc__", None)
    return doc if doc and doc.strip() else None


def _is_namedtuple(cls: type) -> bool:
    return issubclass(cls, tuple) and hasattr(cls, "_fields")


def _names(entries: list[Any]) -> set[str]:
    """Parameter names of numpydoc entries (``a, b : float`` documents a and b)."""
    out = set()
    for entry in entries:
        for name in entry.name.split(","):
            name = name.strip().lstrip("*")
            if name:
                out.add(name)
    return out


def _parse(kind: Callable[..., Any], obj: Any, where: str, problems: list[str]) -> Any:
    """numpydoc's parse of ``obj``'s docstring, its complaints added to ``problems``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            doc = kind(obj, config=_NUMPYDOC_CONFIG)
        except Exception as exc:
            problems.append(f"{where}: docstring is not valid numpydoc ({exc})")
            return None
    for w in caught:
        problems.append(f"{where}: numpydoc: {str(w.message).splitlines()[0]}")
    return doc


def _signature_params(func: Any) -> tuple[list[str], bool] | None:
    """Named parameters of ``func`` (self/cls, *args, **kwargs excepted) and whether it
    takes ``**kwargs``; None when it has no signature."""
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return None
    names = []
    var_kw = False
    for p in sig.parameters.values():
        if p.kind is p.VAR_KEYWORD:
            var_kw = True
        elif p.kind is not p.VAR_POSITIONAL and p.name not in ("self", "cls"):
            names.append(p.name)
    return names, var_kw


def _compare(
    where: str, params: list[str], var_kw: bool, documented: set[str], section: str
) -> list[str]:
    problems = []
    missing = [p for p in params if p not in documented]
    if missing:
        if documented:
            problems.append(f"{where}: {', '.join(missing)} not documented in {section}")
        else:
            problems.append(f"{where}: no {section} section (for {', '.join(missing)})")
    extra = sorted(documented - set(params))
    if extra and not var_kw:
        problems.append(f"{where}: {section} documents {', '.join(extra)}, not in the signature")
    return problems


# ----------------------------------------------------------------------------- checks


def _check_function(func: Any, where: str) -> list[str]:
    if not _own_doc(func):
        return [f"{where}: no docstring"]
    sig = _signature_params(func)
    if sig is None or not sig[0]:
        return []  # no parameters: a one-line docstring is enough
    params, var_kw = sig
    problems: list[str] = []
    doc = _parse(docscrape.FunctionDoc, func, where, problems)
    if doc is None:
        return problems
    documented = _names(doc["Parameters"]) | _names(doc["Other Parameters"])
    return problems + _compare(where, params, var_kw, documented, "Parameters")


def _check_class(cls: type, where: str) -> list[str]:
    if not _own_doc(cls):
        problems = [f"{where}: no docstring"]
    else:
        problems = []
        doc = _parse(docscrape.ClassDoc, cls, where, problems)
        if doc is not None:
            if dataclasses.is_dataclass(cls) or _is_namedtuple(cls):
                problems += _check_fields(cls, doc, where)
            elif not issubclass(cls, enum.Enum | BaseException):
                problems += _check_constructor(cls, doc, where)
    for name, member in vars(cls).items():
        if name.startswith("_") or isinstance(member, types.MemberDescriptorType):
            continue  # private, or a __slots__ attribute (documented with the class)
        mwhere = f"{where}.{name}"
        if _overrides_external(cls, name):
            # An override of a method of a base class outside soie (argparse, say): the
            # base documents its parameters; an inherited docstring is enough.
            if not inspect.getdoc(getattr(cls, name)):
                problems.append(f"{mwhere}: no docstring")
        elif isinstance(member, staticmethod | classmethod):
            problems += _check_function(member.__func__, mwhere)
        elif inspect.isfunction(member):
            problems += _check_function(member, mwhere)
        elif isinstance(member, property) or inspect.isdatadescriptor(member):
            if not (getattr(member, "__doc__", None) or "").strip():
                problems.append(f"{mwhere}: no docstring")
    return problems


def _is_soie(cls: type) -> bool:
    return cls.__module__ == "soie" or cls.__module__.startswith("soie.")


def _overrides_external(cls: type, name: str) -> bool:
    """True when ``name`` is also defined by a base class from outside soie."""
    return any(name in vars(base) for base in cls.__mro__[1:] if not _is_soie(base))


def _check_fields(cls: type, doc: Any, where: str) -> list[str]:
    if dataclasses.is_dataclass(cls):
        fields = [f.name for f in dataclasses.fields(cls)]
    else:
        fields = list(cls._fields)  # type: ignore[attr-defined]
    fields = [f for f in fields if not f.startswith("_")]
    documented = _names(doc["Attributes"])
    problems = []
    missing = [f for f in fields if f not in documented]
    if missing:
        if documented:
            problems.append(f"{where}: field(s) {', '.join(missing)} not in Attributes")
        else:
            problems.append(f"{where}: no Attributes section (for {', '.join(missing)})")
    stale = sorted(n for n in documented if n not in fields and not hasattr(cls, n))
    if stale:
        problems.append(f"{where}: Attributes lists {', '.join(stale)}, not a field or attribute")
    return problems


def _check_constructor(cls: type, doc: Any, where: str) -> list[str]:
    # The constructor's parameters belong to the class that defines __init__ (or
    # __new__); one inherited from outside soie (argparse, say) is documented there.
    owner = next((c for c in cls.__mro__ if "__init__" in vars(c) or "__new__" in vars(c)), object)
    if not _is_soie(owner):
        return []
    sig = _signature_params(cls)
    if sig is None or not sig[0]:
        return []
    params, var_kw = sig
    documented = _names(doc["Parameters"]) | _names(doc["Other Parameters"])
    problems: list[str] = []
    init = cls.__dict__.get("__init__")
    if init is not None and _own_doc(init):
        idoc = _parse(docscrape.FunctionDoc, init, f"{where}.__init__", problems)
        if idoc is not None:
            documented |= _names(idoc["Parameters"]) | _names(idoc["Other Parameters"])
    return problems + _compare(where, params, var_kw, documented, "Parameters")


def _public_objects(module: ModuleType) -> Iterator[tuple[str, Any]]:
    """(qualified name, object) for the functions and classes of ``module.__all__`` that
    this module is the place to check (it defines them, or re-exports them from a module
    that is private or does not list them)."""
    for name in module.__all__:
        obj = getattr(module, name, None)
        if obj is None or not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue
        home = getattr(obj, "__module__", module.__name__)
        if home != module.__name__:
            try:
                defining = importlib.import_module(home)
            except ImportError:
                defining = None
            public_home = home in _MODULE_SET and name in getattr(defining, "__all__", ())
            if public_home:
                continue  # checked where it is defined
        yield f"{module.__name__}.{name}", obj


@pytest.mark.parametrize("module_name", MODULES)
def test_docstrings(module_name: str) -> None:
    module = importlib.import_module(module_name)
    problems = []
    for where, obj in _public_objects(module):
        if inspect.isclass(obj):
            problems += _check_class(obj, where)
        else:
            problems += _check_function(obj, where)
    assert not problems, f"{len(problems)} docstring problem(s):\n" + "\n".join(problems)


def test_modules_were_found() -> None:
    # A broken walk would make every other test here pass vacuously.
    assert {"soie", "soie.params", "soie.optimize", "soie.analysis.metrics"} <= set(MODULES)


# ------------------------------------------------------------------- units and shapes

_UNIT_SUFFIX = re.compile(
    r"_(deg|rad|s|s2|ms|us|ns|hz|nm|nms|kgm2|mm|mv|db|mib|pct|percent|per_\w+"
    r"|probability|fraction|ratio)$",
    re.I,
)
_NUMERIC_TYPE = re.compile(r"\b(float|ndarray|array_like|array|arraylike)\b", re.I)
_UNIT_OR_SHAPE = re.compile(
    r"""
      \bshape\b | \(\s*[\w*.]+\s*,  | \bbroadcast | \bsame\s+(shape|units?)\b
    | \bunits?\b | \bdimensionless\b | \bunit-?(less|free)\b
    | \b(deg|degrees?|rad|radians?|ms|seconds?|hz|nm|nms|kg|mv|mm|db|dB|j)\b
    | (?<![\w'])s\b | \b\d*\s*%
    | [a-z0-9^]+\s*/\s*[a-z]+ | \b1\s*/ | \bper\b
    | \b(ratio|fraction|probability|p-value|correlation|count|level|tolerance)\b
    """,
    re.I | re.X,
)


def _unit_free_entries(where: str, entries: list[Any]) -> Iterator[str]:
    for entry in entries:
        text = " ".join([entry.type, *entry.desc])
        if not _NUMERIC_TYPE.search(entry.type):
            continue
        names = [n.strip().lstrip("*") for n in entry.name.split(",") if n.strip()]
        bare = [n for n in names if not _UNIT_SUFFIX.search(n)]
        if bare and not _UNIT_OR_SHAPE.search(text):
            yield f"{where}: {', '.join(bare)} ({entry.type})"


def _documented_entries(obj: Any, where: str) -> Iterator[tuple[str, list[Any]]]:
    ignore: list[str] = []
    if inspect.isclass(obj):
        doc = _parse(docscrape.ClassDoc, obj, where, ignore)
        if doc is not None:
            yield where, [*doc["Parameters"], *doc["Attributes"]]
        for name, member in vars(obj).items():
            if name.startswith("_"):
                continue
            if isinstance(member, staticmethod | classmethod):
                member = member.__func__
            if inspect.isfunction(member):
                mdoc = _parse(docscrape.FunctionDoc, member, f"{where}.{name}", ignore)
                if mdoc is not None:
                    yield f"{where}.{name}", list(mdoc["Parameters"])
    else:
        doc = _parse(docscrape.FunctionDoc, obj, where, ignore)
        if doc is not None:
            yield where, list(doc["Parameters"])


@pytest.mark.slow
def test_units_and_shapes() -> None:
    """Report (never fail) numeric parameters documented without a unit or a shape."""
    report = []
    for module_name in MODULES:
        try:
            module = importlib.import_module(module_name)
        except Exception:
            continue  # test_docstrings reports it
        for where, obj in _public_objects(module):
            for owner, entries in _documented_entries(obj, where):
                report.extend(_unit_free_entries(owner, entries))
    if report:
        text = (
            f"{len(report)} float/array parameter(s) with no unit in the name and neither "
            "a unit nor a shape in the description:\n" + "\n".join(report)
        )
        print(text)
        warnings.warn(text, UserWarning, stacklevel=1)
