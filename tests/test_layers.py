"""The packages are layered: each imports only the suite packages below it, and says so in package.xml.

- shared layer: remodel_msgs (interfaces) and remodel_common, which imports no other package of the suite;
- device and algorithm packages: remodel_tactile, remodel_vision, remodel_grasp (common and msgs only);
- simulation: sim_serial (any of the above);
- bring-up: remodel_bringup (anything).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

from tests.conftest import REPO

SUITE = ("remodel_msgs", "remodel_common", "remodel_tactile", "remodel_vision", "remodel_grasp", "sim_serial",
         "remodel_bringup")  # fmt: skip
MAY_IMPORT = {
    "remodel_common": set(),
    "remodel_tactile": {"remodel_common", "remodel_msgs"},
    "remodel_vision": {"remodel_common", "remodel_msgs"},
    "remodel_grasp": {"remodel_common", "remodel_msgs"},
    "sim_serial": {"remodel_common", "remodel_msgs", "remodel_tactile", "remodel_vision", "remodel_grasp"},
    "remodel_bringup": set(SUITE) - {"remodel_bringup"},
}


def suite_imports(path: Path) -> set[str]:
    """The suite packages that a Python file imports (absolute imports only: relative ones stay inside)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        found |= {name.split(".")[0] for name in names if name.split(".")[0] in SUITE}
    return found


def package_imports(package: str) -> dict[str, set[str]]:
    """Per file of the package (its module tree and its launch files), the other suite packages imported."""
    files = sorted((REPO / package).rglob("*.py"))
    return {str(f.relative_to(REPO)): suite_imports(f) - {package} for f in files}


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_a_package_imports_only_the_layers_below_it(package):
    wrong = {f: sorted(found - MAY_IMPORT[package]) for f, found in package_imports(package).items()}
    wrong = {f: names for f, names in wrong.items() if names}
    assert not wrong, f"{package} may import only {sorted(MAY_IMPORT[package])}; found {wrong}"


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_package_xml_names_the_suite_packages_it_imports(package):
    manifest = parse_package(str(REPO / package / "package.xml"))
    declared = {dep.name for dep in manifest.exec_depends} & set(SUITE)
    imported = set().union(*package_imports(package).values())
    assert declared == imported, f"{package}/package.xml: exec_depend {sorted(declared)}, imports {sorted(imported)}"


def test_the_checker_sees_a_sideways_import(tmp_path: Path):
    module = tmp_path / "sideways.py"
    module.write_text("import numpy\nfrom remodel_tactile.errors import TactileError\nfrom . import local\n")
    assert suite_imports(module) == {"remodel_tactile"}


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_each_package_has_a_readme_saying_what_it_may_import(package):
    readme = REPO / package / "README.md"
    assert readme.is_file(), f"{package} has no README.md"
    text = readme.read_text()
    for allowed in MAY_IMPORT[package]:
        assert allowed in text, f"{package}/README.md does not say that it may import {allowed}"


BUILTIN_ERRORS = {"Exception", "ValueError", "RuntimeError", "TypeError", "KeyError", "OSError", "IOError"}


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_library_code_raises_the_packages_own_errors(package):
    """Each errors.py promises that every error of its package derives from its base: no bare builtins."""
    bare = []
    for path in sorted((REPO / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
                name = getattr(node.exc.func, "id", None)
                if name in BUILTIN_ERRORS:
                    bare.append(f"{path.relative_to(REPO)}:{node.lineno} raises {name}")
    assert not bare, bare
