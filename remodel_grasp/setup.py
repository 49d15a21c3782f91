"""ament_python build of remodel_grasp for colcon (the pip route uses the root pyproject.toml)."""

from setuptools import setup

package_name = "remodel_grasp"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    package_data={package_name: ["config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="REMODEL developers",
    maintainer_email="remodel-dev@example.org",
    description="REMODEL grasp and re-grasp coordinator",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "pg70_node = remodel_grasp.pg70_node:main",
            "grasp_coordinator_node = remodel_grasp.grasp_coordinator_node:main",
        ],
    },
)
