"""docs/parameters.md is what the nodes' specs say now."""

from __future__ import annotations

from remodel_bringup.parameter_docs import NODES, render

from tests.conftest import REPO


def test_the_parameter_reference_is_up_to_date():
    assert (REPO / "docs" / "parameters.md").read_text() == render(), (
        "docs/parameters.md is out of date: run python -m remodel_bringup.parameter_docs"
    )


def test_every_node_with_parameters_is_in_it():
    import tomllib

    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    documented = {module for _, _, module in NODES}
    for target in scripts.values():
        module = target.split(":")[0]
        if module.endswith(("_node", "_device")) and module != "remodel_tactile.plotter":
            assert module in documented, f"{module} is missing from docs/parameters.md"
    assert "| `threshold` | `0.5` | 0.01 to 0.99 | yes |" in render()
