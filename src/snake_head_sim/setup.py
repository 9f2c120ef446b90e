"""ament_python package snake_head_sim: snake_head pybullet simulation node, obstacle node, recorder and replay, and the snake-head command"""


import os
from pathlib import Path

from setuptools import find_packages, setup

package_name = "snake_head_sim"

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
    # generated from config/robot.yaml (snake-head urdf); test_urdf_command checks it is current
    ("share/" + package_name + "/urdf", ["urdf/snake_head.urdf"]),
]
# launch files live at the top of the repository (launch/), next to config/
_here = Path(__file__).resolve().parent
_launch = sorted((_here.parent.parent / "launch").glob("*.launch.py"))
if _launch:
    data_files.append(("share/" + package_name + "/launch", [os.path.relpath(p, _here) for p in _launch]))


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="snake_head developers",
    maintainer_email="dev@snake-head.invalid",
    description="snake_head pybullet simulation node, obstacle node, recorder and replay, and the snake-head command",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "snake-head = snake_head_sim.cli.main:main",
            "sim_node = snake_head_sim.node.sim_node:main",
            "obstacle_node = snake_head_sim.node.obstacle_node:main",
            "recorder_node = snake_head_sim.node.recorder_node:main",
        ]
    },
)
