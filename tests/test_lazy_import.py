"""``import soie`` and the command line's parser load no numerical library before it is used.

A ``soie`` command that refuses its input, or prints its help, should answer at once: the
public names of :mod:`soie` are imported on first use, and no command's ``register`` imports
an experiment. Each check runs in a fresh interpreter, so nothing this process imported counts.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import types
from pathlib import Path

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


@pytest.mark.parametrize(
    "module",
    [
        "soie.display.process",
        "soie.device.lsl_outlets",  # the screen's process streams its flips from here
        "soie.device.rig_child",
    ],
)
def test_the_screen_and_simulated_device_processes_load_no_table_or_scipy_library(
    module: str,
) -> None:
    # The participant's screen (a process per session) and the loopback rig's simulated
    # device read and write fixed-size records: they should not wait on pandas, pyarrow
    # or scipy to start.
    loaded = _modules(f"import {module}")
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
    probe = f"import {package}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    loaded = {m for m in json.loads(out.splitlines()[-1]) if m.split(".")[0] in ("soie", "numpy")}
    parents = {".".join(package.split(".")[:i]) for i in range(1, package.count(".") + 2)}
    assert loaded == parents | {"soie._lazy"}, sorted(loaded - parents)


def test_typed_imports_reads_only_the_type_checking_block() -> None:
    from soie._lazy import typed_imports

    src = (
        "from typing import TYPE_CHECKING\n"
        "import numpy\n"
        "from soie.cost import exact_cost\n"
        "if TYPE_CHECKING:\n"
        "    from soie.sim.dyad import DyadParams, simulate_dyad as sim\n"
        "    from soie.params import (\n"
        "        SOIEParams,\n"
        "    )\n"
        "    import soie.model\n"
        "if not TYPE_CHECKING:\n"
        "    from soie.moments import propagate\n"
    )
    assert typed_imports(src) == {
        "DyadParams": "soie.sim.dyad",
        "sim": "soie.sim.dyad",
        "SOIEParams": "soie.params",
    }


def test_help_and_a_refused_flag_load_no_heavy_library() -> None:
    code = (
        "import contextlib, io\n"
        "from soie.cli import main\n"
        "def code(argv):\n"
        "    with contextlib.redirect_stdout(io.StringIO()), "
        "contextlib.redirect_stderr(io.StringIO()):\n"
        "        try:\n"
        "            return main(argv)\n"
        "        except SystemExit as exc:\n"
        "            return exc.code\n"
        "assert code(['--help']) == 0\n"
        "assert code(['claims', '--reading', 'nope']) == 2\n"
        "assert code(['reproduce', '--workers', '0']) == 2\n"
    )
    loaded = _modules(code)
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


def test_a_submodule_not_yet_imported_is_an_attribute_of_its_package() -> None:
    code = "import soie\nprint(soie.params.paper_defaults().cost.dt_s, soie.sim.dyad.__name__)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.split() == ["0.01", "soie.sim.dyad"]


def test_a_broken_defining_module_shows_its_own_error(tmp_path: Path) -> None:
    # hasattr() inside ``from pk import f`` would turn the module's AttributeError into a
    # bare "cannot import name"; the lazy package re-raises it as an ImportError that says it.
    pk = tmp_path / "pk"
    pk.mkdir()
    (pk / "__init__.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "from soie._lazy import attach\n"
        "if TYPE_CHECKING:\n"
        "    from pk.mod import f\n"
        "__getattr__, __dir__ = attach(__name__)\n"
    )
    (pk / "mod.py").write_text("import os\nX = os.no_such_attr\ndef f(): pass\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    p = subprocess.run(
        [sys.executable, "-c", "from pk import f"], capture_output=True, text=True, env=env
    )
    assert p.returncode == 1
    assert "no_such_attr" in p.stderr and "importing pk.mod for pk.f failed" in p.stderr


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


def test_probing_for_a_name_never_runs_a_program_nor_raises() -> None:
    # ``soie.__main__`` is the command line: a hasattr() probe must not run it.
    code = (
        "import soie, soie.display\n"
        "print(hasattr(soie, '__main__'), hasattr(soie.display, '__main__'),"
        " hasattr(soie, 'a.b'), hasattr(soie, 'no_such_module'))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.split() == ["False"] * 4


def test_soie_imports_from_a_zip_archive(tmp_path: Path) -> None:
    # zipimport gives the packages' source through its loader (a zipapp, a frozen bundle).
    import zipfile

    src = Path(soie.__file__).parent
    archive = tmp_path / "soie.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for f in src.rglob("*.py"):
            z.write(f, Path("soie") / f.relative_to(src))
    code = "import soie, soie.sim\nprint(soie.__file__, soie.paper_defaults().cost.dt_s)"
    out = subprocess.run(
        [sys.executable, "-I", "-c", f"import sys; sys.path.insert(0, {str(archive)!r})\n{code}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-800:]
    path, dt = out.stdout.split()
    assert "soie.zip" in path and dt == "0.01"
