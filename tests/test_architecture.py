"""The layout keeps its promises: imports go one way, no effect is named outside effects/,
modules stay small, every layer says what it owns and what it may import."""

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "resim"

ALLOWED = {
    "constants": set(),
    "numba_cache": set(),
    "meshless": {"meshless"},
    "pressure": {"meshless", "pressure"},
    "fluids": {"constants", "fluids"},
    "effects": {"constants", "fluids", "effects"},
    "scene": {"constants", "effects", "fluids", "meshless", "pressure", "scene", "__version__"},
    "io": {"constants", "io"},
    "simulator": {"constants", "effects", "fluids", "io", "meshless", "pressure", "scene",
                  "simulator", "__version__"},
    "verification": {"constants", "fluids", "meshless", "pressure", "verification",
                     "__version__"},
    "study": {"constants", "io", "numba_cache", "scene", "simulator", "study", "__version__"},
    "cli": {"cli", "constants", "io", "numba_cache", "scene", "simulator", "study",
            "verification"},
    "__init__": set(),
}
"""Layer (top-level module or package of resim) -> the layers it may import."""

EFFECT_NAMES = ("gravity", "capillarity", "compressibility", "pressure-dependence",
                "pressure_dependence")
MAX_LINES = 400


def modules():
    return sorted(PACKAGE.rglob("*.py"))


def layer_of(path):
    relative = path.relative_to(PACKAGE)
    return relative.parts[0].removesuffix(".py")


def imported_layers(path):
    """(line, layer) of every resim module a file imports (relative imports resolved)."""
    tree = ast.parse(path.read_text())
    package = list(path.relative_to(PACKAGE).parent.parts)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
                parts = base + (node.module.split(".") if node.module else [])
                if not parts:     # from resim's package itself: the names are the layers
                    for alias in node.names:
                        yield node.lineno, alias.name
                    continue
                yield node.lineno, parts[0]
            elif node.module and node.module.split(".")[0] == "resim":
                parts = node.module.split(".")
                if len(parts) > 1:
                    yield node.lineno, parts[1]
                else:
                    for alias in node.names:
                        yield node.lineno, alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "resim" and len(parts) > 1:
                    yield node.lineno, parts[1]


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_go_one_way(path):
    layer = layer_of(path)
    allowed = ALLOWED[layer] | {layer}
    wrong = [(line, target) for line, target in imported_layers(path) if target not in allowed]
    assert not wrong, f"{path.relative_to(PACKAGE)} imports {wrong}; {layer} may import {allowed}"


def test_the_import_rules_cover_every_layer():
    assert {layer_of(path) for path in modules()} == set(ALLOWED)


def strings_and_names(path):
    """(line, text) of every string literal that is not a docstring, and every attribute or
    variable name, in a module."""
    tree = ast.parse(path.read_text())
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docstrings.add(id(body[0].value))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and \
                id(node) not in docstrings:
            yield node.lineno, node.value
        elif isinstance(node, ast.Attribute):
            yield node.lineno, node.attr
        elif isinstance(node, ast.Name):
            yield node.lineno, node.id


@pytest.mark.parametrize("path", [p for p in modules() if layer_of(p) != "effects"],
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_effect_is_named_outside_effects(path):
    words = re.compile(r"\b(" + "|".join(EFFECT_NAMES) + r")\b", re.IGNORECASE)
    found = [(line, text) for line, text in strings_and_names(path)
             if text in EFFECT_NAMES or (" " in text or "-" in text or text.islower())
             and words.search(text)]
    assert not found, f"{path.relative_to(PACKAGE)} names an effect: {found}"


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_modules_stay_small(path):
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_LINES, f"{path.relative_to(PACKAGE)} has {lines} lines"


@pytest.mark.parametrize("package", sorted(p for p in PACKAGE.iterdir()
                                           if (p / "__init__.py").is_file() and
                                           p.name != "__pycache__"),
                         ids=lambda p: p.name)
def test_every_layer_says_what_it_owns_and_may_import(package):
    docstring = ast.get_docstring(ast.parse((package / "__init__.py").read_text())) or ""
    assert "Owns" in docstring or "owns" in docstring, package.name
    assert "import" in docstring, package.name


def test_nothing_points_outside_the_repository():
    for path in modules():
        assert "../shared" not in path.read_text(), path
    readme = PACKAGE.parent / "README.md"
    assert "../shared" not in readme.read_text()
