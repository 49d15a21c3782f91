"""The colcon route's setup.py of every Python package of the suite, from the one root pyproject.toml.

Each ``<package>/setup.py`` calls :func:`setup_package`: its executables are the
pyproject's ``[project.scripts]`` that point into the package, its package data
the pyproject's ``[tool.setuptools.package-data]`` of its modules, its version
and maintainer the pyproject's. So the pip route and the colcon route install
the same executables from one list (tests/test_packaging.py checks both).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from setuptools import find_packages, setup

ROOT = Path(__file__).resolve().parent


def setup_package(name: str, description: str) -> None:
    """setuptools.setup() of the ament_python package ``name`` (a folder beside this file)."""
    project_file = tomllib.loads((ROOT / "pyproject.toml").read_text())
    project = project_file["project"]
    package_data = project_file["tool"]["setuptools"].get("package-data", {})
    here = ROOT / name
    packages = find_packages(str(here), include=[name, f"{name}.*"])
    data_files = [
        ("share/ament_index/resource_index/packages", [f"resource/{name}"]),
        (f"share/{name}", ["package.xml"]),
    ]
    launch_files = sorted(str(p.relative_to(here)) for p in (here / "launch").glob("*.launch.py"))
    if launch_files:
        data_files.append((f"share/{name}/launch", launch_files))
    config_files = sorted(str(p.relative_to(here)) for p in (here / "config").glob("*") if p.is_file())
    if config_files:  # RViz and Foxglove views: share/<pkg>/config
        data_files.append((f"share/{name}/config", config_files))
    scripts = [f"{script} = {target}" for script, target in project["scripts"].items() if target.startswith(f"{name}.")]
    setup(
        name=name,
        version=project["version"],
        packages=packages,
        package_data={module: files for module, files in package_data.items() if module in packages},
        data_files=data_files,
        install_requires=["setuptools"],
        zip_safe=False,
        maintainer=project["authors"][0]["name"],
        maintainer_email=project["authors"][0]["email"],
        description=description,
        license=project["license"],
        entry_points={"console_scripts": scripts},
    )
