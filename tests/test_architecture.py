"""The package's imports form a DAG down the layers of docs/architecture.md (read with ``ast``, nothing imported)."""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = "sb3_skilltree"
PACKAGE_DIR = Path(__file__).resolve().parents[1] / PACKAGE  # not imported: a cycle would stop the import itself
ARCHITECTURE_MD = PACKAGE_DIR.parent / "docs" / "architecture.md"

#: Each module's layer is that of the longest key that is it or a package above it (the root key only matches the
#: package's own ``__init__``). A module may import its own layer or lower ones. Keep in step with the table of
#: docs/architecture.md (test_the_documented_layers_are_these).
LAYERS: dict[str, int] = {
    "sb3_skilltree.version": 0,
    "sb3_skilltree.common": 0,
    "sb3_skilltree.envs": 1,
    "sb3_skilltree.wrappers": 1,
    "sb3_skilltree.naf": 1,
    "sb3_skilltree.evaluation": 1,
    "sb3_skilltree.checkpoint": 1,
    "sb3_skilltree.callbacks": 1,
    "sb3_skilltree.common.algorithms": 2,
    "sb3_skilltree.hyperparams": 2,
    "sb3_skilltree.options": 3,
    "sb3_skilltree.tree": 4,
    "sb3_skilltree.experiments": 5,
    "sb3_skilltree.demo": 5,
    "sb3_skilltree.video": 5,
    "sb3_skilltree.zoo": 6,
    "sb3_skilltree.__main__": 6,
    "sb3_skilltree": 6,
}

#: Function-level imports of the package that are not there to dodge a cycle: importer -> what it may import
#: lazily (a module or a package above it).
LAZY_IMPORTS_ALLOWED: dict[str, tuple[str, ...]] = {
    "sb3_skilltree.__main__": ("sb3_skilltree",),  # each command imports what it runs
    "sb3_skilltree.zoo.cli": ("sb3_skilltree.zoo.manager",),  # imports rl-zoo3 and Optuna, optional extras
}

#: Independent of RL code: these import neither SB3 nor torch.
RL_FREE = ("sb3_skilltree.envs", "sb3_skilltree.wrappers")
RL_PACKAGES = ("stable_baselines3", "torch")


@dataclass(frozen=True)
class Import:
    importer: str
    imported: str  # a module of the package, or an outside module name
    line: int
    in_function: bool


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES: dict[str, Path] = {_module_name(path): path for path in sorted(PACKAGE_DIR.rglob("*.py"))}


def _is_package(module: str) -> bool:
    return MODULES[module].name == "__init__.py"


def _targets(module: str, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The modules an import statement loads: ``from a import b`` is ``a.b`` when that is a module, else ``a``."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = node.module or ""
    if node.level:  # relative: from the importer's package, up level - 1 packages
        package = module.split(".") if _is_package(module) else module.split(".")[:-1]
        package = package[: len(package) - node.level + 1]
        base = ".".join([*package, base] if base else package)
    return [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base for alias in node.names]


def _own_module(name: str) -> str:
    """The module of the package that ``name`` (a dotted import target inside the package) loads."""
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def _imports(module: str) -> list[Import]:
    found: list[Import] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import | ast.ImportFrom):
                for target in _targets(module, child):
                    is_own = target == PACKAGE or target.startswith(PACKAGE + ".")
                    found.append(Import(module, _own_module(target) if is_own else target, child.lineno, in_function))
            visit(child, in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef))

    visit(ast.parse(MODULES[module].read_text(), filename=str(MODULES[module])), False)
    return found


IMPORTS: list[Import] = [imp for module in MODULES for imp in _imports(module)]
OWN_IMPORTS: list[Import] = [imp for imp in IMPORTS if imp.imported in MODULES and imp.imported != imp.importer]


def _key(module: str) -> str | None:
    """The LAYERS key a module falls under (None: the table does not place it)."""
    if module in LAYERS:
        return module
    parents = [key for key in LAYERS if key != PACKAGE and module.startswith(key + ".")]
    return max(parents, key=len, default=None)


def layer(module: str) -> int:
    key = _key(module)
    assert key is not None, (
        f"{module} ({MODULES[module].relative_to(PACKAGE_DIR.parent)}) is in no layer: add it (or its package) to "
        f"LAYERS in tests/test_architecture.py and to the table of docs/architecture.md"
    )
    return LAYERS[key]


