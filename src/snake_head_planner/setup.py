"""ament_python package snake_head_planner: snake_head planning core (Bezier backbone, discretization, validity, avoidance) and the planner node"""

import os
from pathlib import Path

from setuptools import find_packages, setup

package_name = "snake_head_planner"
here = Path(__file__).resolve().parent

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]
# The shared config folder (robot description, parameters, scenarios) lives at the top of
# the repository; install it into share/ so installed nodes find it (snake_head_planner.model.config).
config = here.parent.parent / "config"
for folder in sorted({p.parent for p in config.rglob("*.yaml")}):
    rel = folder.relative_to(config)
    files = [os.path.relpath(p, here) for p in sorted(folder.glob("*.yaml"))]
    data_files.append((str(Path("share", package_name, "config", rel)), files))

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="snake_head developers",
    maintainer_email="dev@snake-head.invalid",
    description="snake_head planning core (Bezier backbone, discretization, validity, avoidance) and the planner node",
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "planner_node = snake_head_planner.node.planner_node:main",
    ]},
)
