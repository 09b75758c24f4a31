"""The package's layering: imports flow one way, io -> model -> observers -> estimation -> applications.

Every module of ``src/nldob`` belongs to one layer (:data:`LAYERS`, lowest first) and may import
only modules of its own layer or below. Two independent checks:

- statically, every ``import`` statement in the source (module level, inside functions and under
  ``TYPE_CHECKING`` alike) points down or sideways;
- at run time, importing each core module alone loads no module of a higher layer.

And ``import nldob`` loads no plotting, simulation or other heavy engine.
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import nldob

SOURCE = Path(nldob.__file__).resolve().parent

#: Lowest first: (layer, module-name prefixes). A module belongs to the layer of its longest matching prefix.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("base", ("nldob.typing", "nldob.exceptions", "nldob._checks", "nldob._version", "nldob.metrics", "nldob.timing")),
    ("io", ("nldob.io",)),
    (
        "model",
        (
            "nldob.model",
            "nldob.robots",
            "nldob.robot_variants",
            "nldob.inertial",
            "nldob.payload",
            "nldob.wrench",
            "nldob.friction",
            "nldob.fit_samples",  # the filtered samples friction and dynamics identification share
            "nldob.simulation",
        ),
    ),
    # the gains and their units read the observers' registry (nldob.observers.registry)
    ("observers", ("nldob.observers", "nldob.bandwidth", "nldob.units")),
    ("estimation", ("nldob.estimation", "nldob.plots", "nldob.streaming", "nldob.tare", "nldob.identification")),
    ("contact", ("nldob.contact",)),  # events from estimates, above one log's estimation
    ("batch", ("nldob.batch",)),  # many logs on Dask, above one log's estimation
    ("live", ("nldob.live",)),  # joint states in, estimates out while the robot runs (Zenoh, in process)
    ("package", ("nldob",)),  # nldob/__init__.py: the public names of every core module
    ("applications", ("nldob.apps",)),
]
#: Third-party modules that ``import nldob`` must not load: plotting, simulation, parallel engines, and the
#: slow-to-import parts of scipy (about 0.6 s, several times the rest of nldob), loaded when a fit runs.
HEAVY = ("matplotlib", "mujoco", "dask", "scipy.signal", "scipy.optimize")


def _module_names() -> list[str]:
    names = []
    for path in sorted(SOURCE.rglob("*.py")):
        parts = path.relative_to(SOURCE.parent).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


MODULES = _module_names()


def _layer(module: str) -> int:
    matches = [
        (len(prefix), rank)
        for rank, (_, prefixes) in enumerate(LAYERS)
        for prefix in prefixes
        if module == prefix or module.startswith(prefix + ".")
    ]
    if not matches or (max(matches)[0] == len("nldob") and module != "nldob"):
        raise AssertionError(f"{module} is in no layer: add it to LAYERS in {Path(__file__).name}")
    return max(matches)[1]


def _imports(module: str) -> set[str]:
    """The nldob modules that ``module``'s source imports anywhere (``from pkg import sub`` resolved to ``pkg.sub``)."""
    relative = module.split(".")[1:]
    path = SOURCE.joinpath(*relative)
    file = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    package = module if file.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(file.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.split(".")[0] == "nldob"}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            if base.split(".")[0] != "nldob":
                continue
            for alias in node.names:
                submodule = f"{base}.{alias.name}"
                found.add(submodule if submodule in MODULES else base)
    found.discard(module)
    return found


def test_every_module_has_a_layer():
    """Each module of the package is placed in exactly one layer (a new module must be placed)."""
    for module in MODULES:
        _layer(module)
    assert _layer("nldob.io.read") == 1 and _layer("nldob.apps.cli") == len(LAYERS) - 1


@pytest.mark.parametrize("module", MODULES)
def test_source_imports_point_down(module):
    """No import statement anywhere in the module (functions and TYPE_CHECKING included) reaches a higher layer."""
    upward = sorted(name for name in _imports(module) if _layer(name) > _layer(module))
    assert not upward, f"{module} ({LAYERS[_layer(module)][0]}) imports {upward} from higher layers"


def _cycles() -> list[list[str]]:
    """Import cycles among the modules (every import statement counts, lazy ones included)."""
    graph = {module: _imports(module) for module in MODULES}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    components: list[list[str]] = []

    def visit(node: str) -> None:  # Tarjan's strongly connected components
        index[node] = low[node] = len(index)
        stack.append(node)
        for successor in graph[node]:
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for module in MODULES:
        if module not in index:
            visit(module)
    return components


def test_no_import_cycles():
    """The import graph, lazy imports included, has no cycle (a function-level import does not hide one)."""
    assert _cycles() == []


_RUNTIME = """
import importlib, json, sys, types
source, names = sys.argv[1], json.loads(sys.argv[2])
loaded = {}
for name in names:
    for key in [key for key in sys.modules if key == "nldob" or key.startswith("nldob.")]:
        del sys.modules[key]
    package = types.ModuleType("nldob")  # the package without its __init__, which imports every core module
    package.__path__ = [source]
    sys.modules["nldob"] = package
    importlib.import_module(name)
    loaded[name] = sorted(key for key in sys.modules if key.startswith("nldob."))
print(json.dumps(loaded))
"""


def _python(*args: str) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SOURCE.parent), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


@pytest.mark.slow
def test_each_core_module_loads_nothing_above_its_layer():
    """Imported alone (no nldob module loaded before it), each core module loads only its layer and below.

    One interpreter: between imports every nldob module is removed from ``sys.modules`` and the package
    is replaced by an empty one, so each import starts from no nldob code; third-party modules stay
    loaded, which changes nothing (none of them imports nldob).
    """
    core = [module for module in MODULES if LAYERS[_layer(module)][0] not in ("package", "applications")]
    loaded = json.loads(_python("-c", _RUNTIME, str(SOURCE), json.dumps(core)))
    for module in core:
        upward = [name for name in loaded[module] if _layer(name) > _layer(module)]
        assert not upward, f"importing {module} loads {upward}"
    assert "nldob.model" not in loaded["nldob.io.read"]  # the edge this layering removed


def test_import_nldob_loads_no_heavy_engine_and_no_application():
    """``import nldob`` in a fresh interpreter loads neither matplotlib, MuJoCo, dask, scipy.signal nor nldob.apps."""
    modules = _python("-c", "import nldob, sys; print('\\n'.join(sorted(sys.modules)))").split()
    assert "nldob.estimation" in modules  # the probe sees the package's imports
    heavy = [name for name in modules if name.startswith(tuple(HEAVY)) or name.startswith("nldob.apps")]
    assert heavy == []


def _architecture_table() -> list[tuple[str, set[str]]]:
    """The layer table of docs/architecture.md: (layer, the backticked module names of its second column)."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text(encoding="utf-8")
    rows = []
    for line in text.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[1].startswith("`nldob"):
            rows.append((cells[0], set(re.findall(r"`(nldob[\w.]*)`", cells[1]))))
    return rows


def test_the_architecture_doc_names_the_layer_map():
    """docs/architecture.md's layer table lists exactly LAYERS: the same layers, in order, with the same modules.

    So the document a newcomer reads cannot drift from the map the import checks enforce (it once omitted
    streaming, batch, contact, identification, tare, timing, robots and payload).
    """
    table = _architecture_table()
    assert [layer for layer, _ in table] == [layer for layer, _ in LAYERS]
    for (layer, documented), (_, prefixes) in zip(table, LAYERS, strict=True):
        assert documented == set(prefixes), f"layer {layer}: the doc lists {sorted(documented)}, LAYERS {prefixes}"
