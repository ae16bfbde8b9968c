"""``import soie`` and the command line's parser load no numerical library before it is used.

A ``soie`` command that refuses its input, or prints its help, should answer at once: the
public names of :mod:`soie` are imported on first use, and no command's ``register`` imports
an experiment. Each check runs in a fresh interpreter, so nothing this process imported counts.
"""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
import types

import pytest

import soie

HEAVY = ("scipy", "pandas", "matplotlib", "numba", "statsmodels", "pyarrow")


def _modules(code: str) -> set[str]:
    """The top-level packages in ``sys.modules`` after ``code`` runs in a fresh interpreter."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    return {m.split(".")[0] for m in json.loads(out.splitlines()[-1])}


def test_import_soie_loads_no_numerical_library() -> None:
    loaded = _modules("import soie")
    assert not loaded & {"numpy", *HEAVY}, sorted(loaded & {"numpy", *HEAVY})


def test_the_parser_of_every_command_loads_no_heavy_library() -> None:
    loaded = _modules("from soie.cli import build_parser\nbuild_parser()")
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


LAZY = (
    "soie",
    "soie.analysis",
    "soie.beyond",
    "soie.control",
    "soie.display",
    "soie.experiments",
    "soie.fit",
    "soie.report",
    "soie.session",
    "soie.sim",
)


@pytest.mark.parametrize("package", LAZY)
def test_every_public_name_resolves_to_its_modules_object(package: str) -> None:
    pkg = importlib.import_module(package)
    lazy = pkg._LAZY
    assert set(pkg.__all__) - {"__version__"} == set(lazy)
    for name, where in lazy.items():
        assert getattr(pkg, name) is getattr(importlib.import_module(where), name), name
    assert set(pkg.__all__) <= set(dir(pkg))


@pytest.mark.parametrize("package", LAZY)
def test_a_lazy_package_imports_none_of_its_modules(package: str) -> None:
    loaded = _modules(f"import {package}")
    assert not loaded & {"numpy", *HEAVY}, sorted(loaded & {"numpy", *HEAVY})


def test_an_unknown_name_is_an_attribute_error() -> None:
    try:
        soie.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("soie.no_such_name did not raise")


def test_the_public_names_are_what_a_fresh_import_gives() -> None:
    code = "import soie\nprint(soie.optimal_impedance(soie.paper_defaults()).lambda_)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert float(out.stdout) == soie.optimal_impedance(soie.paper_defaults()).lambda_


def test_the_function_impedance_map_keeps_its_name_over_its_module() -> None:
    # Importing a submodule binds it on its package; soie.impedance_map is the function.
    code = "import soie.impedance_map\nimport soie\nprint(callable(soie.impedance_map))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip() == "True"
    import soie.impedance_map

    assert not isinstance(soie.impedance_map, types.ModuleType)