def _find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph as ``[a, b, ..., a]``, or None (depth-first search, nodes in sorted order)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for successor in sorted(edges.get(node, ())):
            if state.get(successor) == 1:
                return [*path[path.index(successor) :], successor]
            if successor not in state and (cycle := visit(successor)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def _where(imp: Import) -> str:
    return f"{MODULES[imp.importer].relative_to(PACKAGE_DIR.parent)}:{imp.line} imports {imp.imported}"


def test_every_module_has_a_layer():
    unplaced = [module for module in MODULES if _key(module) is None]
    assert not unplaced, (
        f"modules in no layer: {unplaced}; add each (or its package) to LAYERS in tests/test_architecture.py and to "
        f"the table of docs/architecture.md"
    )


def test_the_module_graph_has_no_cycle():
    edges: dict[str, set[str]] = {}
    for imp in OWN_IMPORTS:
        edges.setdefault(imp.importer, set()).add(imp.imported)
    cycle = _find_cycle(edges)
    assert cycle is None, f"import cycle: {' -> '.join(cycle or [])}"


def test_the_graph_of_layer_entries_has_no_cycle():
    # Coarser than modules: common.algorithms -> naf -> common is fine, naf -> common.algorithms -> naf is not.
    edges: dict[str, set[str]] = {}
    for imp in OWN_IMPORTS:
        source, target = _key(imp.importer), _key(imp.imported)
        if source is not None and target is not None and source != target:
            edges.setdefault(source, set()).add(target)
    cycle = _find_cycle(edges)
    assert cycle is None, f"import cycle between entries of LAYERS: {' -> '.join(cycle or [])}"


def test_imports_go_down_the_layers():
    upward = sorted(
        {
            f"{_where(imp)} (layer {layer(imp.importer)} -> {layer(imp.imported)})"
            for imp in OWN_IMPORTS
            if layer(imp.imported) > layer(imp.importer)
        }
    )
    assert not upward, "imports up the layers of docs/architecture.md:\n" + "\n".join(upward)


def test_no_function_level_import_of_the_package_outside_the_allow_list():
    def allowed(imp: Import) -> bool:
        targets = LAZY_IMPORTS_ALLOWED.get(imp.importer, ())
        return any(imp.imported == target or imp.imported.startswith(target + ".") for target in targets)

    lazy = sorted({_where(imp) for imp in IMPORTS if imp.in_function and imp.imported in MODULES and not allowed(imp)})
    assert not lazy, (
        "imports of the package inside functions (make them module-level; if that makes a cycle, move code down a "
        "layer):\n" + "\n".join(lazy)
    )


def test_envs_and_wrappers_are_independent_of_rl_code():
    rl = [_where(imp) for imp in IMPORTS if imp.importer.startswith(RL_FREE) and imp.imported.split(".")[0] in RL_PACKAGES]
    assert not rl, "envs and wrappers import neither SB3 nor torch:\n" + "\n".join(rl)


def _documented_layers() -> dict[str, int]:
    """The table of docs/architecture.md: ``| <layer> | `module`, `module` (...) | ... |``."""
    documented: dict[str, int] = {}
    for line in ARCHITECTURE_MD.read_text().splitlines():
        row = re.fullmatch(r"\|\s*(\d+)\s*\|([^|]*)\|.*", line)
        if row is None:
            continue
        cell = re.sub(r"\([^)]*\)", "", row.group(2))  # "(checks, paths, ...)" and "(the package's __init__)"
        for name in re.findall(r"`([^`]+)`", cell):
            documented[name if name == PACKAGE else f"{PACKAGE}.{name}"] = int(row.group(1))
    return documented


def test_the_documented_layers_are_these():
    assert _documented_layers() == LAYERS


@pytest.mark.parametrize(
    ("module", "expected"),
    [
        ("sb3_skilltree.common.checks", 0),
        ("sb3_skilltree.common.algorithms", 2),
        ("sb3_skilltree.envs.course", 1),
        ("sb3_skilltree.options.skill", 3),
        ("sb3_skilltree.zoo.cli", 6),
        ("sb3_skilltree", 6),
    ],
)
def test_a_module_takes_the_layer_of_its_longest_entry(module, expected):
    assert layer(module) == expected


def test_the_scan_sees_the_imports():
    # A guard on the parser itself: known edges, a relative import, a lazy one.
    edges = {(imp.importer, imp.imported, imp.in_function) for imp in IMPORTS}
    assert ("sb3_skilltree.options.wrapper", "sb3_skilltree.options.skill", False) in edges
    assert ("sb3_skilltree.zoo.cli", "sb3_skilltree.zoo.manager", True) in edges
    assert ("sb3_skilltree", "sb3_skilltree.envs", False) in edges  # from sb3_skilltree import envs
    relative = ast.parse("from . import skill\nfrom .skill import Skill\nfrom .. import naf").body
    assert [_targets("sb3_skilltree.options.wrapper", node)[0] for node in relative] == [  # type: ignore[arg-type]
        "sb3_skilltree.options.skill",
        "sb3_skilltree.options.skill",
        "sb3_skilltree.naf",
    ]
    assert _own_module("sb3_skilltree.options.skill.Skill") == "sb3_skilltree.options.skill"
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
