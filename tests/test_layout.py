"""The package layout: which room may import which, private names, cycles, module size.

The rules of issue 10, read from the source of every module under ``src/soie`` with
:mod:`ast` (nothing is imported). They apply to ``src``, not to the tests.

- the core, the root modules of ``soie`` (params, model, moments, montecarlo, cost, methods,
  optimize, impedance_map, parallel, paper, joint, the private ``_validate``, ``_io``,
  ``_errors`` and ``soie/__init__.py`` itself: every module at the root but ``__main__``,
  the entry point that runs the command line) imports nothing from control, sim, device,
  session, experiments, figures, fit, beyond, bench, report, display or cli;
- control imports neither sim nor device; device imports neither session nor experiments;
  display (the participant's screen, below session) imports neither session, experiments
  nor a console;
  sim does not import experiments; analysis imports neither sim nor experiments; fit imports
  none of experiments, session, device, figures, beyond, bench or report; nothing
  below cli (every module but ``soie.cli.*`` and ``soie.__main__``) imports cli;
- no module imports a name starting with ``_`` from another module, nor reads one as an
  attribute of a module it imported (``cost._transition``). Private *modules*
  (``soie._validate``, ``soie._io``, ``soie._errors``, ``soie.cli._flags``, ...) may be
  imported: their names are public;
- no import cycle among modules. Every import statement counts, including the lazy ones
  inside functions and those under ``if TYPE_CHECKING:``. Relative imports are resolved;
  ``from soie.pkg import name`` is an import of the submodule ``soie.pkg.name`` when there
  is one, else of ``soie.pkg`` (its ``__init__``); a package ``__init__`` that imports its
  own submodules has an edge to each;
- no module is over 600 lines, except ``soie/analysis/art.py``: it stays whole because it
  is one method, the Aligned Rank Transform procedure (alignment, ranking and the factorial
  ANOVA of the ranks with its error strata), whose parts only make sense together and are
  checked together against ARTool's published tables; splitting it would scatter one
  algorithm over modules that import each other's internals.

Each failure names the file, the line and the offending import. The checker is also run on
small synthetic packages (``test_checker_*``) with one violation of each rule, so that the
tests above cannot pass vacuously.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: Rooms a core module must not import.
ABOVE_CORE = frozenset(
    {
        "control",
        "sim",
        "device",
        "session",
        "experiments",
        "figures",
        "fit",
        "beyond",
        "bench",
        "report",
        "cli",
        "display",
        "console",
    }
)

#: (room, rooms it must not import), besides the core rule and the cli rule.
ROOM_RULES: dict[str, frozenset[str]] = {
    "control": frozenset({"sim", "device"}),
    "device": frozenset({"session", "experiments"}),
    "sim": frozenset({"experiments"}),
    "analysis": frozenset({"sim", "experiments"}),
    # fit reads data tables and the simulated human's parameters; the experiments use it.
    "fit": frozenset({"experiments", "session", "device", "figures", "beyond", "bench", "report"}),
    # the participant's screen sits below the session: it reads it through soie.data.live
    "display": frozenset({"session", "experiments", "console"}),
    # the experimenter's console sits above the session but reads it only through data/
    # (the live channel, the store, the control channel): it imports none of its internals
    "console": frozenset({"session", "experiments", "display"}),
}

MAX_LINES = 600
#: Modules allowed over MAX_LINES, with the reason (see the module docstring).
LONG_ALLOWED = {"soie.analysis.art": "one method, the ART procedure: cohesive"}

ENTRY_POINT = "__main__"


# --------------------------------------------------------------------------------------------
# reading the package
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Module:
    """One source file: its dotted name, path, whether it is a package ``__init__``."""

    name: str
    path: Path
    is_package: bool
    tree: ast.Module
    n_lines: int


@dataclass(frozen=True)
class Import:
    """One import of `target` (a module) by `source`, of `name` from it (None: the module)."""

    source: str
    target: str
    name: str | None
    line: int
    where: str  # "" at module level, else "in <function>"


def load(src: Path, package: str = "soie") -> dict[str, Module]:
    """Every module of `package` under the folder `src`, by dotted name."""
    modules: dict[str, Module] = {}
    for path in sorted((src / package).rglob("*.py")):
        rel = path.relative_to(src).with_suffix("")
        parts = list(rel.parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        text = path.read_text(encoding="utf-8")
        modules[".".join(parts)] = Module(
            name=".".join(parts),
            path=path,
            is_package=is_package,
            tree=ast.parse(text, filename=str(path)),
            n_lines=len(text.splitlines()),
        )
    return modules


def _resolve(module: Module, level: int, target: str | None) -> str:
    """The absolute module named by ``from <level dots><target> import ...`` in `module`."""
    if level == 0:
        return target or ""
    parts = module.name.split(".")
    package = parts if module.is_package else parts[:-1]
    base = package[: len(package) - (level - 1)]
    return ".".join([*base, target] if target else base)


def _known(name: str, modules: dict[str, Module]) -> str | None:
    """The longest prefix of the dotted `name` that is a module of the package, or None."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in modules:
            return candidate
    return None


