"""ament_python package snake_head_planner: snake_head planning core (Bezier backbone, discretization, validity, avoidance) and the planner node"""

import os
import subprocess
import sys
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.install import install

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


class InstallAndCompile(install):
    """``install``, then the numba kernels compiled into the installed package's ``__pycache__``
    when installing in place (``colcon build``: a prefix, no staging root). numba's cache is
    keyed by each source file's path, so an install at new paths would otherwise compile every
    kernel on its first plan (about a minute). A staged install (a wheel) is left alone: its
    files move and their cache would not match. Where the kernels cannot be built the twins run,
    and the install does not fail."""

    def run(self):
        super().run()
        if self.root is not None:
            return
        print(f"{package_name}: compiling the numba kernels into the install (about a minute the first time)", flush=True)
        # run from the install folder: `-m` puts the working directory first on sys.path
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [self.install_lib, os.environ.get("PYTHONPATH")])))
        res = subprocess.run([sys.executable, "-m", "snake_head_planner.cli.compile_kernels"], env=env,
                             cwd=self.install_lib, capture_output=True, text=True)
        for line in (res.stdout + res.stderr).splitlines():
            print(f"{package_name}: {line}", flush=True)


setup(
    name=package_name,
    cmdclass={"install": InstallAndCompile},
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
