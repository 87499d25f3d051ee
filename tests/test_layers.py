"""The package's layers hold: no module imports one of a higher layer, and no modules
import each other in a circle.

Every import of every module under ``src/ba2c`` counts: at the top of the module, inside a
function, and under ``if TYPE_CHECKING:`` (a type-only import still makes a lower layer know
a higher one). The README's "Layout" section lists the same layers.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SOURCE / "ba2c"

#: The layers, lowest first: a module may import its own package and the layers below its
#: own, never a higher layer, nor another package of its own layer. Each entry names the
#: subpackages and modules of ``ba2c`` that make up the layer.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("files", "errors"),  # writing a file safely; the error types; import nothing of ba2c
    ("fg",),  # the FG-BNN library; knows nothing of reinforcement learning
    ("approximators",),  # the networks behind one interface
    ("agent",),  # BA2C and what every agent shares
    ("offpolicy", "baselines"),  # BOAC; the PPO and SAC libraries run as BA2C is
    ("algorithms", "run_folder", "plots"),  # the agents' registry; a run's folder; figures
    ("runs",),  # a run's identity: what ran and the key of its results
    ("training", "evaluation"),  # ba2c train; ba2c eval / render
    ("experiments",),  # the paper's grids, claims, statistics, plots and reports
    ("cli",),  # the command line
    ("__main__", "__init__"),  # python -m ba2c; the package's public names
)

#: What every layer may import from the package's ``__init__``: the version it defines
#: (the ``__init__`` itself imports nothing at run time: its public names load on first use).
ROOT_NAMES_FOR_ALL = {"__version__"}


def _component(module: str) -> str:
    """The name the layers list for ``module`` (``ba2c.fg.kernels`` -> ``fg``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def layer_of(module: str) -> int:
    """Index in :data:`LAYERS` of a ``ba2c`` module; an unlisted one is an error to fix
    here, so that every new package is placed deliberately."""
    component = _component(module)
    for index, layer in enumerate(LAYERS):
        if component in layer:
            return index
    raise AssertionError(f"{module}: '{component}' is in no layer of tests/test_layers.py")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SOURCE).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _exists(module: str) -> bool:
    path = SOURCE.joinpath(*module.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imports(path: Path) -> list[tuple[str, tuple[str, ...], int]]:
    """``(imported ba2c module, names, line)`` of every import in the file at ``path``,
    wherever it stands. ``from . import x`` names module ``x`` when there is one."""
    module = module_name(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text("utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, (), node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = tuple(alias.name for alias in node.names)
            submodules = [f"{target}.{name}" for name in names if _exists(f"{target}.{name}")]
            if submodules:
                found += [(sub, (), node.lineno) for sub in submodules]
                names = tuple(n for n in names if f"{target}.{n}" not in submodules)
                if not names:
                    continue
            found.append((target, names, node.lineno))
    return sorted((item for item in found if _is_ba2c(item[0])), key=lambda item: item[2])


def _is_ba2c(module: str) -> bool:
    return module == "ba2c" or module.startswith("ba2c.")


def violations(path: Path) -> list[tuple[str, str, str]]:
    """``(importing module, imported module, where and why)`` for every import of the
    file at ``path`` that goes up a layer or sideways within one."""
    module = module_name(path)
    own, here = _component(module), layer_of(module)
    found = []
    for target, names, line in imports(path):
        component = _component(target)
        if component == own:
            continue
        if target == "ba2c" and names and set(names) <= ROOT_NAMES_FOR_ALL:
            continue
        there = layer_of(target)
        if there < here:
            continue
        direction = "up to" if there > here else "sideways to"
        found.append(
            (
                module,
                target,
                f"{path.relative_to(SOURCE.parent)}:{line}: {module} imports {target} "
                f"({direction} layer {LAYERS[there]} from {LAYERS[here]})",
            )
        )
    return found


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_is_in_a_layer():
    for path in SOURCES:
        layer_of(module_name(path))


def test_no_import_goes_up_a_layer():
    found = [v for path in SOURCES for v in violations(path)]
    assert not found, "imports against the layers (tests/test_layers.py LAYERS):\n" + "\n".join(
        why for _, _, why in found
    )


def import_graph() -> dict[str, set[str]]:
    """Which ``ba2c`` modules each module imports (every import, as :func:`imports` sees
    it; the root's ``__version__`` aside, which every module may read)."""
    graph: dict[str, set[str]] = {module_name(path): set() for path in SOURCES}
    for path in SOURCES:
        for target, names, _ in imports(path):
            if target == "ba2c" and names and set(names) <= ROOT_NAMES_FOR_ALL:
                continue
            if target in graph and target != module_name(path):
                graph[module_name(path)].add(target)
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of ``graph``: its strongly connected components of more than one
    module (Tarjan's algorithm), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        for target in sorted(graph[module]):
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == module:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return found


def test_no_import_circle():
    """No two modules of the package import each other, directly or through others (a
    type-only import counts too): each module can be read after those it imports."""
    assert not circles(import_graph()), circles(import_graph())


def test_circles_are_found():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert circles(graph) == [["a", "b", "c"]]


def test_the_checker_sees_imports_everywhere(tmp_path, monkeypatch):
    """Imports inside functions and under TYPE_CHECKING count, relative ones resolve."""
    package = tmp_path / "ba2c"
    (package / "fg").mkdir(parents=True)
    (package / "agent").mkdir()
    for init in (package, package / "fg", package / "agent"):
        (init / "__init__.py").write_text("")
    (package / "agent" / "config.py").write_text("")
    module = package / "fg" / "example.py"
    module.write_text(
        "from typing import TYPE_CHECKING\n"
        "from .. import files, __version__\n"
        "if TYPE_CHECKING:\n"
        "    from ..agent import config\n"
        "def later():\n"
        "    import ba2c.training\n"
        "    from ..experiments.runner import RunSpec\n"
    )
    (package / "files.py").write_text("")
    monkeypatch.setitem(globals(), "SOURCE", tmp_path)
    found = [why for _, _, why in violations(module)]
    assert len(found) == 3, found
    assert "ba2c/fg/example.py:4: ba2c.fg.example imports ba2c.agent.config (up to" in found[0]
    assert ":6: ba2c.fg.example imports ba2c.training" in found[1]
    assert ":7: ba2c.fg.example imports ba2c.experiments.runner" in found[2]


@pytest.mark.parametrize(
    ("module", "layer"),
    [("ba2c.files", 0), ("ba2c.fg.kernels", 1), ("ba2c.offpolicy.agent", 4), ("ba2c", 10)],
)
def test_layer_of(module, layer):
    assert layer_of(module) == layer


def test_the_readme_lists_the_same_layers():
    """README's "Layout" section numbers the layers as :data:`LAYERS` does."""
    readme = (SOURCE.parent / "README.md").read_text("utf-8")
    layout = readme.split("## Layout", 1)[1].split("\n## ", 1)[0]
    listed = []
    for line in re.findall(r"^\d+\. (.*)$", layout, re.MULTILINE):
        head = line.split(" (", 1)[0]
        names = re.findall(r"`(ba2c(?:\.\w+)?)`", head)
        listed.append(tuple(_component(name) for name in names))
    assert listed == list(LAYERS)