def _functions(tree: ast.AST) -> dict[ast.AST, str]:
    """Each node inside a function mapped to the innermost function's name."""
    owner: dict[ast.AST, str] = {}

    def visit(node: ast.AST, where: str) -> None:
        for child in ast.iter_child_nodes(node):
            here = where
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                here = child.name
            if here:
                owner[child] = here
            visit(child, here)

    visit(tree, "")
    return owner


def imports(modules: dict[str, Module]) -> list[Import]:
    """Every import of a module of the package by a module of the package, in source order."""
    out: list[Import] = []
    for module in modules.values():
        owner = _functions(module.tree)
        for node in ast.walk(module.tree):
            where = f"in {owner[node]}()" if node in owner else ""
            if isinstance(node, ast.Import):
                for alias in node.names:
                    target = _known(alias.name, modules)
                    if target is not None:
                        out.append(Import(module.name, target, None, node.lineno, where))
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(module, node.level, node.module)
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    if sub in modules:
                        out.append(Import(module.name, sub, None, node.lineno, where))
                        continue
                    target = _known(base, modules)
                    if target is not None:
                        name = None if alias.name == "*" else alias.name
                        out.append(Import(module.name, target, name, node.lineno, where))
    return sorted(out, key=lambda i: (i.source, i.line, i.target))


def _module_aliases(module: Module, modules: dict[str, Module]) -> dict[str, str]:
    """Local names bound to modules of the package by `module`'s imports (any scope)."""
    aliases: dict[str, str] = {}
    for node in ast.walk(module.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if _known(alias.name, modules) is None:
                    continue
                if alias.asname:
                    aliases[alias.asname] = alias.name
                else:  # ``import soie.a.b`` binds ``soie``
                    top = alias.name.split(".")[0]
                    aliases[top] = top
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, node.level, node.module)
            for alias in node.names:
                if f"{base}.{alias.name}" in modules:
                    aliases[alias.asname or alias.name] = f"{base}.{alias.name}"
    return aliases


def _dotted(node: ast.Attribute) -> list[str] | None:
    """``a.b.c`` as ``["a", "b", "c"]``; None if the chain does not start at a name."""
    parts: list[str] = []
    cur: ast.expr = node
    while isinstance(cur, ast.Attribute):
        parts.append(cur.attr)
        cur = cur.value
    if not isinstance(cur, ast.Name):
        return None
    parts.append(cur.id)
    return parts[::-1]


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _rel(path: Path, src: Path) -> str:
    try:
        return str(path.relative_to(src.parent))
    except ValueError:
        return str(path)


def _at(imp: Import, modules: dict[str, Module], src: Path) -> str:
    where = f" ({imp.where})" if imp.where else ""
    return f"{_rel(modules[imp.source].path, src)}:{imp.line}{where}"


# --------------------------------------------------------------------------------------------
# the rules
# --------------------------------------------------------------------------------------------


