"""Both routes install the same executables: pip console scripts == colcon ament_python entry points."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

from tests.conftest import REPO

PYTHON_PACKAGES = [
    "remodel_common",
    "remodel_tactile",
    "remodel_vision",
    "remodel_grasp",
    "sim_serial",
    "remodel_bringup",
]
ALL_PACKAGES = ["remodel_msgs", *PYTHON_PACKAGES]


def pyproject_scripts() -> dict[str, str]:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]


def package_scripts(package: str) -> dict[str, str]:
    """The executables colcon installs for ``package``: the pyproject's scripts that point into it."""
    return {name: target for name, target in pyproject_scripts().items() if target.startswith(f"{package}.")}


def test_every_executable_belongs_to_one_package_and_each_setup_py_builds_its_own():
    owners = {name: [p for p in PYTHON_PACKAGES if target.startswith(f"{p}.")] for name, target in
              pyproject_scripts().items()}  # fmt: skip
    assert all(len(found) == 1 for found in owners.values()), owners
    for package in PYTHON_PACKAGES:
        calls = [
            node
            for node in ast.walk(ast.parse((REPO / package / "setup.py").read_text()))
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup_package"
        ]
        assert len(calls) == 1 and ast.literal_eval(calls[0].args[0]) == package, f"{package}/setup.py"


def test_every_entry_point_has_a_main():
    import importlib

    for name, target in pyproject_scripts().items():
        module, func = target.split(":")
        assert callable(getattr(importlib.import_module(module), func)), name


@pytest.mark.parametrize("package", ALL_PACKAGES)
def test_package_xml_is_valid(package):
    manifest = parse_package(str(REPO / package / "package.xml"))
    manifest.validate()  # raises on an invalid maintainer e-mail, among others
    assert manifest.name == package
    build_type = manifest.get_build_type()
    assert build_type == ("ament_cmake" if package == "remodel_msgs" else "ament_python")
    if package != "remodel_msgs":
        assert (REPO / package / "resource" / package).is_file()
        cfg = (REPO / package / "setup.cfg").read_text()
        assert f"install_scripts=$base/lib/{package}" in cfg


def test_colcon_build_installs_every_executable(tmp_path: Path):
    venv = Path(sys.prefix)
    colcon = shutil.which("colcon", path=str(venv / "bin"))
    if colcon is None:
        pytest.skip("colcon is not installed in this environment (make setup installs it)")
    env = {
        **os.environ,
        "AMENT_PREFIX_PATH": str(venv),
        "CMAKE_PREFIX_PATH": str(venv),
        "PATH": f"{venv / 'bin'}{os.pathsep}{os.environ['PATH']}",
    }
    result = subprocess.run(
        [
            colcon,
            "--log-base",
            str(tmp_path / "log"),
            "build",
            "--base-paths",
            str(REPO),
            "--build-base",
            str(tmp_path / "build"),
            "--install-base",
            str(tmp_path / "install"),
            "--cmake-args",
            "-DBUILD_TESTING=OFF",
            f"-DPython3_EXECUTABLE={sys.executable}",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    install = tmp_path / "install"
    for package in ALL_PACKAGES:
        marker = install / package / "share" / "ament_index" / "resource_index" / "packages" / package
        assert marker.is_file(), f"{package} is not in the ament index"
    for package in PYTHON_PACKAGES:
        for name in package_scripts(package):
            exe = install / package / "lib" / package / name
            assert exe.is_file() and os.access(exe, os.X_OK), f"ros2 run {package} {name} would not find {exe}"
    assert (install / "remodel_bringup" / "share" / "remodel_bringup" / "launch" / "grasp_cell.launch.py").is_file()
    assert any((install / "remodel_grasp").rglob("config/scene.yaml")), "the collision scene was not installed"
    generated = list((install / "remodel_msgs").rglob("remodel_msgs/msg/_tactile_sensor_data.py"))
    assert generated, "remodel_msgs' Python bindings were not generated"
