"""The package's layering rule (docs/design.md, "Layers"), read from the source.

Every ``import`` in every module of covana, at module level or inside a
function, is parsed with ``ast``; an import of a layer above the importing
module's own fails.  The rule is independent of the code it checks: the layer
order is written here, once, from the design log.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import covana

ROOT = Path(covana.__file__).parent

#: Bottom to top.  A module may import its own layer and those below it.
LAYERS = ("base", "nav", "sensors", "lincov", "aided", "montecarlo", "studies", "report", "app")
BASE_MODULES = {"errors", "units", "io", "workload", "__init__"}
#: ``python -m covana`` is the command line.
APP_MODULES = {"__main__"}


def layer_of(module: str) -> str:
    """The layer of a dotted module name inside covana ('covana.lincov.budget' -> 'lincov')."""
    parts = module.split(".")
    if parts[0] != "covana":
        raise ValueError(module)
    if len(parts) > 1 and parts[1] in APP_MODULES:
        return "app"
    if len(parts) == 1 or parts[1] in BASE_MODULES:
        return "base"
    if parts[1] not in LAYERS:
        raise AssertionError(f"{module}: not in any layer of {LAYERS}; add it to docs/design.md and here")
    return parts[1]


def modules():
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        yield ".".join(rel.parts), path


def imported(path: Path, module: str):
    """(line, imported module) of every covana import in the file, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if name == "covana":  # from covana import nav  -> covana.nav; __version__ -> covana
                for alias in node.names:
                    sub = alias.name
                    is_module = (ROOT / sub).is_dir() or (ROOT / f"{sub}.py").is_file()
                    yield node.lineno, f"covana.{sub}" if is_module else "covana"
            else:
                yield node.lineno, name


def upward_imports():
    bad = []
    for module, path in modules():
        own = LAYERS.index(layer_of(module))
        for line, name in imported(path, module):
            if name.split(".")[0] == "covana" and LAYERS.index(layer_of(name)) > own:
                bad.append(f"{path.relative_to(ROOT.parent)}:{line} ({layer_of(module)}) imports {name}")
            if name.split(".")[0] == "argparse" and layer_of(module) != "app":
                bad.append(f"{path.relative_to(ROOT.parent)}:{line} imports argparse outside covana.app")
    return bad


def test_no_module_imports_a_layer_above_it():
    bad = upward_imports()
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_the_check_sees_an_upward_import(tmp_path, monkeypatch):
    """The rule can fail: a fake nav module importing the app is reported."""
    fake = ROOT / "nav" / "_layer_probe.py"
    fake.write_text("def f():\n    from covana.app.cli import main\n    import argparse\n", encoding="utf-8")
    try:
        bad = upward_imports()
    finally:
        fake.unlink()
    assert any("_layer_probe.py:2 (nav) imports covana.app.cli" in b for b in bad)
    assert any("_layer_probe.py:3 imports argparse outside covana.app" in b for b in bad)


@pytest.mark.parametrize("module", ["covana.nav.frames", "covana.lincov.propagate", "covana.app.cli"])
def test_layer_of_known_modules(module):
    assert layer_of(module) == module.split(".")[1]


def test_every_subpackage_is_a_layer():
    found = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert found <= set(LAYERS), f"subpackages not in the layer list: {sorted(found - set(LAYERS))}"