def room_of(name: str, modules: dict[str, Module]) -> str:
    """The room of module `name`: ``core`` for the root modules, else its subpackage."""
    parts = name.split(".")
    if len(parts) == 1:
        return "core"  # the package's own __init__
    if len(parts) > 2 or modules[name].is_package:
        return parts[1]
    return ENTRY_POINT if parts[1] == ENTRY_POINT else "core"


def target_room(name: str) -> str:
    """The room an import reaches, by name: ``soie.sim.dyad`` and ``soie.sim`` are ``sim``."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else "core"


def forbidden_rooms(room: str) -> frozenset[str]:
    """The rooms a module of `room` must not import."""
    banned = set(ABOVE_CORE if room == "core" else ROOM_RULES.get(room, frozenset()))
    if room not in ("cli", ENTRY_POINT):
        banned.add("cli")
    return frozenset(banned)


def layer_violations(
    modules: dict[str, Module], imps: Iterable[Import], src: Path, rule: str | None = None
) -> list[str]:
    """Imports that reach a room forbidden to the importer's room (only `rule`'s, if given).

    `rule` is a source room (``"core"``, ``"control"``, ...) or ``"cli"`` for the rule that
    nothing below cli imports cli.
    """
    out: list[str] = []
    for imp in imps:
        room = room_of(imp.source, modules)
        reached = target_room(imp.target)
        if reached not in forbidden_rooms(room):
            continue
        if rule == "cli" and reached != "cli":
            continue
        if rule is not None and rule != "cli" and (room != rule or reached == "cli"):
            continue
        what = f"{imp.target}.{imp.name}" if imp.name else imp.target
        out.append(f"{_at(imp, modules, src)}: {room} module {imp.source} imports {what}")
    return out


def private_violations(modules: dict[str, Module], imps: Iterable[Import], src: Path) -> list[str]:
    """Private names imported from, or read as an attribute of, another module."""
    out: list[str] = []
    for imp in imps:
        if imp.name is not None and _is_private(imp.name) and imp.target != imp.source:
            out.append(
                f"{_at(imp, modules, src)}: {imp.source} imports the private name "
                f"{imp.name} from {imp.target}"
            )
    for module in modules.values():
        aliases = _module_aliases(module, modules)
        if not aliases:
            continue
        for node in ast.walk(module.tree):
            if not isinstance(node, ast.Attribute) or not _is_private(node.attr):
                continue
            parts = _dotted(node)
            if parts is None or parts[0] not in aliases:
                continue
            full = ".".join([aliases[parts[0]], *parts[1:]])
            owner = full.rsplit(".", 1)[0]
            if full in modules:
                continue  # a private module (soie._io), not a private name
            if owner in modules and owner != module.name:
                out.append(
                    f"{_rel(module.path, src)}:{node.lineno}: {module.name} uses the private "
                    f"name {node.attr} of {owner}"
                )
    return sorted(set(out))


def import_cycles(modules: dict[str, Module], imps: Iterable[Import], src: Path) -> list[str]:
    """One message per import cycle (strongly connected set of modules), with its edges."""
    edges: dict[str, dict[str, Import]] = {name: {} for name in modules}
    for imp in imps:
        if imp.target != imp.source:
            edges[imp.source].setdefault(imp.target, imp)

    # Tarjan's strongly connected components, iteratively.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for root in sorted(modules):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges[child]))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        comp.append(top)
                        if top == node:
                            break
                    if len(comp) > 1:
                        components.append(sorted(comp))

    out: list[str] = []
    for comp in sorted(components):
        members = set(comp)
        cycle = _one_cycle(comp[0], members, edges)
        steps = [
            f"{a} -> {b} ({_at(edges[a][b], modules, src)})"
            for a, b in zip(cycle, [*cycle[1:], cycle[0]], strict=True)
        ]
        out.append(f"import cycle among {', '.join(comp)}: " + "; ".join(steps))
    return out


def _one_cycle(start: str, members: set[str], edges: dict[str, dict[str, Import]]) -> list[str]:
    """A shortest cycle through `start` inside one strongly connected component."""
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for node in frontier:
            for child in sorted(edges[node]):
                if child not in members:
                    continue
                if child == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return path[::-1]
                if child not in previous:
                    previous[child] = node
                    nxt.append(child)
        frontier = nxt
    raise AssertionError(f"{start} is in no cycle")  # pragma: no cover


def size_violations(modules: dict[str, Module], src: Path) -> list[str]:
    """Modules over MAX_LINES lines, but the allowed ones."""
    return [
        f"{_rel(m.path, src)}: {m.n_lines} lines (at most {MAX_LINES})"
        for m in modules.values()
        if m.n_lines > MAX_LINES and m.name not in LONG_ALLOWED
    ]


def _fail(found: list[str], rule: str) -> None:
    if found:
        pytest.fail(f"{rule}: {len(found)} violation(s)\n  " + "\n  ".join(found), pytrace=False)


# --------------------------------------------------------------------------------------------
# the rules on src/soie
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def package() -> tuple[dict[str, Module], list[Import]]:
    modules = load(SRC)
    assert "soie" in modules and "soie.cost" in modules, f"no soie package under {SRC}"
    return modules, imports(modules)


@pytest.mark.parametrize("rule", ["core", *ROOM_RULES, "cli"])
def test_rooms_import_only_downwards(package, rule: str) -> None:
    modules, imps = package
    if rule == "cli":
        text = "nothing below cli imports cli"
    else:
        text = f"{rule} imports none of {', '.join(sorted(forbidden_rooms(rule) - {'cli'}))}"
    _fail(layer_violations(modules, imps, SRC, rule), text)


def console_importers(modules: dict[str, Module], imps: Iterable[Import], src: Path) -> list[str]:
    """Imports of the console from anywhere but cli and the console itself."""
    return [
        f"{_at(imp, modules, src)}: {imp.source} imports {imp.target}"
        for imp in imps
        if target_room(imp.target) == "console"
        and room_of(imp.source, modules) not in ("cli", "console")
    ]


def test_only_cli_imports_the_console(package, tmp_path: Path) -> None:
    modules, imps = package
    _fail(console_importers(modules, imps, SRC), "only cli imports the console")
    files = {"session/run.py": "import soie.console.app\n", "console/app.py": ""}
    bad = _write(tmp_path, {**CLEAN, **files, "cli/run.py": "import soie.console.app\n"})
    found = console_importers(bad, imports(bad), tmp_path / "src")
    assert len(found) == 1 and "soie.session.run imports soie.console.app" in found[0]


def test_no_private_name_crosses_a_module(package) -> None:
    modules, imps = package
    _fail(private_violations(modules, imps, SRC), "no module imports another's private name")


def test_no_import_cycle(package) -> None:
    modules, imps = package
    _fail(import_cycles(modules, imps, SRC), "no import cycle among modules")


def test_no_module_over_600_lines(package) -> None:
    modules, _ = package
    _fail(size_violations(modules, SRC), f"no module over {MAX_LINES} lines")


def test_long_module_exceptions_exist(package) -> None:
    modules, _ = package
    assert set(LONG_ALLOWED) <= set(modules), "an allowed long module no longer exists"


# --------------------------------------------------------------------------------------------
# the checker itself, on synthetic packages
# --------------------------------------------------------------------------------------------


def _write(tmp_path: Path, files: dict[str, str]) -> dict[str, Module]:
    """Write `files` (paths relative to the package) under ``tmp_path/src/soie``; load it."""
    for rel, text in files.items():
        path = tmp_path / "src" / "soie" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return load(tmp_path / "src")


#: A package that keeps every rule, with each kind of import the checker resolves.
CLEAN = {
    "__init__.py": "from soie.cost import exact_cost\nfrom soie._errors import InputError\n",
    "__main__.py": "from soie.cli import main\n",
    "_errors.py": "class InputError(ValueError): ...\n",
    "_validate.py": "from soie._errors import InputError\n",
    "cost.py": "from soie import _validate\nfrom soie._validate import finite\n",
    "control/__init__.py": "from soie.control.controller import Controller\n",
    "control/controller.py": "from soie.cost import exact_cost\nfrom . import safety\n",
    "control/safety.py": "from .._validate import finite\nimport soie.cost as cost\nx = cost.y\n",
    "sim/__init__.py": "",
    "sim/dyad.py": "from soie.control import controller\n",
    "cli/__init__.py": "from soie.cli import _flags\n\ndef main():\n    import soie.sim.dyad\n",
    "cli/_flags.py": "from soie.cli._private_helpers import public\n",
    "cli/_private_helpers.py": "public = 1\n",
}


def test_checker_passes_a_clean_package(tmp_path: Path) -> None:
    modules = _write(tmp_path, CLEAN)
    imps = imports(modules)
    assert layer_violations(modules, imps, tmp_path / "src") == []
    assert private_violations(modules, imps, tmp_path / "src") == []
    assert import_cycles(modules, imps, tmp_path / "src") == []
    assert size_violations(modules, tmp_path / "src") == []
    edges = {(i.source, i.target) for i in imps}
    # relative imports, submodule-vs-name, lazy imports, __init__ -> own submodule
    assert ("soie.control.controller", "soie.control.safety") in edges
    assert ("soie.control.safety", "soie._validate") in edges
    assert ("soie.sim.dyad", "soie.control.controller") in edges
    assert ("soie.sim.dyad", "soie.control") not in edges
    assert ("soie.cli", "soie.sim.dyad") in edges
    assert ("soie.control", "soie.control.controller") in edges
    assert ("soie", "soie.cost") in edges
    assert room_of("soie.cost", modules) == "core"
    assert room_of("soie", modules) == "core"
    assert room_of("soie.sim.dyad", modules) == "sim"
    assert room_of("soie.__main__", modules) == ENTRY_POINT


@pytest.mark.parametrize(
    ("rule", "files", "expected"),
    [
        ("core", {"cost.py": "from soie.sim.dyad import x\n"}, "core module soie.cost imports"),
        (
            "core",
            {"moments.py": "def f():\n    from soie.control import c\n"},
            "src/soie/moments.py:2 (in f()): core module soie.moments imports soie.control.c",
        ),
        ("core", {"__init__.py": "from soie.experiments import run\n"}, "core module soie "),
        ("control", {"control/safety.py": "import soie.sim\n"}, "imports soie.sim"),
        ("control", {"control/safety.py": "from ..sim import dyad\n"}, "imports soie.sim.dyad"),
        ("device", {"device/udp.py": "from soie.session import run\n"}, "soie.session.run"),
        ("device", {"device/udp.py": "from soie.experiments import a\n"}, "soie.experiments"),
        ("sim", {"sim/hi5.py": "from soie.experiments.protocol import p\n"}, "protocol.p"),
        ("analysis", {"analysis/art.py": "from soie.sim import dyad\n"}, "soie.sim.dyad"),
        ("analysis", {"analysis/art.py": "import soie.experiments\n"}, "soie.experiments"),
        ("display", {"display/window.py": "from soie.session import run\n"}, "soie.session.run"),
        ("display", {"display/scene.py": "import soie.experiments\n"}, "soie.experiments"),
        (
            "display",
            {
                "display/window.py": "def f():\n    from soie.console import app\n",
                "console/app.py": "",
            },
            "display module soie.display.window imports soie.console.app",
        ),
        ("core", {"rig.py": "from soie.display import scene\n", "display/scene.py": ""}, "scene"),
        ("console", {"console/app.py": "from soie.session import run\n"}, "soie.session.run"),
        ("cli", {"report/html.py": "from soie.cli import main\n"}, "soie.report.html imports"),
        ("cli", {"cost.py": "from soie.cli._flags import public\n"}, "imports soie.cli._flags"),
    ],
)
def test_checker_finds_each_layer_violation(
    tmp_path: Path, rule: str, files: dict[str, str], expected: str
) -> None:
    files = {
        "analysis/__init__.py": "",
        "device/__init__.py": "",
        "report/__init__.py": "",
        **files,
    }
    files.setdefault("experiments/__init__.py", "run = a = 1\n")
    files.setdefault("experiments/protocol.py", "p = 1\n")
    files.setdefault("session/__init__.py", "run = 1\n")
    files.setdefault("sim/hi5.py", "")
    modules = _write(tmp_path, {**CLEAN, **files})
    found = layer_violations(modules, imports(modules), tmp_path / "src", rule)
    assert len(found) == 1 and expected in found[0], found
    # the other rules do not report it
    others = [r for r in ["core", *ROOM_RULES, "cli"] if r != rule]
    for other in others:
        assert layer_violations(modules, imports(modules), tmp_path / "src", other) == [], other


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        ({"sim/dyad.py": "from soie.cost import _transition\n"}, "private name _transition"),
        ({"sim/dyad.py": "from ..cost import _transition\n"}, "from soie.cost"),
        (
            {"sim/dyad.py": "def f():\n    from soie._validate import _check\n"},
            "src/soie/sim/dyad.py:2 (in f()): soie.sim.dyad imports the private name _check",
        ),
        ({"sim/dyad.py": "from soie import cost\ny = cost._transition\n"}, "_transition of"),
        ({"sim/dyad.py": "import soie.cost\ny = soie.cost._t(1)\n"}, "name _t of soie.cost"),
        ({"sim/dyad.py": "import soie.cost as c\n\ndef f():\n    c._t()\n"}, "dyad.py:4"),
        ({"control/__init__.py": "from .controller import _gain\n"}, "private name _gain"),
    ],
)
def test_checker_finds_private_names(tmp_path: Path, files: dict[str, str], expected: str) -> None:
    modules = _write(tmp_path, {**CLEAN, **files})
    found = private_violations(modules, imports(modules), tmp_path / "src")
    assert len(found) == 1 and expected in found[0], found


def test_checker_allows_private_modules_and_dunders(tmp_path: Path) -> None:
    files = {
        "sim/dyad.py": (
            "from soie import _validate, __version__\nimport soie._io\n"
            "x = _validate.finite\ny = soie._io.z\nself_ = None\n"
        ),
        "__init__.py": "__version__ = '0'\n",
        "_io.py": "z = 1\n",
    }
    modules = _write(tmp_path, {**CLEAN, **files})
    assert private_violations(modules, imports(modules), tmp_path / "src") == []


@pytest.mark.parametrize(
    ("files", "members"),
    [
        (  # two modules at module level
            {"cost.py": "from soie.moments import m\n", "moments.py": "from soie.cost import c\n"},
            "soie.cost, soie.moments",
        ),
        (  # a lazy import closes the circle (today's bench and beyond.bench)
            {
                "bench.py": "def run():\n    from soie.beyond.bench import suite\n",
                "beyond/__init__.py": "",
                "beyond/bench.py": "from soie.bench import run\n",
            },
            "soie.bench, soie.beyond.bench",
        ),
        (  # through a package __init__ re-exporting its submodule, relative imports
            {
                "sim/__init__.py": "from .dyad import D\n",
                "sim/dyad.py": "from .hi5 import H\n",
                "sim/hi5.py": "from soie.sim import D\n",
            },
            "soie.sim, soie.sim.dyad, soie.sim.hi5",
        ),
    ],
)
def test_checker_finds_cycles(tmp_path: Path, files: dict[str, str], members: str) -> None:
    modules = _write(tmp_path, {**CLEAN, **files})
    found = import_cycles(modules, imports(modules), tmp_path / "src")
    assert len(found) == 1 and f"import cycle among {members}:" in found[0], found
    assert found[0].count(" -> ") == members.count(",") + 1


def test_checker_finds_long_modules(tmp_path: Path) -> None:
    body = "x = 1\n" * (MAX_LINES + 1)
    modules = _write(tmp_path, {**CLEAN, "sim/hi5.py": body, "analysis/art.py": body})
    found = size_violations(modules, tmp_path / "src")
    assert found == [f"src/soie/sim/hi5.py: {MAX_LINES + 1} lines (at most {MAX_LINES})"]
    modules = _write(tmp_path, {"sim/hi5.py": "x = 1\n" * MAX_LINES})
    assert size_violations(modules, tmp_path / "src") == []
